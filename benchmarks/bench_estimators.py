#!/usr/bin/env python
"""Benchmark of the comparison estimators (jet fit, normal cycles) against ``igl.principal_curvature``.

Standalone: ``python benchmarks/bench_estimators.py [--faces 100000] [--repeat 3]``. Times the whole
computation from vertex/face arrays already in memory (a fresh :class:`TriMesh` each run, so the
mesh combinatorics are included, as libigl builds its own), the median over ``--repeat`` runs,
on a torus (R = 1, r = 0.4, regular grid) and an icosphere, both with about ``--faces`` faces.
Also prints the accuracy (relative RMS of H and K against the analytic values, percent, docs/accuracy.md
definition) so speed and accuracy come from the same run.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from congviz.core.estimators import (
    estimate_face_curvatures,
    jet_fit_curvatures,
    normal_cycle_curvatures,
)
from congviz.core.mesh import TriMesh


# ------------------------------------------------------------------------------------ meshes
def torus(n_faces: int, R: float = 1.0, r: float = 0.4):
    """Torus grid with ``nu = 2 nv`` and ``2 nu nv ≈ n_faces``; returns the mesh and exact H, K."""
    nv = max(8, int(round(np.sqrt(n_faces / 4))))
    nu = 2 * nv
    u = np.linspace(0, 2 * np.pi, nu, endpoint=False)
    v = np.linspace(0, 2 * np.pi, nv, endpoint=False)
    U, V = (a.ravel() for a in np.meshgrid(u, v, indexing="ij"))
    pts = np.stack([(R + r * np.cos(V)) * np.cos(U), (R + r * np.cos(V)) * np.sin(U), r * np.sin(V)], 1)
    I, J = (a.ravel() for a in np.meshgrid(np.arange(nu), np.arange(nv), indexing="ij"))

    def vid(i, j):
        return (i % nu) * nv + (j % nv)

    a, b, c, d = vid(I, J), vid(I + 1, J), vid(I + 1, J + 1), vid(I, J + 1)
    faces = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    k_par, k_mer = -np.cos(V) / (R + r * np.cos(V)), -np.ones_like(V) / r
    return pts, faces, 0.5 * (k_par + k_mer), k_par * k_mer


def icosphere(n_faces: int):
    import trimesh

    sub = int(round(np.log(max(n_faces, 20) / 20) / np.log(4)))
    s = trimesh.creation.icosphere(subdivisions=sub, radius=1.0)
    v = np.asarray(s.vertices, dtype=float)
    return v, np.asarray(s.faces, dtype=np.int64), -np.ones(len(v)), np.ones(len(v))


def rel_rms(est, true):
    return 100.0 * float(np.sqrt(np.mean((est - true) ** 2)) / np.max(np.abs(true)))


def timed(fn, repeat: int):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


# ------------------------------------------------------------------------------------ estimators section
def bench_estimators(n_faces: int = 100_000, repeat: int = 3) -> list[dict]:
    """Jet fit / normal cycles / jet-to-faces vs ``igl.principal_curvature`` on ~``n_faces`` faces."""
    try:
        import igl
    except ImportError:  # pragma: no cover - optional
        igl = None
    rows = []
    for name, make in (("torus", torus), ("icosphere", icosphere)):
        v, f, H, K = make(n_faces)
        cases = {
            "jet (24 nn, deg 3)": lambda v=v, f=f: jet_fit_curvatures(TriMesh(v, f)),
            "normal cycles (2 rings)": lambda v=v, f=f: normal_cycle_curvatures(TriMesh(v, f)),
            "jet -> faces (FaceCurvatures)": lambda v=v, f=f: estimate_face_curvatures(TriMesh(v, f), "jet"),
        }
        t_igl = None
        if igl is not None:
            t_igl, res = timed(lambda v=v, f=f: igl.principal_curvature(v, f), repeat)
            k1, k2 = res[2], res[3]
            rows.append(
                dict(mesh=name, faces=len(f), method="igl.principal_curvature", seconds=t_igl, ratio=1.0,
                     H=rel_rms(-0.5 * (k1 + k2), H), K=rel_rms(k1 * k2, K))
            )  # fmt: skip
        for label, fn in cases.items():
            t, vc = timed(fn, repeat)
            row = dict(mesh=name, faces=len(f), method=label, seconds=t, ratio=t / t_igl if t_igl else float("nan"))
            if hasattr(vc, "n_vertices"):
                row.update(H=rel_rms(vc.H, H), K=rel_rms(vc.K, K))
            rows.append(row)
    return rows


def print_rows(rows: list[dict]) -> None:
    print(f"{'mesh':10s} {'faces':>7s}  {'method':32s} {'seconds':>8s} {'÷ igl':>6s} {'H %':>7s} {'K %':>7s}")
    for r in rows:
        h = f"{r['H']:7.3f}" if "H" in r else f"{'':7s}"
        k = f"{r['K']:7.3f}" if "K" in r else f"{'':7s}"
        print(f"{r['mesh']:10s} {r['faces']:7d}  {r['method']:32s} {r['seconds']:8.3f} {r['ratio']:6.2f} {h} {k}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print_rows(bench_estimators(args.faces, args.repeat))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
