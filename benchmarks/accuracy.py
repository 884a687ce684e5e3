"""Accuracy of congviz's face curvatures beside other estimators (the protocol of docs/accuracy.md).

    python benchmarks/accuracy.py [--noise 0,0.1,0.3] [--surfaces sphere,...] [--markdown] [--moving]
                               [--moving-weights denoise]

Surfaces: sphere (5k faces), ellipsoid (1, .75, .5) (5k), torus (1, .4) (9.8k, a 70×70 grid), and
the irregular triangulations of :mod:`congviz.core.surfaces` (random points: ellipsoid 2500 points
→ 5k faces by convex hull, torus 3000 points → 6k faces by periodic Delaunay; ~8 % slivers).
Isotropic Gaussian vertex noise of the given multiples of the mean edge length (seed 0; seed 1 on
the irregular meshes (:data:`NOISE_SEEDS`): their points are drawn with seed 0, and on the
irregular ellipsoid seed-0 noise would be each point's own Gaussian vector, radial and outward, not
isotropic; docs/accuracy.md). ``--methods`` picks rows. Errors:
relative RMS over faces (|est − true| / max |true|, percent) at face barycenters projected onto the
surface, H and K. Methods: the default ``analyze`` (jet-fit normals, the μ rule, Steiner patch:
vertex stars, 3-4 rings on noisy meshes), ``--exact-normality``, the paper's set-up (area normals,
μ = 1e-3, per face), ``--denoise``, Eq. 13 on
unoptimised area-weighted and jet-fit normals, jet fit and normal cycles averaged to faces, libigl
``principal_curvature`` (averaged to faces; sign aligned), and with ``--moving`` the joint
vertex/normal optimisation (``--moving-weights``: its weights as for the CLI's ``--weights``, e.g.
``paper`` or ``denoise,proximity=0.5``; several sets separated by ``;``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from congviz.core import surfaces as S
from congviz.core.analysis import analyze, denoise_settings, parse_weights
from congviz.core.curvature import face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.normals import vertex_normals

#: Seed of the vertex noise (0 elsewhere): not 0 on the irregular meshes, whose points are drawn with
#: seed 0 (seed-0 noise would be the irregular ellipsoid's own point vectors, radial; docs/accuracy.md).
NOISE_SEEDS = {"irregular ellipsoid": 1, "irregular torus": 1}

SURFACES = [
    ("sphere", lambda: S.icosphere_mesh(4), S.sphere()),
    ("ellipsoid", lambda: S.ellipsoid_mesh(4), S.ellipsoid()),
    ("torus", lambda: S.torus_mesh(70, 70), S.torus()),
    ("irregular ellipsoid", lambda: S.irregular_ellipsoid_mesh(2500), S.ellipsoid()),
    ("irregular torus", lambda: S.irregular_torus_mesh(3000), S.torus()),
]


def _igl_face(mesh: TriMesh):
    try:
        import igl
    except ImportError:
        return None
    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    H = -0.5 * (k1 + k2)  # libigl reports H > 0 on an outward sphere
    K = k1 * k2
    return H[mesh.faces].mean(axis=1), K[mesh.faces].mean(axis=1)


def _analysis(mesh, *args, **kw):
    r = analyze(mesh, *args, **kw)
    return r.H, r.K


def _moved(mesh, *args, **kw):
    r = analyze(mesh, *args, **kw)
    return r.H, r.K, r.mesh  # lives on the moved mesh: evaluate there


def _eq13(mesh, name):
    c = face_curvatures(mesh.vertices, mesh.faces, vertex_normals(mesh, name), 2)
    return c.H, c.K


#: The rows of the table: name → function of the mesh returning (H, K) or (H, K, moved mesh).
METHODS = {
    "default": lambda m: _analysis(m),
    "--exact-normality": lambda m: _analysis(m, exact_normality=True),
    "paper's set-up (area normals, μ 1e-3, per face)": lambda m: _analysis(m, normals="area", regularization=1e-3,
                                                                            patch="face"),
    "--denoise": lambda m: _moved(m, denoise_settings()),
    "Eq. 13 on area normals": lambda m: _eq13(m, "area"),
    "Eq. 13 on jet normals": lambda m: _eq13(m, "jet"),
    "jet": lambda m: _analysis(m, method="jet"),
    "normal-cycles": lambda m: _analysis(m, method="normal-cycles"),
    "libigl": _igl_face,
}


def methods(mesh: TriMesh, moving: bool, moving_weights=("",), only=None):
    out = {}
    for name, fun in METHODS.items():
        if only and name not in only:
            continue
        res = fun(mesh)
        if res is not None:  # libigl missing
            out[name] = res
    if moving:
        for spec in moving_weights:
            r = analyze(mesh, move_vertices=True, weights=parse_weights(spec))
            out["moving vertices v2" + (f" ({spec})" if spec else "")] = (r.H, r.K, r.mesh)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="0,0.1,0.3")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--methods", default="", help="comma-separated subset of the rows (default all): "
                    + ", ".join(METHODS))
    ap.add_argument("--surfaces", default=",".join(n for n, _, _ in SURFACES),
                    help="comma-separated subset of: " + ", ".join(n for n, _, _ in SURFACES))
    ap.add_argument("--moving", action="store_true")
    ap.add_argument("--moving-weights", default="", metavar="[PRESET,]NAME=VALUE,...[;...]",
                    help="weights of the moving-vertex runs (implies --moving); ';' separates several runs")
    args = ap.parse_args(argv)
    noises = [float(x) for x in args.noise.split(",")]
    moving_weights = tuple(s.strip() for s in args.moving_weights.split(";")) if args.moving_weights else ("",)
    moving = args.moving or bool(args.moving_weights)
    table: dict[tuple[str, str], list[str]] = {}
    order: list[str] = []
    chosen = [x.strip() for x in args.surfaces.split(",")]
    surfaces = [t for t in SURFACES if t[0] in chosen]
    for sname, make, surf in surfaces:
        base = make()
        for sigma in noises:
            rng = np.random.default_rng(NOISE_SEEDS.get(sname, 0))
            v = base.vertices + sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape)
            mesh = TriMesh(v, base.faces, name=sname)
            only = [x.strip() for x in args.methods.split(",") if x.strip()]
            for mname, res in methods(mesh, moving, moving_weights, only).items():
                H, K = res[0], res[1]
                m_eval = res[2] if len(res) > 2 else mesh
                Ht, Kt = surf.curvature(surf.project(m_eval.face_barycenters))
                cell = f"{100 * S.relative_rms_error(H, Ht):.3g} / {100 * S.relative_rms_error(K, Kt):.3g}"
                table.setdefault((sname, mname), []).append(cell)
                if mname not in order:
                    order.append(mname)
            print(f"# done {sname} noise {sigma}", file=sys.stderr, flush=True)
    head = " / ".join(f"{s:g}" for s in noises)
    if args.markdown:
        print(f"H / K relative RMS error (%), vertex noise {head} mean edge lengths:\n")
        print("| method | " + " | ".join(s for s, _, _ in surfaces) + " |")
        print("|---|" + "---|" * len(surfaces))
        for mname in order:
            cells = [" ; ".join(table.get((s, mname), ["-"])) for s, _, _ in surfaces]
            print(f"| {mname} | " + " | ".join(cells) + " |")
    else:
        for (s, mname), cells in table.items():
            print(f"{s:20s} {mname:46s} " + "   ".join(cells))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
