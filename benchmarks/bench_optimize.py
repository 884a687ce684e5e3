"""Micro-benchmark of :func:`congviz.core.optimize.optimize_normals` alone, against another checkout.

    python benchmarks/bench_optimize.py [--cases torus100k,ico82k,...] [--base /path/to/other/tree]
                                     [--repeat 5] [--rounds 3] [--json]

Each case is the exact call that ``analyze`` makes (its initial normals, μ, boundary mask and edges are
captured once from ``analyze`` with a recording wrapper and cached under ``$TMPDIR/congviz_bench_opt``),
or a variant of it (another version, μ, free boundary). Per round, this tree and ``--base`` (e.g. a
detached worktree at ``main``) each run the case in a fresh process, alternately: ``--repeat`` calls,
the median of their CPU times (``time.process_time``: what the wall time is on a quiet machine, and
far steadier under load) reported, and the results of the last call saved. The table gives per case the median
over the rounds of both trees' medians, their ratio, and the largest differences of the results: final
normals (max |Δe|), relative ``c`` and ``c_initial`` (against the larger), the larger ``n``
(Σ(|e|² − 1)²: round-off, ~1e-30), Gauss-Newton steps, CG iterations and ``converged``.
``--profile`` prints a line profile of one call (line_profiler) instead.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
CACHE = Path(tempfile.gettempdir()) / "congviz_bench_opt"

#: name -> (mesh spec, analyze overrides, optimize_normals overrides on the captured call)
CASES = {
    "torus100k": (("torus", (316, 158)), {}, {}),
    "ico82k": (("icosphere", 6), {}, {}),
    "bunny": (("file", "assets/bunny.obj"), {}, {}),
    "fandisk": (("file", "assets/real/fandisk.obj"), {}, {}),
    "rocker": (("file", "assets/real/rocker-arm.obj"), {}, {}),
    "homer": (("file", "assets/real/homer.obj"), {}, {}),
    "torus1M": (("torus", (1000, 500)), {}, {}),
    # an open mesh (boundary), fixed and free boundary normals
    "saddle100k": (("saddle", 224), {}, {}),
    "saddle100k-free": (("saddle", 224), {"free_boundary": True}, {}),
    # versions 1 and 3, small μ (the paper's set-up), the noisy default
    "torus100k-v1": (("torus", (316, 158)), {"normality": 1}, {}),
    "torus100k-v3": (("torus", (316, 158)), {"normality": 3}, {}),
    "bunny-v1": (("file", "assets/bunny.obj"), {"normality": 1}, {}),
    "bunny-v3": (("file", "assets/bunny.obj"), {"normality": 3}, {}),
    "torus100k-mu1e-3": (("torus", (316, 158)), {"regularization": 1e-3}, {}),
    "bunny-mu1e-3": (("file", "assets/bunny.obj"), {"regularization": 1e-3}, {}),
    "fandisk-mu1e-3-v3": (("file", "assets/real/fandisk.obj"), {"regularization": 1e-3, "normality": 3}, {}),
    "saddle100k-mu1e-3": (("saddle", 224), {"regularization": 1e-3}, {}),
    "saddle100k-free-v3": (("saddle", 224), {"free_boundary": True, "normality": 3}, {}),
    "torus100k-noisy": (("torus", (316, 158), 0.1), {}, {}),
    "saddle100k-noisy": (("saddle", 224, 0.1), {}, {}),
    "bunny-noisy": (("file", "assets/bunny.obj", 0.1), {}, {}),
}
DEFAULT = "torus100k,ico82k,bunny,rocker,torus1M"


def _mesh(spec):
    import numpy as np

    from congviz.core import surfaces as S
    from congviz.core.io import load_mesh
    from congviz.core.mesh import TriMesh

    kind, param = spec[0], spec[1]
    if kind == "file":
        m = load_mesh(str(HERE / param))[0]
    elif kind == "torus":
        m = S.torus_mesh(*param)
    elif kind == "icosphere":
        m = S.icosphere_mesh(param)
    else:
        m = S.saddle_mesh(param)
    if len(spec) > 2:  # isotropic Gaussian vertex noise, in mean edge lengths (seed 1)
        v, f = np.asarray(m.vertices), np.asarray(m.faces)
        h = float(np.linalg.norm(v[m.edges[:, 1]] - v[m.edges[:, 0]], axis=1).mean())
        v = v + spec[2] * h * np.random.default_rng(1).standard_normal(v.shape)
        m = TriMesh(v, f)
    return m


def capture(name):
    """The arguments of ``analyze``'s ``optimize_normals`` call for the case (cached npz + json)."""
    import numpy as np

    path = CACHE / f"{name}.npz"
    if path.exists():
        return path
    CACHE.mkdir(exist_ok=True)
    import congviz.core.analysis as analysis

    spec, settings, extra = CASES[name]
    got = {}
    inner = analysis.optimize_normals

    def recording(*a, **k):
        got["args"], got["kwargs"] = a, k
        return inner(*a, **k)

    analysis.optimize_normals = recording
    try:
        analysis.analyze(_mesh(spec), **settings)
    finally:
        analysis.optimize_normals = inner
    v, f, e0 = (np.asarray(x) for x in got["args"])
    k = dict(got["kwargs"])
    arrays = {"vertices": v, "faces": f, "e0": e0, "edges": np.asarray(k.pop("edges")),
              "boundary_mask": np.asarray(k.pop("boundary_mask"))}
    k.pop("progress", None), k.pop("cancel", None)
    k.update(extra)
    np.savez(path, **arrays, kwargs=json.dumps(k))
    return path


def _load(name):
    import numpy as np

    z = np.load(capture(name))
    kw = json.loads(str(z["kwargs"]))
    return z["vertices"], z["faces"], z["e0"], dict(kw, edges=z["edges"], boundary_mask=z["boundary_mask"])


def run(name, repeat, out):
    """Time ``repeat`` calls in this process (CPU time), save the last result to ``out``; print JSON."""
    import numpy as np

    import congviz.core.optimize as O
    from congviz.core.optimize import optimize_normals

    v, f, e0, kw = _load(name)
    fn = optimize_normals.__wrapped__
    times, walls = [], []
    for _ in range(repeat):
        t, w = time.process_time(), time.perf_counter()
        rep = fn(v, f, e0, **kw)
        times.append(time.process_time() - t)
        walls.append(time.perf_counter() - w)
    np.savez(out, normals=rep.normals, c=rep.c, n=rep.n, c_initial=rep.c_initial, iterations=rep.iterations,
             converged=rep.converged, cg=rep.cg_iterations)
    print(json.dumps({"cpu": statistics.median(times), "wall": statistics.median(walls),
                      "iterations": rep.iterations, "cg": rep.cg_iterations, "converged": rep.converged,
                      "faces": len(f), "mu": kw["regularization"], "version": kw.get("version", 2),
                      "module": O.__file__}))


def profile(name):
    from line_profiler import LineProfiler

    import congviz.core.optimize as O

    v, f, e0, kw = _load(name)
    fn = O.optimize_normals.__wrapped__
    fn(v, f, e0, **kw)
    lp = LineProfiler(fn)
    lp.runcall(fn, v, f, e0, **kw)
    lp.print_stats(output_unit=1e-3)


def _child(tree, name, repeat, out):
    py = Path(tree) / ".venv" / "bin" / "python"
    py = py if py.exists() else Path(sys.executable)
    # PYTHONPATH puts the tree's own ``congviz`` ahead of the installed one (checked by the caller)
    cmd = [str(py), str(Path(__file__).resolve()), "--child", name, str(repeat), str(out)]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    res = subprocess.run(cmd, capture_output=True, text=True, cwd=tree, check=False, env=env)
    if res.returncode:
        raise SystemExit(f"{tree} {name}: {res.stderr.strip().splitlines()[-1] if res.stderr else res.returncode}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def compare(a, b):
    import numpy as np

    x, y = np.load(a), np.load(b)
    rel = lambda p, q: float(abs(p - q) / max(abs(p), abs(q), 1e-300))  # noqa: E731
    return {"de": float(np.abs(x["normals"] - y["normals"]).max()), "dc": rel(float(x["c"]), float(y["c"])),
            "n": max(float(x["n"]), float(y["n"])), "dc0": rel(float(x["c_initial"]), float(y["c_initial"])),
            "dit": int(x["iterations"]) - int(y["iterations"]), "dcg": int(x["cg"]) - int(y["cg"]),
            "conv": f"{bool(y['converged'])}/{bool(x['converged'])}"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=DEFAULT, help=f"comma-separated, of: {', '.join(CASES)} (or 'all')")
    ap.add_argument("--base", help="another checkout to compare with (e.g. a worktree at main)")
    ap.add_argument("--repeat", type=int, default=5, help="calls per process (median CPU time)")
    ap.add_argument("--rounds", type=int, default=3, help="processes per tree, alternating")
    ap.add_argument("--profile", action="store_true", help="line profile of one call per case (line_profiler)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--child", nargs=3, metavar=("CASE", "REPEAT", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        name, repeat, out = args.child
        run(name, int(repeat), out)
        return
    names = list(CASES) if args.cases == "all" else args.cases.split(",")
    for n in names:
        if n not in CASES:
            raise SystemExit(f"unknown case {n!r} (choose from {', '.join(CASES)})")
    rows = []
    for n in names:
        capture(n)
        if args.profile:
            print(f"== {n}")
            profile(n)
            continue
        trees = [("this", HERE)] + ([("base", Path(args.base).resolve())] if args.base else [])
        cpu = {t: [] for t, _ in trees}
        info = {}
        with tempfile.TemporaryDirectory() as tmp:
            for k in range(args.rounds):
                for t, tree in (trees if k % 2 == 0 else trees[::-1]):
                    info[t] = _child(tree, n, args.repeat, Path(tmp) / f"{t}.npz")
                    cpu[t].append(info[t]["cpu"])
            diff = compare(Path(tmp) / "this.npz", Path(tmp) / "base.npz") if args.base else {}
        row = {"case": n, "faces": info["this"]["faces"], "version": info["this"]["version"],
               "mu": info["this"]["mu"], "this_ms": 1e3 * statistics.median(cpu["this"]),
               "iterations": info["this"]["iterations"], "cg": info["this"]["cg"],
               "converged": info["this"]["converged"], "load": os.getloadavg()[0]}
        assert all(str(tree) in info[t]["module"] for t, tree in trees), info
        if args.base:
            row.update(base_ms=1e3 * statistics.median(cpu["base"]), **diff)
            row["ratio"] = row["this_ms"] / row["base_ms"]
        rows.append(row)
        if not args.json:
            s = (f"{n:20s} F={row['faces']:8d} v{row['version']} mu={row['mu']:<6g} this {row['this_ms']:8.1f} ms"
                 f"  GN {row['iterations']} CG {row['cg']} conv {row['converged']}")
            if args.base:
                s += (f" | base {row['base_ms']:8.1f} ms ratio {row['ratio']:.2f} | max|de| {row['de']:.1e}"
                      f" dc {row['dc']:.1e} n {row['n']:.0e} dc0 {row['dc0']:.1e} dGN {row['dit']} dCG {row['dcg']}"
                      f" conv(base/this) {row['conv']}")
            print(s + f"  load {row['load']:.2f}", flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
