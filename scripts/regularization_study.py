"""How the proximity weight μ of the fixed-vertex optimisation trades normality for accuracy.

    python scripts/regularization_study.py [--mus 0,1e-4,1e-3,1e-2,1e-1] [--markdown]

For each μ (at unit average edge length) and each analytic surface: the residual c, the mean angle
between optimised and initial normals (drift), max β, and the relative RMS error of H and K over
faces against the analytic values (relative to max |true|). This study chose the default μ = 1e-3.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from congviz.core import surfaces as S  # noqa: E402
from congviz.core.curvature import face_curvatures  # noqa: E402
from congviz.core.normals import vertex_normals  # noqa: E402
from congviz.core.optimize import optimize_normals  # noqa: E402

CASES = [
    ("sphere (5k)", lambda: S.icosphere_mesh(4), S.sphere()),
    ("sphere (20k)", lambda: S.icosphere_mesh(5), S.sphere()),
    ("ellipsoid (5k)", lambda: S.ellipsoid_mesh(4), S.ellipsoid()),
    ("torus (12k)", lambda: S.torus_mesh(110, 55), S.torus()),
]


def study(mus, normals="area"):
    rows = []
    for name, make, surf in CASES:
        m = make()
        Ht, Kt = surf.curvature(surf.project(m.face_barycenters))
        e0 = vertex_normals(m, normals)
        c0 = face_curvatures(m.vertices, m.faces, e0)
        rows.append((name, "initial", float("nan"), 0.0, float(c0.beta.max()),
                     100 * S.relative_rms_error(c0.H, Ht), 100 * S.relative_rms_error(c0.K, Kt), 0.0))
        for mu in mus:
            t = time.perf_counter()
            rep = optimize_normals(m.vertices, m.faces, e0, regularization=mu, max_iterations=60,
                                   boundary_mask=m.boundary_vertex_mask)
            dt = time.perf_counter() - t
            c = face_curvatures(m.vertices, m.faces, rep.normals)
            drift = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", rep.normals, e0), -1, 1))).mean()
            rows.append((name, f"{mu:g}", rep.c, drift, float(c.beta.max()), 100 * S.relative_rms_error(c.H, Ht),
                         100 * S.relative_rms_error(c.K, Kt), dt))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mus", default="0,1e-4,1e-3,1e-2,1e-1")
    ap.add_argument("--normals", default="area")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    mus = [float(x) for x in args.mus.split(",")]
    rows = study(mus, args.normals)
    if args.markdown:
        print("| mesh | μ | c | drift (°) | β max (°) | H error % | K error % | time (s) |")
        print("|---|---|---|---|---|---|---|---|")
        for r in rows:
            c = "–" if np.isnan(r[2]) else f"{r[2]:.2e}"
            print(f"| {r[0]} | {r[1]} | {c} | {r[3]:.2f} | {r[4]:.2f} | {r[5]:.3f} | {r[6]:.3f} | {r[7]:.2f} |")
    else:
        for r in rows:
            print(f"{r[0]:15s} mu={r[1]:>8s} c={r[2]:.2e} drift={r[3]:6.2f}° beta_max={r[4]:6.2f}° "
                  f"H {r[5]:7.3f}% K {r[6]:7.3f}% ({r[7]:.2f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
