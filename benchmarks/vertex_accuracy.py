"""Accuracy of congviz's curvatures at the vertices (Remark 4.3) beside the jet fit and libigl.

    python benchmarks/vertex_accuracy.py [--noise 0,0.1] [--surfaces sphere,...] [--real DIR] [--markdown]

Surfaces with exact curvature, three triangulation types: regular (icosphere, ellipsoid (1, .75, .5)
subdivided icosahedron, torus (1, .4) 70×70 grid), irregular (random points: ellipsoid 2500 points
by convex hull, torus 3000 points by periodic Delaunay) and marching cubes (scikit-image
``marching_cubes`` of the implicit ellipsoid and torus on a 48³ grid, vertices projected onto the
surface). Isotropic Gaussian vertex noise of the given multiples of the mean edge length (seed 0).
Errors: relative RMS over vertices (|est − true| / max |true|, percent), the truth at the vertex
projected onto the surface. Rows: ``congviz`` (``analyze(mesh).vertex``: the default congruence,
Steiner ratios over the vertex stars, or 3-4 rings on noisy meshes, moved to the vertices),
``congviz at centroids`` (the same ratios where they refer to: no move), the 24-NN cubic jet fit
(:func:`congviz.core.estimators.jet_fit_curvatures`) and libigl ``principal_curvature`` (sign aligned:
libigl reports H > 0 on an outward sphere).

``--real DIR``: on every ``.obj`` in ``DIR`` the Spearman rank correlation ρ of congviz's vertex H
with the jet fit's and libigl's (no truth there: agreement, not accuracy).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from congviz import analyze
from congviz.core import surfaces as S
from congviz.core.estimators import jet_fit_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.vertex_curvature import rings_of_patch, vertex_curvatures


def marching_cubes_mesh(surf: S.Surface, bounds, n: int = 48, name: str = "") -> TriMesh:
    """The zero set of ``surf`` on an ``n³`` grid over ``bounds`` (scikit-image), projected onto it."""
    from skimage.measure import marching_cubes

    lo, hi = np.asarray(bounds[0], float), np.asarray(bounds[1], float)
    axes = [np.linspace(lo[k], hi[k], n) for k in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    f, _, _ = surf.value_grad_hess(X)
    spacing = tuple((hi - lo) / (n - 1))
    v, faces, _, _ = marching_cubes(f.reshape(n, n, n), 0.0, spacing=spacing)
    v = surf.project(v + lo)
    mesh = TriMesh(v, np.asarray(faces, dtype=np.int64), name=name)
    flip = np.einsum("ij,ij->i", surf.normal(mesh.face_barycenters), mesh.face_cross) < 0  # wind outward
    f = np.array(mesh.faces)
    f[flip] = f[flip][:, ::-1]
    return TriMesh(v, f, name=name)


SURFACES = [
    ("sphere", "regular", lambda: S.icosphere_mesh(4), S.sphere()),
    ("ellipsoid", "regular", lambda: S.ellipsoid_mesh(4), S.ellipsoid()),
    ("torus", "regular", lambda: S.torus_mesh(70, 70), S.torus()),
    ("ellipsoid", "irregular", lambda: S.irregular_ellipsoid_mesh(2500), S.ellipsoid()),
    ("torus", "irregular", lambda: S.irregular_torus_mesh(3000), S.torus()),
    ("ellipsoid", "marching cubes", lambda: marching_cubes_mesh(S.ellipsoid(), ([-1.1, -0.85, -0.6], [1.1, 0.85, 0.6]),
                                                                40), S.ellipsoid()),
    ("torus", "marching cubes", lambda: marching_cubes_mesh(S.torus(), ([-1.5, -1.5, -0.5], [1.5, 1.5, 0.5]), 56),
     S.torus()),
]


def _igl(mesh: TriMesh):
    import igl

    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    return -0.5 * (k1 + k2), k1 * k2


def methods(mesh: TriMesh) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    out = {}
    t0 = time.perf_counter()
    r = analyze(mesh)
    vq = r.vertex
    out["congviz"] = (vq.H, vq.K, time.perf_counter() - t0)
    c = vertex_curvatures(r.mesh, r.normals, rings=rings_of_patch(r.patch), location="centroid")
    out["congviz at centroids"] = (c.H, c.K, float("nan"))
    t0 = time.perf_counter()
    j = jet_fit_curvatures(mesh)
    out["jet fit (24 nn)"] = (j.H, j.K, time.perf_counter() - t0)
    try:
        t0 = time.perf_counter()
        H, K = _igl(mesh)
        out["libigl"] = (H, K, time.perf_counter() - t0)
    except ImportError:
        pass
    return out


def spearman(x, y) -> float:
    from scipy.stats import spearmanr

    ok = np.isfinite(x) & np.isfinite(y)
    return float(spearmanr(x[ok], y[ok]).statistic)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="0,0.1")
    ap.add_argument("--surfaces", default="", help="comma-separated subset: NAME or 'NAME (TYPE)'")
    ap.add_argument("--real", default="", metavar="DIR", help="folder of real models (.obj): ρ with the others")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    noises = [float(x) for x in args.noise.split(",") if x.strip()]
    chosen = [x.strip() for x in args.surfaces.split(",") if x.strip()]
    rows = []
    for name, kind, make, surf in SURFACES:
        label = f"{name} ({kind})"
        if chosen and name not in chosen and label not in chosen:
            continue
        base = make()
        for sigma in noises:
            rng = np.random.default_rng(0)
            v = base.vertices + sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape)
            mesh = TriMesh(v, base.faces, name=name)
            Ht, Kt = surf.curvature(surf.project(mesh.vertices))
            for method, (H, K, sec) in methods(mesh).items():
                ok = np.isfinite(H) & np.isfinite(K)
                eh = 100 * S.relative_rms_error(H, Ht, ok)
                ek = 100 * S.relative_rms_error(K, Kt, ok)
                rows.append((label, base.n_faces, sigma, method, eh, ek, sec))
                print(f"{label:28s} {base.n_faces:6d} faces  noise {sigma:4.2f}  {method:22s}  H {eh:8.3f} %  "
                      f"K {ek:8.3f} %  {sec:6.2f} s", flush=True)
    real = []
    if args.real:
        for path in sorted(Path(args.real).glob("*.obj")):
            r = analyze(str(path))
            H = r.vertex.H
            j = jet_fit_curvatures(r.mesh)
            entry = [path.stem, r.mesh.n_faces, spearman(H, j.H)]
            try:
                entry.append(spearman(H, _igl(r.mesh)[0]))
            except ImportError:
                entry.append(float("nan"))
            try:
                entry.append(spearman(j.H, _igl(r.mesh)[0]))
            except ImportError:
                entry.append(float("nan"))
            real.append(entry)
            print(f"{path.stem:14s} {r.mesh.n_faces:7d} faces  ρ(congviz, jet) {entry[2]:.3f}  "
                  f"ρ(congviz, libigl) {entry[3]:.3f}  ρ(jet, libigl) {entry[4]:.3f}", flush=True)
    if args.markdown:
        print("\n| mesh | faces | noise | method | H % | K % |\n|---|---|---|---|---|---|")
        for label, nf, sigma, method, eh, ek, _ in rows:
            print(f"| {label} | {nf} | {sigma:g} | {method} | {eh:.3g} | {ek:.3g} |")
        if real:
            print("\n| model | faces | ρ(congviz, jet) | ρ(congviz, libigl) | ρ(jet, libigl) |\n|---|---|---|---|---|")
            for stem, nf, a, b, c in real:
                print(f"| {stem} | {nf} | {a:.3f} | {b:.3f} | {c:.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
