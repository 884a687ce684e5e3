"""Benchmark: moving-vertex optimisation (congviz.core.moving) at ~10k and ~100k faces.

Usage: python benchmarks/bench_moving.py [--sizes 10000,100000] [--iterations 10] [--solvers cg,direct]
       [--rtol 1e-3] [--weights paper|denoise|NAME=VALUE,...]

Meshes are regular tori (R = 1, r = 0.4) with 0.1-edge-length vertex noise and 0.05 rad normal
noise (so that there is something to do). Prints, per size and linear solver: faces, iterations,
linear solves, CG iterations, time, time per iteration, peak memory of the optimisation
(the process's peak RSS: run one size per
process for a clean number), c and n before/after and the vertex displacement.
The direct solver (SuperLU) is skipped above ``--direct-max`` faces (its fill-in makes it
impractical there).
"""

from __future__ import annotations

import argparse
import resource
import time

from congviz.core.moving import optimize_mesh_and_normals
from congviz.core.noise import add_noise
from congviz.core.surfaces import torus_mesh


def torus_with_faces(n_faces: int):
    nv = max(4, int(round((n_faces / 2 / 2.5) ** 0.5)))
    nu = max(4, int(round(n_faces / 2 / nv)))
    return torus_mesh(nu, nv)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,100000")
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--solvers", default="cg,direct")
    ap.add_argument("--direct-max", type=int, default=12000)
    ap.add_argument("--rtol", type=float, default=1e-3, help="CG relative tolerance (default 1e-3)")
    ap.add_argument("--weights", default="", help="weights or a preset, as analyze --weights (default: paper)")
    args = ap.parse_args(argv)
    from congviz.core.analysis import parse_weights

    weights = dict(parse_weights(args.weights)) or None
    for size in (int(s) for s in args.sizes.split(",")):
        mesh = torus_with_faces(size)
        noisy, normals = add_noise(mesh, 0.1, 0.05, seed=0)
        h = noisy.mean_edge_length
        for solver in args.solvers.split(","):
            if solver == "direct" and noisy.n_faces > args.direct_max:
                print(f"{noisy.n_faces:>7} faces  {solver:>6}: skipped (> --direct-max {args.direct_max})")
                continue
            t0 = time.perf_counter()
            rep = optimize_mesh_and_normals(noisy, normals, version=2, solver=solver,
                                            max_iterations=args.iterations, solver_rtol=args.rtol,
                                            weights=weights)
            dt = time.perf_counter() - t0
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux
            print(f"{noisy.n_faces:>7} faces  {solver:>6}: {rep.iterations} it "
                  f"({'converged' if rep.converged else 'not converged'}), {rep.solves} solves, "
                  f"{rep.cg_iterations} CG it, {dt:.2f} s ({dt / max(rep.iterations, 1):.2f} s/it), "
                  f"peak RSS {peak / 2**20:.0f} MiB, c {rep.c_initial:.3e} -> {rep.c:.3e}, "
                  f"n {rep.n_initial:.1e} -> {rep.n:.1e}, displacement max {rep.displacement_max / h:.3f} "
                  f"rms {rep.displacement_rms / h:.3f} edge lengths", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
