"""Benchmark the whole ``congviz analyze`` against load + libigl's ``principal_curvature``.

    python benchmarks/bench.py [--rows real,standin,10k,100k,1M] [--repeat 3] [--set key=value ...] [--json]
    python benchmarks/bench.py --rows denoise-scaling [--denoise-sizes 10000,30000,100000,300000,1000000]

Rows:

- ``real``: the real models in the repository (``assets/bunny.obj``, ``assets/real/*.obj``; see
  ``assets/real/README.md``), each read from its own file (``--meshes DIR``: OBJ files of the same
  names from elsewhere);
- ``standin``: real models Loop-subdivided (trimesh) up to the 100k-1M-face sizes that none of
  the real files has: spot ×16 (94k faces), homer ×16 (192k), bunny ×4 (225k); with ``1M`` also
  bunny ×16 (0.9M). They are labelled ``name×k``: smoother and more regular than a real scan;
- ``10k``, ``100k``, ``1M``: the regular icospheres and tori of docs/performance.md.

Each mesh runs in a fresh process (so the peak memory is the case's own). Meshes that are not files
are written to a binary PLY first. Per repeat, congviz and the anchor run back to back in the same
process (interleaved, so that other load on the machine slows both alike: the ratio is taken per
repeat and the median reported). congviz = ``load_mesh`` + ``analyze`` with its defaults (``--set`` overrides settings,
e.g. ``--set regularization=100``); anchor = ``igl.read_triangle_mesh`` + ``igl.principal_curvature``
on the same file. Reported per row: faces, load, compute, libigl (its load + curvature), ratio
(whole congviz / whole anchor; also as a ratio of the process CPU times, which moves less under load),
Gauss-Newton steps, CG iterations, converged, peak memory (RSS), and
the longest stretch of ``analyze`` without a cancel check (the app's worker can stop a run only at
those checks): its CPU time (this thread's: what the wall time is on an idle machine), its wall
time, and the two checks it lies between; plus the 1-minute load average when the row finished.

``--rows denoise-scaling``: the scaling table of ``--denoise`` against the default run
(docs/moving-vertices.md "Scan scale"): bench_denoise.py's whole-process runs on noisy
marching-cubes tori of ``--denoise-sizes`` faces (time, peak memory, Gauss-Newton steps, H error
against the exact torus), then the longest stretch between cancel checks of the app's cancellable
``--denoise`` at the largest size (``--denoise-cancel-size``, 0: not measured).

``--with estimators,lines,moving,app`` also runs the other benchmark scripts (bench_estimators.py:
jet fit and normal cycles at 100k faces beside libigl; bench_lines.py: a full seeding traced on a
100k-face torus; bench_moving.py: the joint vertex/normal optimisation; bench_app.py: first frame
and event-loop gaps).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import queue
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

REGULAR = {
    "10k": [("icosphere", 5), ("torus", (70, 70))],
    "100k": [("icosphere", 6), ("torus", (316, 158))],
    "1M": [("icosphere", 8), ("torus", (1000, 500))],
}
REAL = ["bunny", "spot", "fandisk", "cheburashka", "rocker-arm", "homer"]
#: (model, Loop subdivisions): 100k-250k faces; the 1M stand-in only with the 1M rows
STANDIN = [("spot", 2), ("homer", 2), ("bunny", 1)]
STANDIN_1M = [("bunny", 2)]


ASSETS = Path(__file__).resolve().parents[1] / "assets"


def _model(meshes, name) -> Path:
    if meshes:
        return Path(meshes) / f"{name}.obj"
    return ASSETS / f"{name}.obj" if name == "bunny" else ASSETS / "real" / f"{name}.obj"


def _make(kind, param):
    from congviz.core import surfaces as S

    if kind == "icosphere":
        return S.icosphere_mesh(param)
    return S.torus_mesh(*param)


def _write_ply(vertices, faces, path):
    import numpy as np

    V, F = len(vertices), len(faces)
    fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    fa = np.empty(F, fdt)
    fa["n"] = 3
    fa["i"] = faces
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {V}\nproperty double x\nproperty double y\n"
              f"property double z\nelement face {F}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as fh:
        fh.write(header.encode())
        fh.write(np.ascontiguousarray(vertices, "<f8").tobytes())
        fh.write(fa.tobytes())


def _prepare(spec, meshes, tmp) -> tuple[str, str]:
    """``(label, path)`` of the mesh file for a row spec."""
    kind, param = spec
    if kind == "real":
        return param, str(_model(meshes, param))
    path = os.path.join(tmp, "mesh.ply")
    if kind == "standin":
        import trimesh

        name, k = param
        m = trimesh.load(str(_model(meshes, name)), process=False, force="mesh")
        v, f = trimesh.remesh.subdivide_loop(m.vertices, m.faces, iterations=k)
        _write_ply(v, f, path)
        return f"{name}×{4 ** k}", path
    mesh = _make(kind, param)
    _write_ply(mesh.vertices, mesh.faces, path)
    return kind, path


class _CancelProbe:
    """A cancel callable that never cancels and records when (wall clock and this thread's CPU
    time) and from where it was asked.

    ``gaps`` gives the longest time between two checks inside the optimiser, the time from the start
    of ``analyze`` to the first check and from the last check to its end, and the longest stretch
    without a check over the whole run (start and end included) with the places it lies between.
    The CPU time of the stretch is what the wall time would be on an idle machine (under load the
    wall time of a stretch grows with the other jobs).
    """

    def __init__(self):
        self.times, self.cpu, self.where = [], [], []

    def __call__(self) -> bool:
        import traceback

        self.times.append(time.perf_counter())
        self.cpu.append(time.thread_time())
        f = traceback.extract_stack(limit=3)[0]  # the caller of linalg.is_cancelled
        self.where.append(f"{Path(f.filename).stem}.{f.name}")
        return False

    def gaps(self, start, end, cpu_start, cpu_end):
        import numpy as np

        t = self.times
        opt = [x for x, w in zip(t, self.where, strict=True) if w.startswith(("optimize.", "linalg."))]
        inner = float(np.max(np.diff(opt))) if len(opt) > 1 else 0.0
        wall = np.diff([start] + t + [end])
        cpu = np.diff([cpu_start] + self.cpu + [cpu_end])
        places = ["start"] + self.where + ["end"]
        k = int(np.argmax(cpu))
        return {"inner": inner, "before": (t[0] - start if t else end - start), "after": (end - t[-1] if t else 0.0),
                "longest_cpu": float(cpu[k]), "longest_wall": float(wall[k]), "longest_wall_any": float(wall.max()),
                "longest_between": f"{places[k]} → {places[k + 1]}", "polls": len(t)}


def _case(spec, meshes, repeat, overrides, queue):
    import igl

    import congviz.core.analysis as analysis
    from congviz.core.io import load_mesh

    reports = []
    inner = analysis.optimize_normals

    def recording(*a, **k):  # the report carries the CG count that Analysis does not
        rep = inner(*a, **k)
        reports.append(rep)
        return rep

    analysis.optimize_normals = recording
    with tempfile.TemporaryDirectory() as tmp:
        label, path = _prepare(spec, meshes, tmp)
        # warm-up on a tiny mesh: imports and first-call costs stay out of the timings
        tiny = os.path.join(tmp, "tiny.ply")
        warm = _make("icosphere", 1)
        _write_ply(warm.vertices, warm.faces, tiny)
        analysis.analyze(load_mesh(tiny)[0], **overrides)
        igl.principal_curvature(*igl.read_triangle_mesh(tiny))
        reports.clear()
        rows = []
        for _ in range(repeat):
            probe = _CancelProbe()
            t0, p0 = time.perf_counter(), time.process_time()
            m, _ = load_mesh(path)
            t1, c1 = time.perf_counter(), time.thread_time()
            res = analysis.analyze(m, cancel=probe, **overrides)
            t2, c2, p2 = time.perf_counter(), time.thread_time(), time.process_time()
            gaps = probe.gaps(t1, t2, c1, c2)
            v, f = igl.read_triangle_mesh(path)
            igl.principal_curvature(v, f)
            t3, p3 = time.perf_counter(), time.process_time()
            rep = reports[-1] if reports else None
            rows.append({"load": t1 - t0, "compute": t2 - t1, "igl": t3 - t2, "ratio": (t2 - t0) / (t3 - t2),
                         "cpu_ratio": (p2 - p0) / max(p3 - p2, 1e-9),
                         "steps": res.iterations, "cg": None if rep is None else rep.cg_iterations,
                         "converged": bool(res.converged), "cancel_gap": gaps["inner"], "before": gaps["before"],
                         "after": gaps["after"], "longest_cpu": gaps["longest_cpu"],
                         "longest_wall": gaps["longest_wall"], "longest_wall_any": gaps["longest_wall_any"],
                         "longest_between": gaps["longest_between"], "polls": gaps["polls"]})
    med = {k: statistics.median(r[k] for r in rows)
           for k in ("load", "compute", "igl", "ratio", "cpu_ratio", "cancel_gap", "before", "after", "longest_cpu",
                     "longest_wall", "longest_wall_any")}
    worst = max(rows, key=lambda r: r["longest_cpu"])
    queue.put({
        "mesh": label, "faces": int(m.n_faces), "load_s": med["load"], "compute_s": med["compute"],
        "igl_s": med["igl"], "ratio": med["ratio"], "ratios": [r["ratio"] for r in rows],
        "cpu_ratio": med["cpu_ratio"],
        "gauss_newton_steps": max(r["steps"] for r in rows), "cg_iterations": max((r["cg"] or 0) for r in rows),
        "converged": all(r["converged"] for r in rows), "max_iterations_reached": any(
            r["steps"] >= res.settings.max_iterations for r in rows),
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2,
        "longest_without_cancel_check_s": med["cancel_gap"], "before_first_check_s": med["before"],
        "after_last_check_s": med["after"], "longest_stretch_cpu_s": med["longest_cpu"],
        "longest_stretch_wall_s": med["longest_wall"], "longest_wall_stretch_any_s": med["longest_wall_any"],
        "longest_stretch_between": worst["longest_between"], "cancel_polls": worst["polls"],
        "load_average": os.getloadavg()[0], "repeats": repeat, "settings": overrides,
    })


def _parse_set(items):
    out = {}
    for item in items:
        key, _, value = item.partition("=")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def _specs(rows: list[str]):
    for row in rows:
        if row == "real":
            yield from (("real", name) for name in REAL)
        elif row == "standin":
            yield from (("standin", s) for s in STANDIN)
        elif row in REGULAR:
            yield from REGULAR[row]
            if row == "1M":
                yield from (("standin", s) for s in STANDIN_1M)
        else:
            raise SystemExit(f"bench.py: unknown row group {row!r} (real, standin, 10k, 100k, 1M)")


MARKDOWN_HEAD = ("| mesh | faces | load | compute | libigl (read + curvature) | ratio | CPU ratio | GN steps "
                 "| CG iterations | converged | peak memory | longest stretch without a cancel check (CPU / wall) |")


def markdown_table(rows: list[dict]) -> str:
    """The rows as the Markdown table of docs/performance.md (times in s, memory in GB)."""
    out = [MARKDOWN_HEAD, "|" + "---|" * MARKDOWN_HEAD.count(" | ") + "---|"]
    for r in rows:
        faces = f"{r['faces']:,}".replace(",", " ")
        out.append(f"| {r['mesh']} | {faces} | {r['load_s']:.2f} s | {r['compute_s']:.2f} s | {r['igl_s']:.2f} s "
                   f"| {r['ratio']:.2f} | {r['cpu_ratio']:.2f} | {r['gauss_newton_steps']} | {r['cg_iterations']} "
                   f"| {'yes' if r['converged'] else 'NO'} | {r['peak_rss_gb']:.2f} GB "
                   f"| {1e3 * r['longest_stretch_cpu_s']:.0f} / {1e3 * r['longest_stretch_wall_s']:.0f} ms |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="real,standin,10k,100k,1M")
    ap.add_argument("--sizes", help="old name of --rows")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--meshes", default=None, help="folder with the real .obj models (default: assets/)")
    ap.add_argument("--set", dest="overrides", action="append", default=[], help="analysis setting key=value")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--markdown", action="store_true", help="end with a Markdown table")
    ap.add_argument("--with", dest="extra", default="", help="also run: estimators,lines,moving,app,batch")
    ap.add_argument("--denoise-sizes", default="10000,30000,100000,300000,1000000",
                    help="faces of the noisy tori of --rows denoise-scaling")
    ap.add_argument("--denoise-cancel-size", type=int, default=1000000,
                    help="faces of the cancel-gap run of --rows denoise-scaling (0: none)")
    args = ap.parse_args(argv)
    if (args.sizes or args.rows) == "denoise-scaling":
        import bench_denoise

        cancel = ["--cancel-probe", str(args.denoise_cancel_size)] if args.denoise_cancel_size else []
        return bench_denoise.main(["--sizes", args.denoise_sizes, *cancel])
    overrides = _parse_set(args.overrides)
    ctx = mp.get_context("spawn")
    rows = []
    if not args.json:
        print("(congviz and libigl interleaved per repeat in one process; ratio = median over repeats of "
              "(load + analyze) / (igl read + principal_curvature))", flush=True)
    for spec in _specs((args.sizes or args.rows).split(",")):
        if spec[0] == "real" and not _model(args.meshes, spec[1]).exists():
            print(f"bench.py: {_model(args.meshes, spec[1])} not found, skipped", file=sys.stderr)
            continue
        big = spec[0] in ("icosphere", "torus") and spec[1] in (8, (1000, 500)) or spec == ("standin", ("bunny", 2))
        q = ctx.Queue()
        p = ctx.Process(target=_case, args=(spec, args.meshes, 1 if big else args.repeat, overrides, q))
        p.start()
        row = None
        while row is None:
            try:
                row = q.get(timeout=1.0)
            except queue.Empty:
                if not p.is_alive():  # the case failed (its traceback is on stderr)
                    print(f"bench.py: case {spec} failed (exit code {p.exitcode})", file=sys.stderr)
                    return 1
        p.join()
        rows.append(row)
        if not args.json:
            print(f"{row['mesh']:12s} {row['faces']:>8d} faces  load {row['load_s']:6.2f} s  compute "
                  f"{row['compute_s']:6.2f} s  libigl {row['igl_s']:6.2f} s  ratio {row['ratio']:5.2f} "
                  f"(CPU {row['cpu_ratio']:4.2f})  "
                  f"GN {row['gauss_newton_steps']:2d}  CG {row['cg_iterations']:5d}  "
                  f"{'converged' if row['converged'] else 'NOT converged'}  peak {row['peak_rss_gb']:.2f} GB  "
                  f"longest stretch without a cancel check {1e3 * row['longest_stretch_cpu_s']:.0f} ms CPU "
                  f"({1e3 * row['longest_stretch_wall_s']:.0f} ms wall; {row['longest_stretch_between']}), "
                  f"{row['cancel_polls']} checks  load {row['load_average']:.1f}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
    elif args.markdown:
        print()
        print(markdown_table(rows))
    import subprocess

    here = Path(__file__).resolve().parent
    for name in [x for x in args.extra.split(",") if x]:
        script = here / f"bench_{name}.py"
        if not script.exists():
            print(f"no benchmark {script.name}", file=sys.stderr)
            return 2
        print(f"\n== {script.name}", flush=True)
        subprocess.run([sys.executable, str(script)], check=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
