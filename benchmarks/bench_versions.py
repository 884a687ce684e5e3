"""Time ``analyze`` of two (or more) checkouts of congviz on the same meshes, alternately.

    python benchmarks/bench_versions.py OLD_CHECKOUT NEW_CHECKOUT [...] [--meshes torus100k,icosphere82k]
                                     [--rounds 3] [--runs 3]

For the regression question "are the regular meshes slower than at commit X?": check X out in a
second worktree (``git worktree add --detach ../old X``) and pass both folders. Per round, every
checkout runs in a fresh process (its own ``congviz`` first through ``PYTHONPATH``, this
interpreter's packages): the mesh is built by that checkout's ``congviz.core.surfaces`` (or read by its
``load_mesh`` when the name is a file), ``analyze`` runs once to warm up and then ``--runs``
times; the process reports the median wall and CPU time (``time.process_time``: all threads).
The checkouts alternate round by round, so other load on the machine hits them alike; the median
over rounds is printed with the 1-minute load average. CPU time moves far less than wall time
under load and is the number to compare there.

``--process`` (mesh files only): instead, per round and checkout the whole default command
``python -m congviz analyze FILE --json --quiet`` as a process (interpreter start and imports included)
and, after the checkouts, a libigl process on the same file (``igl.read_triangle_mesh`` +
``igl.principal_curvature``, the snippet of ``benchmarks/corpus.py``); per checkout the median process
wall and CPU seconds (``RUSAGE_CHILDREN``), the process ratio (to libigl's whole process) and the
in-process ratio (congviz's own ``analyze``, load included, to libigl's read + curvature), medians
over the rounds.

Meshes: ``torus10k`` (70×70), ``icosphere20k`` (subdivision 5), ``torus100k`` (316×158),
``icosphere82k`` (6), ``torus1M`` (1000×500), ``icosphere1M`` (8), or a mesh file path.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

MESHES = {
    "torus10k": ("torus", (70, 70)), "icosphere20k": ("icosphere", 5),
    "torus100k": ("torus", (316, 158)), "icosphere82k": ("icosphere", 6),
    "torus1M": ("torus", (1000, 500)), "icosphere1M": ("icosphere", 8),
}

_CHILD = r"""
import json, os, sys, time
from congviz.core import surfaces as S
from congviz.core.analysis import analyze
kind, param, runs = sys.argv[2], json.loads(sys.argv[3]), int(sys.argv[4])
def mesh():
    if kind == "torus":
        return S.torus_mesh(*param)
    if kind == "icosphere":
        return S.icosphere_mesh(param)
    from congviz.core.io import load_mesh
    return load_mesh(param)[0]
analyze(mesh())
wall, cpu = [], []
for _ in range(runs):
    m = mesh()
    t, c = time.perf_counter(), time.process_time()
    analyze(m)
    wall.append(time.perf_counter() - t)
    cpu.append(time.process_time() - c)
wall.sort(); cpu.sort()
print(json.dumps({"wall": wall[len(wall) // 2], "cpu": cpu[len(cpu) // 2], "load": os.getloadavg()[0]}))
"""


def _timed(cmd, env) -> tuple[float, float, str]:
    """``(wall, CPU, stdout)`` of one child process."""
    import resource
    import time

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{out.stderr.strip()}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, out.stdout


def processes(checkouts, files, rounds: int) -> int:
    """The ``--process`` table (see the module docstring)."""
    from corpus import _IGL_SNIPPET  # benchmarks/corpus.py (this folder is on the path of a script)

    for path in files:
        res: dict[str, list[tuple[float, float, float]]] = {d: [] for d in checkouts}
        igl = []
        for _ in range(rounds):
            for d in checkouts:
                tree = os.path.abspath(d)
                wall, cpu, out = _timed([sys.executable, "-m", "congviz", "analyze", path, "--json", "--quiet"],
                                        {**os.environ, "PYTHONPATH": tree})
                res[d].append((wall, cpu, json.loads(out)["seconds"]))
            wall, cpu, out = _timed([sys.executable, "-c", _IGL_SNIPPET, path, ""], dict(os.environ))
            igl.append((wall, cpu, json.loads(out.strip().splitlines()[-1])["seconds"]))
        iw = statistics.median(x[0] for x in igl)
        name = os.path.basename(path)
        print(f"{name:32s} libigl process {iw:.3f} s  CPU {statistics.median(x[1] for x in igl):.3f} s  "
              f"read + curvature {statistics.median(x[2] for x in igl):.3f} s  load {os.getloadavg()[0]:.1f}")
        for d, rows in res.items():
            pr = statistics.median(r[0] / i[0] for r, i in zip(rows, igl, strict=True))
            ir = statistics.median(r[2] / i[2] for r, i in zip(rows, igl, strict=True))
            wall, cpu, own = (statistics.median(r[k] for r in rows) for k in range(3))
            print(f"  {d:40s} process {wall:.3f} s  CPU {cpu:.3f} s  analyze {own:.3f} s"
                  f"  process ratio {pr:.2f}  in-process ratio {ir:.2f}", flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("checkouts", nargs="+", help="folders holding a congviz/ package")
    ap.add_argument("--meshes", default="torus100k,icosphere82k,torus10k,icosphere20k")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--process", action="store_true", help="whole CLI processes beside libigl's (mesh files)")
    args = ap.parse_args(argv)
    for d in args.checkouts:
        if not os.path.isdir(os.path.join(d, "congviz")):
            print(f"bench_versions.py: {d} has no congviz/ package", file=sys.stderr)
            return 2
    if args.process:
        return processes(args.checkouts, [os.path.abspath(m) for m in args.meshes.split(",")], args.rounds)
    for name in args.meshes.split(","):
        kind, param = MESHES.get(name, ("file", os.path.abspath(name)))
        res: dict[str, list[dict]] = {d: [] for d in args.checkouts}
        for _ in range(args.rounds):
            for d in args.checkouts:
                # run in the checkout with it on PYTHONPATH: its own ``congviz`` comes before the installed one
                tree = os.path.abspath(d)
                out = subprocess.run([sys.executable, "-c", _CHILD, tree, kind, json.dumps(param), str(args.runs)],
                                     capture_output=True, text=True, cwd=tree,
                                     env={**os.environ, "PYTHONPATH": tree})
                if out.returncode:
                    print(f"bench_versions.py: {d} failed on {name}:\n{out.stderr.strip()}", file=sys.stderr)
                    return 1
                res[d].append(json.loads(out.stdout.strip().splitlines()[-1]))
        for d, rows in res.items():
            med = {k: statistics.median(r[k] for r in rows) for k in ("wall", "cpu")}
            loads = [r["load"] for r in rows]
            per_round = ", ".join(f"{r['cpu']:.3f}" for r in rows)
            print(f"{name:14s} {d:40s} wall {med['wall']:7.3f} s  CPU {med['cpu']:7.3f} s  "
                  f"(CPU per round {per_round})  load {min(loads):.1f}-{max(loads):.1f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
