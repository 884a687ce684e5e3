"""Benchmark of the desktop app: first frame of a ~100k-face mesh and event-loop gaps during a run.

Usage (needs a display; headless: ``xvfb-run -a -s "-screen 0 1920x1200x24" python benchmarks/bench_app.py``):

    python benchmarks/bench_app.py [--nu 250] [--nv 200] [--noise 0.3] [--runs v2,v1]
    python benchmarks/bench_app.py --mesh SCAN.obj [--subdivide 1] [--repeat 3]   # blocks of opening a scan

The mesh is a torus with ``2·nu·nv`` faces (100k by default) written to an OBJ file, with vertex
noise (``--noise`` × mean edge length) so the optimiser has work to do. Reported:

- *first frame*: from ``open_path`` to the mesh drawn in the viewport (loaded in the worker,
  drawn on the GUI thread), then to the coloured result;
- *event-loop gap*: a 10 ms ``QTimer`` runs on the GUI thread during each analysis; the largest
  time between two ticks is how long the window could not react (target < 100 ms).
- *machine stalls*: a separate sentinel process sleeps 1 ms in a loop and records every wake-up
  later than 20 ms. On the shared 2-core VM this is written on, even that process (no Qt, no X)
  stalls for 100–220 ms about once a minute, and a bare ``QLabel`` under Xvfb does too. A GUI
  gap that overlaps a sentinel stall is the machine's, not the app's; the report gives the
  largest gap overall and the largest one not overlapping a machine stall, plus an idle baseline
  (the window with the mesh drawn, no analysis running) of the same length as the run.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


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


SENTINEL = """
import sys, time
out = open(sys.argv[1], "w", buffering=1)
last = time.perf_counter()
while True:
    time.sleep(0.001)
    now = time.perf_counter()
    if now - last > 0.020:
        out.write(f"{last!r} {now!r}\\n")
    last = now
"""


class MachineStalls:
    """A sentinel process (no Qt, no X) logging its own late wake-ups (> 20 ms) with CLOCK_MONOTONIC
    times, which ``time.perf_counter`` shares across processes on Linux."""

    def __init__(self, path: Path):
        self.path = path
        self.proc = subprocess.Popen([sys.executable, "-c", SENTINEL, str(path)])

    def intervals(self) -> list[tuple[float, float]]:
        try:
            rows = [ln.split() for ln in self.path.read_text().splitlines()]
        except FileNotFoundError:
            return []
        return [(float(a), float(b)) for a, b in (r for r in rows if len(r) == 2)]

    def stop(self) -> None:
        self.proc.terminate()
        self.proc.wait(5)


def subdivided_copy(src: Path, dst: Path, times: int) -> int:
    """``src`` midpoint-subdivided ``times`` times (each face into four, the surface unchanged),
    written as a binary PLY; returns the face count."""
    import trimesh

    from congviz.core.io import load_mesh

    mesh, _ = load_mesh(src)
    v, f = mesh.vertices, mesh.faces
    for _ in range(times):
        v, f = trimesh.remesh.subdivide(v, f)
    trimesh.Trimesh(v, f, process=False).export(dst)
    return len(f)


def _timed(obj, name: str, log: list) -> None:
    """Record (name, start, seconds) of every call of the bound method ``obj.name``."""
    fn = getattr(obj, name)

    def wrapper(*a, **k):
        t, c = time.perf_counter(), time.process_time()
        try:
            return fn(*a, **k)
        finally:
            log.append((name, t, time.perf_counter() - t, time.process_time() - c))

    setattr(obj, name, wrapper)


def _gap_at(t, d, machine, at) -> tuple[float, bool]:
    """Largest gap between ticks ``t`` (gaps ``d``) that ends after ``at`` − 50 ms and starts before ``at`` + 1 s
    (the slot emitting at ``at`` blocks the loop from before ``at`` until it returns)."""
    sel = (t[1:] >= at - 0.05) & (t[:-1] <= at + 1.0)  # gaps ending after (or containing) the emit
    if not sel.any():
        return float("nan"), False
    i = np.flatnonzero(sel)[np.argmax(d[sel])]
    return float(d[i] * 1000), bool(machine[i])


def _open_once(app, path: Path, tmp: Path, sentinel) -> dict:
    """One open of ``path`` in a fresh window: ticks of a 10 ms timer, the GUI calls' durations."""
    from PyQt5.QtCore import QSettings, QTimer

    from congviz.app.window import MainWindow

    win = MainWindow(qsettings=QSettings(str(tmp / "s.ini"), QSettings.IniFormat), persist=False,
                     error_handler=lambda msg: print(f"error: {msg}"), warning_handler=lambda msg: None)
    win.resize(1400, 900)
    win.show()
    t_end = time.perf_counter() + 1.0
    while time.perf_counter() < t_end:
        app.processEvents()
        time.sleep(0.005)
    log: list = []
    for name in ("_show_bare_mesh", "_job_finished", "refresh", "_finish_colouring"):
        if hasattr(win, name):
            _timed(win, name, log)
    rw = win.viewport.plotter.render_window
    st = {}
    rw.AddObserver("StartEvent", lambda o, e: st.update(t=time.perf_counter(), c=time.process_time()))
    rw.AddObserver("EndEvent", lambda o, e: log.append(("render", st["t"], time.perf_counter() - st["t"],
                                                        time.process_time() - st["c"])))
    ticks: list[float] = []
    cpu_ticks: list[float] = []  # the process' CPU time (all threads) at each tick
    timer = QTimer()
    timer.setInterval(10)
    timer.timeout.connect(lambda: (ticks.append(time.perf_counter()), cpu_ticks.append(time.process_time())))
    shown = {}
    win.meshShown.connect(lambda m: shown.setdefault("mesh", time.perf_counter()))
    win.analysisShown.connect(lambda a: shown.setdefault("analysis", time.perf_counter()))
    timer.start()
    t0 = time.perf_counter()
    win.open_path(path)
    t_end = time.perf_counter() + 600
    while not ("analysis" in shown and not win.busy) and time.perf_counter() < t_end:
        app.processEvents()
        time.sleep(0.001)
    t_done = time.perf_counter() + 1.0  # one more second: deferred work after the result
    while time.perf_counter() < t_done:
        app.processEvents()
        time.sleep(0.001)
    switches = []  # the colouring changes after the open: quantity, colour map, range
    dp = win.display_panel
    for label, action in (("K", lambda: win.set_quantity("K")), ("k1", lambda: win.set_quantity("k1")),
                          ("H", lambda: win.set_quantity("H")),
                          ("cmap", lambda: dp.cmap.setCurrentIndex((dp.cmap.currentIndex() + 1) % dp.cmap.count())),
                          ("range", lambda: win.set_user_range(-0.5 * abs(win.shown_clim[1]),
                                                               0.7 * abs(win.shown_clim[1])))):
        ta = time.perf_counter()
        action()
        t_end = time.perf_counter() + 30
        while getattr(win.viewport, "drawing", False) and time.perf_counter() < t_end:  # progressive passes
            app.processEvents()
            time.sleep(0.001)
        t_done = time.perf_counter() + 0.5
        while time.perf_counter() < t_done:
            app.processEvents()
            time.sleep(0.001)
        switches.append((label, ta, time.perf_counter()))
    timer.stop()
    seconds = win.analysis.seconds
    win.close()
    app.processEvents()
    stalls = sentinel.intervals()
    t = np.array(ticks)
    d = np.diff(t)
    machine = np.array([any(a < t[i + 1] and b > t[i] for a, b in stalls) for i in range(len(d))])
    first, first_m = _gap_at(t, d, machine, shown["mesh"])
    colour, colour_m = _gap_at(t, d, machine, shown["analysis"])
    def renders_in(slot):
        """(renders, their wall ms, their CPU ms, the slot's wall ms, the slot's CPU ms) of one GUI call."""
        spans = [(t, t + dt, c) for n, t, dt, c in log if n == slot]
        # renders inside the call, or the deferred one right after it (Viewport.render_soon)
        inside = [(dt, c) for n, t, dt, c in log if n == "render" and any(a <= t <= b + 0.3 for a, b, _ in spans)]
        return (len(inside), 1000 * sum(x[0] for x in inside), 1000 * sum(x[1] for x in inside),
                1000 * sum(b - a for a, b, _ in spans), 1000 * sum(c for _, _, c in spans))

    dc = np.diff(np.array(cpu_ticks))

    def block_in(a, b):
        """(longest gap ms, whether it overlaps a machine stall, the most CPU one gap took, ms) in [a, b]."""
        sel = (t[1:] >= a) & (t[:-1] <= b)
        if not sel.any():
            return float("nan"), False, float("nan")
        return float(d[sel].max() * 1000), bool(machine[sel][np.argmax(d[sel])]), float(dc[sel].max() * 1000)

    return {"switch": [(label, *block_in(a, b)) for label, a, b in switches],
            "renders_first": renders_in("_show_bare_mesh"), "renders_colour": renders_in("refresh"),
            "mesh_s": shown["mesh"] - t0, "analysis_s": shown["analysis"] - t0, "seconds": seconds,
            "first": first, "first_machine": first_m, "colour": colour, "colour_machine": colour_m,
            "own": float(d[~machine].max() * 1000) if (~machine).any() else float("nan"),
            "slow": sorted(((n, dt * 1000) for n, _, dt, _ in log), key=lambda x: -x[1])[:6]}


def bench_open(path: Path, repeat: int = 3) -> int:
    """Open a (real) mesh ``repeat`` times in a fresh window each; report the longest event-loop
    blocks around the first draw (bare mesh) and the colouring (result shown), with the GUI
    handlers that caused them, then the longest block of each colouring change after it (quantity
    K, k1, H, the next colour map, a user range; a progressive viewport's passes included).
    Target: every block under 100 ms."""
    from PyQt5.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(["bench_app"])
    tmp = Path(tempfile.mkdtemp(prefix="congviz_bench_"))
    sentinel = MachineStalls(tmp / "stalls.txt")
    rows, rows_cpu, switch_rows, switch_cpu = [], [], [], []
    for k in range(repeat):
        r = _open_once(app, path, tmp, sentinel)
        rows.append((r["first"], r["colour"], r["own"]))
        print(f"run {k + 1}: first frame after {r['mesh_s']:.2f} s, coloured after {r['analysis_s']:.2f} s "
              f"(analysis {r['seconds']:.2f} s)")
        print(f"    longest event-loop block at the first draw {r['first']:.0f} ms"
              f"{' (machine stall)' if r['first_machine'] else ''}, when colouring {r['colour']:.0f} ms"
              f"{' (machine stall)' if r['colour_machine'] else ''}; whole open, not a machine stall: "
              f"{r['own']:.0f} ms")
        print("    slowest GUI calls: " + ", ".join(f"{n} {ms:.0f} ms" for n, ms in r["slow"]))
        print("    longest block when switching colours: " + ", ".join(
            f"{label} {ms:.0f} ms{' (machine stall)' if m else ''}" for label, ms, m, _ in r["switch"]))
        print("    the most CPU (all threads) one event-loop turn took when switching: " + ", ".join(
            f"{label} {cpu:.0f} ms" for label, _, _, cpu in r["switch"]))
        switch_rows.append([ms for _, ms, _, _ in r["switch"]])
        switch_cpu.append([cpu for _, _, _, cpu in r["switch"]])
        for label, (n, ms, cpu, total, total_cpu) in (("first draw", r["renders_first"]),
                                                      ("colouring", r["renders_colour"])):
            print(f"    {label}: the slot {total:.0f} ms wall / {total_cpu:.0f} ms CPU (all threads), "
                  f"{n} render(s) in or right after it {ms:.0f} ms wall / {cpu:.0f} ms CPU")
        rows_cpu.append((r["renders_first"][4], r["renders_colour"][4], r["renders_first"][2],
                         r["renders_colour"][2]))
    a = np.array(rows)
    print(f"median over {repeat} runs: first draw {np.median(a[:, 0]):.0f} ms, colouring {np.median(a[:, 1]):.0f} ms, "
          f"largest block not a machine stall {np.median(a[:, 2]):.0f} ms (max {a[:, 2].max():.0f} ms)")
    sw = np.array(switch_rows)
    print(f"switching colours (quantity K, k1, H, colour map, range; {sw.size} blocks): median {np.median(sw):.0f} ms, "
          f"max {sw.max():.0f} ms; CPU of the costliest turn median {np.median(switch_cpu):.0f} ms, "
          f"max {np.max(switch_cpu):.0f} ms")
    c = np.array(rows_cpu)
    print(f"median CPU time (all threads, incl. the software rasteriser's): first-draw slot "
          f"{np.median(c[:, 0]):.0f} ms + its render {np.median(c[:, 2]):.0f} ms; colouring slot "
          f"{np.median(c[:, 1]):.0f} ms + its render {np.median(c[:, 3]):.0f} ms")
    st = [b - a for a, b in sentinel.intervals()]
    print(f"machine stalls seen by the sentinel process: {len(st)} over 20 ms, "
          f"longest {max(st) * 1000 if st else 0:.0f} ms")
    print(f"load average at the end: {' '.join(f'{x:.1f}' for x in os.getloadavg())} (on {os.cpu_count()} cores)")
    sentinel.stop()
    return 0


def split_gaps(ticks, t0, t1, stalls, over=0.05):
    """(max gap ms, p99 ms, ticks, max gap not overlapping a machine stall ms, [(at s, ms, machine?)])."""
    t = np.array([x for x in ticks if t0 <= x <= t1])
    if len(t) < 2:
        return float("nan"), float("nan"), len(t), float("nan"), []
    d = np.diff(t)
    machine = np.array([any(a < t[i + 1] and b > t[i] for a, b in stalls) for i in range(len(d))])
    own = d[~machine]
    big = [(float(t[i] - t0), float(d[i] * 1000), bool(machine[i])) for i in np.argsort(d)[::-1][:4] if d[i] > over]
    return (float(d.max() * 1000), float(np.percentile(d, 99) * 1000), len(t),
            float(own.max() * 1000) if len(own) else float("nan"), big)


def _fmt_big(big) -> str:
    parts = [f"{at:.2f} s ({g:.0f} ms{', machine stall' if m else ''})" for at, g, m in big]
    return ", ".join(parts) or "none over 50 ms"


def _qt_floor(app, size, steps):
    """The harness baseline: a bare window of the lab's size (a QOpenGLWidget that draws nothing and a
    dock with one label) repainted once per step. What one visible change costs Qt alone on this
    display: the compose of the whole window and its swap (software OpenGL: a copy of every pixel)."""
    from qtpy.QtCore import Qt
    from qtpy.QtWidgets import QDockWidget, QLabel, QMainWindow, QOpenGLWidget

    class Blank(QOpenGLWidget):
        def paintGL(self):
            pass

    w = QMainWindow()
    g = Blank()
    w.setCentralWidget(g)
    lab = QLabel("0")
    dock = QDockWidget("numbers")
    dock.setWidget(lab)
    w.addDockWidget(Qt.LeftDockWidgetArea, dock)
    w.resize(*size)
    w.show()
    for _ in range(20):
        app.processEvents()
        time.sleep(0.01)
    loop = []
    for k in range(steps):
        g.update()
        lab.setText(str(k))
        t0 = time.perf_counter()
        app.processEvents()
        loop.append(time.perf_counter() - t0)
    w.close()
    return 1e3 * np.array(loop)


class _FrameTrace:
    """Per-frame parts of a drag row (``--lab-trace``): wall and thread-CPU time of each ``scene.update``
    (compute) and ``plotter.render`` (render) call, the process CPU of the render (llvmpipe's threads
    included), and Python's garbage collections (``gc.callbacks``: generation, start, duration)."""

    def __init__(self, win):
        import gc

        self.win, self.calls, self.gcs, self._gc0 = win, {"update": [], "render": []}, [], None
        for obj, name in ((win.scene, "update"), (win.plotter, "render")):
            fn = getattr(obj, name)

            def wrapper(*a, _fn=fn, _log=self.calls[name], **k):
                t, c, p = time.perf_counter(), time.thread_time(), time.process_time()
                try:
                    return _fn(*a, **k)
                finally:
                    _log.append((t, time.perf_counter() - t, time.thread_time() - c, time.process_time() - p))

            setattr(obj, name, wrapper)
        self._cb = self._on_gc
        gc.callbacks.append(self._cb)

    def _on_gc(self, phase, info):
        if phase == "start":
            self._gc0 = time.perf_counter()
        elif self._gc0 is not None:
            self.gcs.append((info["generation"], self._gc0, time.perf_counter() - self._gc0, info["collected"]))
            self._gc0 = None

    def close(self):
        import gc

        gc.callbacks.remove(self._cb)
        for obj, name in ((self.win.scene, "update"), (self.win.plotter, "render")):
            with contextlib.suppress(AttributeError):
                delattr(obj, name)

    def gc_in(self, t0, dt):
        """(ms, highest generation) of the collections inside [t0, t0 + dt]."""
        hit = [(g, d) for g, s, d, _ in self.gcs if s >= t0 and s < t0 + dt]
        return 1e3 * sum(d for _, d in hit), max((g for g, _ in hit), default=-1)

    def report(self, label, steps_t, over, stalls):
        """Print the frames whose update (compute + render) exceeds ``over`` ms."""
        up, re_ = self.calls["update"], self.calls["render"]
        n = min(len(up), len(re_))
        rows = []
        for k in range(n):
            (tu, wu, cu, _), (tr, wr, cr, pr) = up[k], re_[k]
            g_u, gen_u = self.gc_in(tu, wu)
            g_r, gen_r = self.gc_in(tr, wr)
            mach = any(a < tr + wr and b > tu for a, b in stalls)
            rows.append((k, 1e3 * (wu + wr), 1e3 * wu, 1e3 * cu, 1e3 * wr, 1e3 * cr, 1e3 * pr, g_u + g_r,
                         max(gen_u, gen_r), mach))
        slow = [r for r in rows if r[1] > over]
        ngc = {g: sum(1 for x in self.gcs if x[0] == g) for g in (0, 1, 2)}
        gcms = {g: 1e3 * max((x[2] for x in self.gcs if x[0] == g), default=0.0) for g in (0, 1, 2)}
        print(f"    trace {label}: {len(slow)} of {n} frames over {over:.0f} ms; collections gen0/1/2 "
              f"{ngc[0]}/{ngc[1]}/{ngc[2]} (longest {gcms[0]:.1f}/{gcms[1]:.1f}/{gcms[2]:.1f} ms)")
        for k, tot, wu, cu, wr, cr, pr, g, gen, mach in slow:
            print(f"      step {k:2d}: update {tot:5.1f} = compute {wu:5.1f} (thread CPU {cu:5.1f}) + render "
                  f"{wr:5.1f} (thread CPU {cr:5.1f}, process CPU {pr:5.1f}); gc {g:4.1f} ms"
                  f"{f' (gen {gen})' if gen >= 0 else ''}{'; machine stall' if mach else ''}")
        return rows


def _trace_summary(label, rows, over) -> None:
    """Over all traced drag frames of a viewport and object set: what the slow ones (> ``over`` ms) have
    against the others (medians of compute, render and their CPU; collections; machine stalls)."""
    if not rows:
        return
    a = np.array([r[:8] for r in rows], dtype=float)
    gen = np.array([r[8] for r in rows])
    mach = np.array([r[9] for r in rows])
    slow = a[:, 1] > over
    first = a[:, 0] == 0
    for name, sel in (("slow", slow), ("others", ~slow)):
        if not sel.any():
            continue
        m = np.median(a[sel], axis=0)
        print(f"  trace {label} {name:6s} ({sel.sum():3d} frames): update {m[1]:5.1f}, compute {m[2]:5.1f} "
              f"(CPU {m[3]:5.1f}), render {m[4]:5.1f} (thread CPU {m[5]:5.1f}, process {m[6]:5.1f}); with a "
              f"collection {np.sum(gen[sel] >= 0)} (gen 2: {np.sum(gen[sel] == 2)}), first step "
              f"{np.sum(first & sel)}, machine stall {np.sum(mach[sel])}")


def _lab_rows(app, win, rows, presets, steps, sentinel, summary, viewport, trace=None) -> None:
    """One pass of the ``bench_lab`` rows in ``win`` (see there); ``trace`` (ms): print the drag
    frames slower than that with their parts (:class:`_FrameTrace`)."""
    from qtpy.QtCore import QTimer

    from congviz.core.lab import PRESET_NAMES

    for objects, vis, drag in rows:
        for name in presets or PRESET_NAMES:
            win.load_preset(name)
            win.set_visible(vis)
            while win.busy:
                app.processEvents()
            app.processEvents()
            b0 = win.state.a[0] + win.state.e[0]
            ticks: list[float] = []
            timer = QTimer()
            timer.setInterval(10)
            timer.timeout.connect(lambda ticks=ticks: ticks.append(time.perf_counter()))
            win.update_times.clear()
            win.update_split.clear()
            getattr(win, "numbers_times", []).clear()
            loop, frame = [], []
            win.set_dragging(drag)
            tr = _FrameTrace(win) if trace is not None and drag else None
            timer.start()
            for k in range(steps):
                t = 2 * np.pi * k / steps
                ts = time.perf_counter()
                win.move_handle(0, b0 + 0.3 * np.array([np.cos(t) - 1, np.sin(t), 0.2 * np.sin(2 * t)]))
                while win.busy:  # the update, then (while dragging) its render and numbers in later turns
                    app.processEvents()
                t0 = time.perf_counter()
                app.processEvents()
                t1 = time.perf_counter()
                loop.append(t1 - t0)
                frame.append(t1 - ts)
            timer.stop()
            if tr is not None:
                tr.close()
            u = 1e3 * np.array(win.update_times)
            comp, rend = (1e3 * np.median(np.array(win.update_split), axis=0)).tolist()
            nt = getattr(win, "numbers_times", [])  # (empty: the numbers are timed within compute)
            nums = 1e3 * float(np.median(nt)) if nt else float("nan")
            loop, frame = 1e3 * np.array(loop), 1e3 * np.array(frame)
            win.set_dragging(False)
            while win.busy:
                app.processEvents()
            gmax, _, _, gown, _ = split_gaps(ticks, ticks[0] if ticks else 0, ticks[-1] if ticks else 0,
                                             sentinel.intervals())
            mode = "drag" if drag else "static"
            summary.setdefault((viewport, objects, drag), []).append((u, comp, rend, loop, gown, gmax, nums, frame))
            print(f"{viewport:6s} {name:11s} {objects + ' ' + mode:14s} {np.median(u):7.1f} "
                  f"{np.percentile(u, 90):7.1f} {u.max():7.1f} {comp:8.1f} {rend:7.1f} {nums:7.1f} "
                  f"{np.median(loop):6.1f} {loop.max():8.1f} "
                  f"{np.median(frame):6.1f} {frame.max():6.1f} {gown:5.0f} / {gmax:4.0f}", flush=True)
            if tr is not None:
                summary.setdefault(("trace", viewport, objects), []).extend(
                    tr.report(f"{viewport} {name} {objects}", None, trace, sentinel.intervals()))


def bench_lab(steps: int = 40, size=(1400, 900), presets=None, rounds: int = 2, viewports=("native", "qt"),
              objects=None, trace=None, markdown: bool = False) -> int:
    """Face lab (``congviz lab``): one drag step = the handle's callback, :meth:`LabWindow.refresh`
    (the objects = *compute*, then the VTK *render*; while dragging the render runs in the next
    event-loop turn and the *numbers* in the turn after it) and the event-loop turn that puts the
    frame on screen (Qt's paint and compose, *loop*). Per viewport (``native``: VTK's own X11 child
    window; ``qt``: pyvistaqt's QOpenGLWidget), preset and object set: median / p90 / max of
    *update* (= compute + render, target <= 50 ms), the medians of its parts, the median and max of
    *loop*, of *frame* (the whole step: callback to the frame on screen, numbers included) and the
    longest gap of a 10 ms ``QTimer`` on the GUI thread during the drag (*gap*, the longest the
    window could not react; gaps overlapping a machine stall of the sentinel process are reported
    apart). The rows are run ``rounds`` times, the viewports interleaved (other load hits both alike)."""
    from qtpy.QtWidgets import QApplication

    from congviz.app.lab import LabWindow
    from congviz.core.lab import DEFAULT_VISIBLE, OBJECT_KEYS, LabState

    app = QApplication.instance() or QApplication(["bench_app"])
    tmp = Path(tempfile.mkdtemp(prefix="congviz_bench_lab_"))
    sentinel = MachineStalls(tmp / "stalls.txt")
    print(f"face lab, window {size[0]}x{size[1]}, {steps} drag steps per row, {rounds} interleaved rounds (ms); "
          f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
          f"LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', '(default)')}")
    print("update = compute (objects) + render (VTK); numbers: their own turn while dragging; loop = Qt paint + "
          "compose after the step; frame = the whole step; gap = longest 10 ms-timer gap (own / with machine stalls)")
    print(f"{'view':6s} {'preset':11s} {'objects':14s} {'median':>7s} {'p90':>7s} {'max':>7s} {'compute':>8s} "
          f"{'render':>7s} {'numbers':>7s} {'loop':>6s} {'loop max':>8s} {'frame':>6s} {'f max':>6s} {'gap':>12s}")
    rows = [("vectors", ("vectors",), True), ("default", DEFAULT_VISIBLE, True), ("all", OBJECT_KEYS, True),
            ("all", OBJECT_KEYS, False)]
    if objects:  # e.g. "all-drag": only those rows
        rows = [r for r in rows if r[0] in objects or f"{r[0]}-{'drag' if r[2] else 'static'}" in objects]
    summary: dict = {}
    for _round in range(rounds):
        floor = _qt_floor(app, size, steps)
        print(f"{'':6s} {'(Qt floor)':11s} {'bare window':14s} loop {np.median(floor):6.1f} max {floor.max():6.1f}")
        summary.setdefault(("", "Qt floor", True), []).append((np.full(1, np.nan), np.nan, np.nan, floor))
        for viewport in viewports:
            try:
                win = LabWindow(LabState.from_preset("generic"), native=viewport == "native")
            except TypeError:  # a LabWindow without the native viewport (another checkout): as it is
                win, viewport = LabWindow(LabState.from_preset("generic")), "before"
            win.resize(*size)
            win.show()
            for _ in range(30):
                app.processEvents()
                time.sleep(0.01)
            _lab_rows(app, win, rows, presets, steps, sentinel, summary, viewport, trace)
            win.close()
            app.processEvents()
    sentinel.stop()
    print("\nper viewport and object set, all presets and rounds: update median / p90 / max; compute, render, "
          "numbers, loop medians; frame median / max; gap max (own)")
    worst: dict = {}
    md = ["| viewport, objects (drag) | update | compute, render, numbers, loop | frame median / max | longest gap |",
          "|---|---|---|---|---|"]
    for (viewport, objects, drag), res in summary.items():
        if viewport == "trace":
            _trace_summary(f"{objects} {drag}", res, trace)
            continue
        if objects == "Qt floor":
            lp = np.concatenate([r[3] for r in res])
            print(f"  {'Qt floor':25s} loop {np.median(lp):5.1f} median, {lp.max():5.1f} max")
            continue
        u = np.concatenate([r[0] for r in res])
        lp = np.concatenate([r[3] for r in res])
        fr = np.concatenate([r[7] for r in res])
        comp, rend, nums = (np.nanmedian([r[i] for r in res]) for i in (1, 2, 6))
        gown = np.nanmax([r[4] for r in res])
        label = f"{viewport} {objects} {'drag' if drag else 'static'}"
        print(f"  {label:25s} update {np.median(u):5.1f} / {np.percentile(u, 90):5.1f} / {u.max():5.1f}; "
              f"compute {comp:5.1f}, render {rend:5.1f}, numbers {nums:5.1f}, loop {np.median(lp):5.1f} "
              f"(max {lp.max():5.1f}); frame {np.median(fr):5.1f} / {fr.max():5.1f}; gap {gown:5.0f}")
        names = {"vectors": "vectors only", "default": "default objects", "all": "all 13 objects"}
        row = f"{'pyvistaqt' if viewport == 'qt' else viewport}, {names.get(objects, objects)}"
        row += "" if drag else ", full detail (not dragging)"
        md.append(f"| {row} | {np.median(u):.1f} / {np.percentile(u, 90):.1f} / {u.max():.1f} "
                  f"| {comp:.1f}, {rend:.1f}, {nums:.1f}, {np.median(lp):.1f} "
                  f"| {np.median(fr):.1f} / {fr.max():.1f} | {gown:.0f} |")
        if drag:
            worst[viewport] = max(worst.get(viewport, 0.0), float(np.median(u)))
    for viewport, w in worst.items():
        print(f"{viewport}: worst median update while dragging {w:.1f} ms (target <= 50 ms)")
    if markdown:
        print("\n" + "\n".join(md))
    print(f"load average at the end {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=int, default=250)
    ap.add_argument("--nv", type=int, default=200)
    ap.add_argument("--noise", type=float, default=0.3)
    ap.add_argument("--runs", default="v2,v1", help="analyses to time: v1, v2, v3 (v1 with 3 iterations)")
    ap.add_argument("--rotate", action="store_true",
                    help="also rotate the camera (one step every 50 ms) during an extra v2 run and time the frames")
    ap.add_argument("--lab", action="store_true",
                    help="only the face lab: time one update while dragging a tip (target <= 50 ms)")
    ap.add_argument("--lab-steps", type=int, default=40, help="drag steps per preset for --lab")
    ap.add_argument("--lab-presets", default="", help="comma-separated presets for --lab (default: all)")
    ap.add_argument("--lab-rounds", type=int, default=2, help="interleaved rounds of the --lab rows")
    ap.add_argument("--lab-viewports", default="native,qt",
                    help="comma-separated lab viewports for --lab: native (VTK's X11 window), qt (pyvistaqt)")
    ap.add_argument("--lab-trace", type=float, default=None, metavar="MS",
                    help="for --lab: print the drag frames slower than MS ms with their parts (compute, render, "
                         "their CPU, garbage collections, machine stalls)")
    ap.add_argument("--lab-objects", default="",
                    help="comma-separated rows for --lab: vectors, default, all, all-drag, all-static (default: all)")
    ap.add_argument("--markdown", action="store_true", help="for --lab: end with a Markdown table")
    ap.add_argument("--mesh", type=Path, help="open this mesh instead (report the blocks of opening it)")
    ap.add_argument("--subdivide", type=int, default=0, help="midpoint-subdivide --mesh this many times first")
    ap.add_argument("--repeat", type=int, default=3, help="--mesh: how many times to open it")
    args = ap.parse_args(argv)
    if args.lab:
        return bench_lab(args.lab_steps, presets=args.lab_presets.split(",") if args.lab_presets else None,
                         rounds=args.lab_rounds, viewports=tuple(args.lab_viewports.split(",")),
                         objects=tuple(args.lab_objects.split(",")) if args.lab_objects else None,
                         trace=args.lab_trace, markdown=args.markdown)
    if args.mesh is not None:
        path = args.mesh
        if args.subdivide:
            path = Path(tempfile.mkdtemp(prefix="congviz_bench_")) / f"{args.mesh.stem}_sub{args.subdivide}.ply"
            n = subdivided_copy(args.mesh, path, args.subdivide)
            print(f"mesh: {args.mesh.name} midpoint-subdivided {args.subdivide}× → {n} faces")
        return bench_open(path, args.repeat)

    from qtpy.QtCore import QSettings, QTimer
    from qtpy.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(["bench_app"])
    from congviz.app.window import MainWindow

    tmp = Path(tempfile.mkdtemp(prefix="congviz_bench_"))
    sentinel = MachineStalls(tmp / "stalls.txt")
    obj = tmp / "torus_noisy.obj"
    n_faces = make_mesh(obj, args.nu, args.nv, args.noise)
    win = MainWindow(qsettings=QSettings(str(tmp / "s.ini"), QSettings.Format.IniFormat), persist=False)
    win.set_error_handler(lambda msg: print(f"error: {msg}"))  # no modal dialog in a benchmark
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
        return split_gaps(ticks, t0, t1, sentinel.intervals())

    sp = win.settings_panel
    sp.auto_run.setChecked(False)
    runs = [r.strip() for r in args.runs.split(",") if r.strip()]
    print(f"mesh: {obj.name}, {n_faces} faces")

    durations: list[float] = []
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
        gmax, g99, n, own, big = gaps(t0, t1)
        inside = gaps(shown.get("mesh", t0) + 0.5, shown["analysis"] - 0.05)
        if i == 0:
            print(f"first frame (open → bare mesh drawn): {shown['mesh'] - t0:.2f} s")
        print(f"{run}: coloured result after {shown['analysis'] - t0:.2f} s "
              f"(analysis {a.seconds:.2f} s, {a.iterations} iterations, c = {a.residual_c:.3e})")
        print(f"    event loop from open to result: {n} ticks of 10 ms, max gap {gmax:.0f} ms "
              f"(not a machine stall: {own:.0f} ms), p99 {g99:.0f} ms; gaps over 50 ms: {_fmt_big(big)}")
        print(f"    while only the worker computes (mesh drawn → result): max gap {inside[0]:.0f} ms "
              f"(not a machine stall: {inside[3]:.0f} ms), p99 {inside[1]:.0f} ms")
        if "mesh" in shown:
            print(f"    (mesh drawn at {shown['mesh'] - t0:.2f} s, result drawn at {shown['analysis'] - t0:.2f} s)")
        durations.append(t1 - t0)

    if args.rotate:
        # a user turning the view while the optimiser runs: frames rendered on the GUI thread
        frames: list[float] = []

        def turn():
            t = time.perf_counter()
            win.viewport.plotter.camera.azimuth += 2.0
            win.viewport.plotter.render()
            frames.append(time.perf_counter() - t)

        spin = QTimer()
        spin.setInterval(50)
        spin.timeout.connect(turn)
        sp.normality.setCurrentIndex(sp.normality.findData(2))
        sp.regularization.setText("0.0011")  # a new setting: not a cached result
        ticks.clear()
        timer.start()
        t0 = time.perf_counter()
        win.run()
        spin.start()
        wait(lambda: not win.busy)
        spin.stop()
        t1 = time.perf_counter()
        timer.stop()
        gmax, g99, n, own, big = gaps(t0, t1)
        f = np.array(frames) * 1000
        print(f"v2 while rotating the view: {len(f)} frames in {t1 - t0:.1f} s, frame median {np.median(f):.0f} ms, "
              f"p95 {np.percentile(f, 95):.0f} ms, max {f.max():.0f} ms; event loop max gap {gmax:.0f} ms "
              f"(not a machine stall: {own:.0f} ms), p99 {g99:.0f} ms")

    # idle baseline: the same window, nothing running, as long as the longest run
    ticks.clear()
    timer.start()
    t0 = time.perf_counter()
    idle_for = min(max(durations), 60.0)
    wait(lambda: time.perf_counter() - t0 > idle_for)
    t1 = time.perf_counter()
    timer.stop()
    gmax, g99, n, own, big = gaps(t0, t1)
    print(f"idle baseline ({idle_for:.0f} s, no analysis): max gap {gmax:.0f} ms (not a machine stall: {own:.0f} ms), "
          f"p99 {g99:.0f} ms; gaps over 50 ms: {_fmt_big(big)}")
    st = [b - a for a, b in sentinel.intervals()]
    print(f"machine stalls seen by the sentinel process over the whole benchmark: {len(st)} over 20 ms, "
          f"longest {max(st) * 1000 if st else 0:.0f} ms")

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
    sentinel.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
