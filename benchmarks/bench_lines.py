"""Benchmark: trace a full even seeding of principal / asymptotic / torsal lines on a ~100k-face torus.

Usage: python benchmarks/bench_lines.py [--nu 400] [--nv 125] [--spacing 0.05] [--method face|vertex]

The torus (R = 1, r = 0.4) is a regular (u, v) grid with exact unit normals; the fields come from
the version-2 face curvatures. Prints the time of every stage.
"""

from __future__ import annotations

import argparse
import time

from congviz.core import lines as L
from congviz.core.curvature import face_curvatures
from congviz.core.surfaces import torus as torus_surface
from congviz.core.surfaces import torus_mesh


def torus(nu: int, nv: int, R: float = 1.0, r: float = 0.4):
    """Regular (u, v) grid torus and its exact unit normals."""
    mesh = torus_mesh(nu, nv, R, r)
    return mesh, torus_surface(R, r).normal(mesh.vertices)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=int, default=400)
    ap.add_argument("--nv", type=int, default=125)
    ap.add_argument("--spacing", type=float, default=0.05)
    ap.add_argument("--method", default="face", choices=["face", "vertex"])
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    mesh, n = torus(args.nu, args.nv)
    _ = mesh.face_adjacency, mesh.mean_edge_length
    t1 = time.perf_counter()
    curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
    t2 = time.perf_counter()
    print(f"mesh: {mesh.n_faces} faces, mean edge {mesh.mean_edge_length:.4f}, spacing {args.spacing} "
          f"({args.spacing / mesh.mean_edge_length:.1f} edges), method {args.method}")
    print(f"  build mesh + adjacency {t1 - t0:.2f} s, face curvatures {t2 - t1:.2f} s")
    a1, a2 = L.asymptotic_fields(curv)
    fields = [L.principal_field(curv, "max"), L.principal_field(curv, "min"), a1, a2]
    total = 0.0
    for fld in fields:
        t = time.perf_counter()
        pl = L.trace_even(mesh, fld, args.spacing, method=args.method)
        dt = time.perf_counter() - t
        total += dt
        print(f"  {fld.kind:14s} {dt:6.2f} s  {pl.n_lines:5d} lines  {pl.n_points:7d} points  "
              f"length {pl.lengths().sum():8.2f}  stops {pl.stop_counts()}")
    t = time.perf_counter()
    T = L.trace_torsal(mesh, n, spacing=args.spacing, method=args.method)
    dt = time.perf_counter() - t
    total += dt
    print(f"  {'torsal (1+2)':14s} {dt:6.2f} s  {T.on_a.n_lines:5d} lines  {T.on_a.n_points:7d} points  "
          f"{len(T.strip_faces)} strip triangles, flatness mean {T.flatness().mean():.1e}")
    print(f"total tracing {total:.2f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
