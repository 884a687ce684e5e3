"""Rank correlations of face H on a coarse model against its Loop-subdivided refinement (a truth where
none is given).

    python benchmarks/subdivision_truth.py MESH... [--levels 1,2,3] [--markdown]

A low-poly model (a teapot, a monkey head) has no analytic surface, and the usual reference, the jet
fit's H, is itself unreliable on it (its 24 nearest neighbours cross the gaps between lid, spout and
body). The smooth surface the coarse model stands for is taken here as its Loop subdivision
(``trimesh.remesh.subdivide_loop``, ``--levels`` times, 4^k faces per coarse face): on the fine mesh
the estimators have many vertices per feature, and where they agree with one another (their
ρ on the fine mesh is printed) its H is a truth for the coarse one. Loop subdivision smooths creases
and open boundaries, so near those it is one smooth surface among several.

Per mesh and level: the Spearman ρ on the fine mesh between the default, the jet fit and libigl; then
for each estimator on the coarse mesh (the default, the vertex patch with straight edges, the jet fit,
libigl) its ρ with each fine estimator's H averaged (by area) over the 4^k fine faces of every coarse
face, and its ρ with the coarse jet fit (what ``benchmarks/corpus.py`` reports).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from accuracy import print_table  # benchmarks/accuracy.py (this folder is on the path of a script)

from congviz.core.analysis import analyze
from congviz.core.io import load_mesh
from congviz.core.mesh import TriMesh


def _igl_face_H(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    import igl

    _, _, k1, k2, *_ = igl.principal_curvature(v, f)
    return (-0.5 * (k1 + k2))[f].mean(axis=1)  # libigl's H > 0 on an outward sphere


def _rho(x: np.ndarray, y: np.ndarray) -> float:
    from scipy.stats import spearmanr

    ok = np.isfinite(x) & np.isfinite(y)
    return float(spearmanr(x[ok], y[ok])[0]) if ok.sum() > 2 else float("nan")


def _area(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    return 0.5 * np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)


def coarse_means(H: np.ndarray, area: np.ndarray, children: int) -> np.ndarray:
    """The area-weighted mean of the fine faces' ``H`` over each coarse face's ``children`` descendants
    (``subdivide_loop`` writes the four children of face ``f`` as faces ``4f … 4f + 3``)."""
    ok = np.isfinite(H)
    w = np.where(ok, area, 0.0)
    num = (np.where(ok, H, 0.0) * w).reshape(-1, children).sum(axis=1)
    den = w.reshape(-1, children).sum(axis=1)
    return np.where(den > 0, num / np.where(den > 0, den, 1.0), np.nan)


def study(path: str, levels: list[int]) -> list[list[str]]:
    from trimesh.remesh import subdivide_loop

    mesh, _ = load_mesh(path)
    mesh = TriMesh(mesh.vertices, mesh.faces, name=mesh.name)
    coarse = {"default": analyze(mesh).H, "vertex patch": analyze(mesh, patch="vertex").H,
              "jet": analyze(mesh, method="jet").H, "libigl": _igl_face_H(mesh.vertices, mesh.faces)}
    rows = []
    for k in levels:
        v, f = subdivide_loop(mesh.vertices, mesh.faces, iterations=k)
        fine_mesh = TriMesh(v, f, name=f"{mesh.name} loop {k}")
        fine = {"default": analyze(fine_mesh).H, "jet": analyze(fine_mesh, method="jet").H,
                "libigl": _igl_face_H(v, f)}
        a = _area(v, f)
        truth = {n: coarse_means(H, a, 4**k) for n, H in fine.items()}
        agree = "; ".join(f"{x}/{y} {_rho(fine[x], fine[y]):.3f}"
                          for x, y in (("default", "jet"), ("default", "libigl"), ("jet", "libigl")))
        for name, H in coarse.items():
            rows.append([mesh.name or path, str(mesh.n_faces), f"{k} ({len(f)} faces)", agree, name,
                         *(f"{_rho(H, t):.3f}" for t in truth.values()), f"{_rho(H, coarse['jet']):.3f}"])
        print(f"# done {path} level {k}", file=sys.stderr, flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("meshes", nargs="+")
    ap.add_argument("--levels", default="1,2,3", help="Loop subdivision levels (comma-separated)")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    levels = [int(x) for x in args.levels.split(",")]
    head = ["mesh", "faces", "Loop level", "fine ρ default/jet; default/libigl; jet/libigl", "coarse estimator",
            "ρ vs fine default", "ρ vs fine jet", "ρ vs fine libigl", "ρ vs coarse jet"]
    rows = [r for p in args.meshes for r in study(p, levels)]
    print_table(head, rows, args.markdown)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
