"""Benchmark ``analyze`` (load, normals, version-2 optimisation, curvatures) against libigl.

    python scripts/bench.py [--sizes 10k,100k,1M] [--repeat 3] [--json]

Each case runs in a fresh process (so peak memory is the case's own). The mesh is written to a
binary PLY first; "load" is congviz's loader on that file, "compute" is everything after it.
``igl.principal_curvature`` (libigl, ``pip install congviz[bench]``) is timed on the same mesh
in memory, and the ratio compute / igl is printed. Medians over ``--repeat`` runs.
``--with estimators,lines,moving,app`` also runs the other benchmark scripts in the same run
(scripts/bench_estimators.py: jet fit and normal cycles at 100k faces beside libigl;
bench_lines.py: a full seeding traced on a 100k-face torus; bench_moving.py: the joint
vertex/normal optimisation at 10k and 100k faces; bench_app.py: first frame and event-loop gaps).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SIZES = {
    "10k": [("icosphere", 5), ("torus", (70, 70))],
    "100k": [("icosphere", 6), ("torus", (316, 158))],
    "1M": [("icosphere", 8), ("torus", (1000, 500))],
}


def _make(kind, param):
    from congviz.core import surfaces as S

    if kind == "icosphere":
        return S.icosphere_mesh(param)
    return S.torus_mesh(*param)


def _write_ply(mesh, path):
    import numpy as np

    V, F = mesh.n_vertices, mesh.n_faces
    fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))])
    fa = np.empty(F, fdt)
    fa["n"] = 3
    fa["i"] = mesh.faces
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {V}\nproperty double x\nproperty double y\n"
              f"property double z\nelement face {F}\nproperty list uchar int vertex_indices\nend_header\n")
    with open(path, "wb") as fh:
        fh.write(header.encode())
        fh.write(np.ascontiguousarray(mesh.vertices, "<f8").tobytes())
        fh.write(fa.tobytes())


def _case(kind, param, repeat, queue):
    from congviz.core.analysis import analyze
    from congviz.core.io import load_mesh

    mesh = _make(kind, param)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "mesh.ply")
        _write_ply(mesh, path)
        loads, computes, its = [], [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            m, _ = load_mesh(path)
            t1 = time.perf_counter()
            res = analyze(m)
            t2 = time.perf_counter()
            loads.append(t1 - t0)
            computes.append(t2 - t1)
            its.append(res.iterations)
    rss_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    igl_t = None
    try:
        import igl

        if mesh.n_faces <= 2_000_000:
            ts = []
            for _ in range(repeat):
                t = time.perf_counter()
                igl.principal_curvature(mesh.vertices, mesh.faces)
                ts.append(time.perf_counter() - t)
            igl_t = statistics.median(ts)
    except ImportError:
        pass
    queue.put({
        "mesh": f"{kind}", "faces": mesh.n_faces, "load_s": statistics.median(loads),
        "compute_s": statistics.median(computes), "iterations": max(its), "peak_rss_gb": rss_gb,
        "igl_s": igl_t, "ratio": None if igl_t is None else statistics.median(computes) / igl_t,
        "ratio_with_load": None if igl_t is None else (statistics.median(loads) + statistics.median(computes)) / igl_t,
    })


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10k,100k,1M")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--with", dest="extra", default="", help="also run: estimators,lines,moving,app,batch")
    args = ap.parse_args(argv)
    ctx = mp.get_context("spawn")
    rows = []
    for size in args.sizes.split(","):
        for kind, param in SIZES[size]:
            q = ctx.Queue()
            p = ctx.Process(target=_case, args=(kind, param, 1 if size == "1M" else args.repeat, q))
            p.start()
            row = q.get()
            p.join()
            rows.append(row)
            if not args.json:
                igl_s = "-" if row["igl_s"] is None else f"{row['igl_s']:.2f}"
                ratio = "-" if row["ratio"] is None else f"{row['ratio']:.2f}"
                print(f"{row['mesh']:10s} {row['faces']:>8d} faces  load {row['load_s']:6.2f} s  "
                      f"compute {row['compute_s']:6.2f} s ({row['iterations']} it)  peak {row['peak_rss_gb']:.2f} GB  "
                      f"igl {igl_s} s  ratio {ratio}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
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
