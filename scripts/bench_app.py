"""Benchmark of the desktop app: first frame of a ~100k-face mesh and event-loop gaps during a run.

Usage (needs a display; headless: ``xvfb-run -a -s "-screen 0 1920x1200x24" python scripts/bench_app.py``):

    python scripts/bench_app.py [--nu 250] [--nv 200] [--noise 0.3] [--runs v2,v1]

The mesh is a torus with ``2·nu·nv`` faces (100k by default) written to an OBJ file, with vertex
noise (``--noise`` × mean edge length) so the optimiser has work to do. Reported:

- *first frame*: from ``open_path`` to the mesh drawn in the viewport (loaded in the worker,
  drawn on the GUI thread), then to the coloured result;
- *event-loop gap*: a 10 ms ``QTimer`` runs on the GUI thread during each analysis; the largest
  time between two ticks is how long the window could not react (target < 100 ms).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def make_mesh(path: Path, nu: int, nv: int, noise: float) -> int:
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import torus_mesh

    m = torus_mesh(nu, nv)
    rng = np.random.default_rng(0)
    v = m.vertices + rng.normal(scale=noise * m.mean_edge_length, size=m.vertices.shape)
    m = TriMesh(v, m.faces)
    with open(path, "w") as fh:
        fh.write("".join(f"v {a:.9g} {b:.9g} {c:.9g}\n" for a, b, c in m.vertices))
        fh.write("".join(f"f {i} {j} {k}\n" for i, j, k in m.faces + 1))
    return m.n_faces


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=int, default=250)
    ap.add_argument("--nv", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.3)
    ap.add_argument("--runs", default="v2,v1", help="analyses to time: v1, v2, v3 (v1 with 3 iterations)")
    args = ap.parse_args(argv)

    from PyQt5.QtCore import QSettings, QTimer
    from PyQt5.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(["bench_app"])
    from congviz.app.window import MainWindow

    tmp = Path(tempfile.mkdtemp(prefix="congviz_bench_"))
    obj = tmp / "torus_noisy.obj"
    n_faces = make_mesh(obj, args.nu, args.nv, args.noise)
    win = MainWindow(qsettings=QSettings(str(tmp / "s.ini"), QSettings.IniFormat), persist=False)
    win._error = lambda msg: print(f"error: {msg}")  # no modal dialog in a benchmark
    win.resize(1400, 900)
    win.show()
    for _ in range(20):
        app.processEvents()
        time.sleep(0.01)

    ticks: list[float] = []
    timer = QTimer()
    timer.setInterval(10)
    timer.timeout.connect(lambda: ticks.append(time.perf_counter()))

    def wait(pred, timeout=600.0):
        t_end = time.perf_counter() + timeout
        while not pred():
            app.processEvents()
            time.sleep(0.001)
            if time.perf_counter() > t_end:
                raise TimeoutError

    def gaps(t0, t1):
        t = np.array([x for x in ticks if t0 <= x <= t1])
        if len(t) < 2:
            return float("nan"), float("nan"), len(t), []
        d = np.diff(t) * 1000
        top = [(float(t[i] - t0), float(d[i])) for i in np.argsort(d)[::-1][:3]]
        return float(d.max()), float(np.percentile(d, 99)), len(t), top

    sp = win.settings_panel
    sp.auto_run.setChecked(False)
    runs = [r.strip() for r in args.runs.split(",") if r.strip()]
    print(f"mesh: {obj.name}, {n_faces} faces")

    for i, run in enumerate(runs):
        version = int(run[1:])
        sp.normality.setCurrentIndex(sp.normality.findData(version))
        sp.max_iterations.setValue(3 if version == 1 else 30)
        shown = {}
        c1 = win.meshShown.connect(lambda m, shown=shown: shown.setdefault("mesh", time.perf_counter()))
        c2 = win.analysisShown.connect(lambda a, shown=shown: shown.setdefault("analysis", time.perf_counter()))
        ticks.clear()
        timer.start()
        t0 = time.perf_counter()
        if i == 0:
            win.open_path(obj)
        else:
            win.run()
        wait(lambda shown=shown: "analysis" in shown and not win.busy)
        t1 = time.perf_counter()
        timer.stop()
        win.meshShown.disconnect(c1)
        win.analysisShown.disconnect(c2)
        a = win.analysis
        gmax, g99, n, top = gaps(t0, t1)
        inside = gaps(shown.get("mesh", t0) + 0.5, shown["analysis"] - 0.05)
        if i == 0:
            print(f"first frame (open → bare mesh drawn): {shown['mesh'] - t0:.2f} s")
        print(f"{run}: coloured result after {shown['analysis'] - t0:.2f} s "
              f"(analysis {a.seconds:.2f} s, {a.iterations} iterations, c = {a.residual_c:.3e})")
        print(f"    event loop from open to result: {n} ticks of 10 ms, max gap {gmax:.0f} ms, p99 {g99:.0f} ms; "
              "largest at " + ", ".join(f"{at:.2f} s ({g:.0f} ms)" for at, g in top))
        print(f"    while only the worker computes (mesh drawn → result): max gap {inside[0]:.0f} ms, "
              f"p99 {inside[1]:.0f} ms")
        if "mesh" in shown:
            print(f"    (mesh drawn at {shown['mesh'] - t0:.2f} s, result drawn at {shown['analysis'] - t0:.2f} s)")

    # interaction cost on the GUI thread (not during a run)
    for q in ("K", "H"):
        t = time.perf_counter()
        win.set_quantity(q)
        app.processEvents()
        print(f"switch quantity to {q}: {(time.perf_counter() - t) * 1000:.0f} ms")
    t = time.perf_counter()
    win._range_dragged(-1.0, 1.0)
    print(f"colour range update (histogram drag): {(time.perf_counter() - t) * 1000:.0f} ms")
    win.overlay_panel.edges.setChecked(True)
    t = time.perf_counter()
    win.overlay_panel.edges.setChecked(False)
    win.overlay_panel.edges.setChecked(True)
    print(f"toggle edges overlay (cached): {(time.perf_counter() - t) * 1000:.0f} ms")
    win.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
