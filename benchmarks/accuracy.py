"""Accuracy of congviz's face curvatures beside other estimators (the protocol of docs/accuracy.md).

    python benchmarks/accuracy.py [--noise 0,0.1,0.3] [--surfaces sphere,...] [--markdown] [--moving]
                               [--moving-weights denoise]
    python scripts/accuracy.py --family marching-cubes [--sizes 5000,20000,80000] [--raw] [--markdown]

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

``--family marching-cubes``: instead, the marching-cubes meshes of
:func:`congviz.core.surfaces.marching_cubes_mesh` (a regular grid cut into slivers and near-degenerate
triangles, valence 3-9, vertices projected onto the surface) of the sphere, the ellipsoid, the torus
and the non-convex blobby surface, each at about ``--sizes`` faces (default 5k, 20k, 80k), noise 0 and
0.1 mean edge lengths, methods default, jet and libigl (``--methods`` picks others). One row per
mesh, the H / K errors per method and noise, and the default's H error over the jet fit's and over
the better of the jet fit and libigl (what the default should stay at or below: 1 and 2). ``--raw``
adds the meshes with the vertices where marching cubes puts them (linear interpolation on the grid
edges, off the surface by O(h²), as level-set and CT data come), rows ``NAME raw``.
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


#: The marching-cubes family: the closed analytic surfaces, meshed at about each of ``--sizes`` faces.
MC_SURFACES = [("sphere", S.sphere()), ("ellipsoid", S.ellipsoid()), ("torus", S.torus()), ("blobby", S.blobby())]
MC_METHODS = ("default", "jet", "libigl")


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


def _noisy(base: TriMesh, sigma: float, seed: int, name: str) -> TriMesh:
    rng = np.random.default_rng(seed)
    v = base.vertices + sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape)
    return TriMesh(v, base.faces, name=name)


def _errors(res, mesh, surf) -> tuple[float, float]:
    H, K = res[0], res[1]
    m_eval = res[2] if len(res) > 2 else mesh
    Ht, Kt = surf.curvature(surf.project(m_eval.face_barycenters))
    return 100 * S.relative_rms_error(H, Ht), 100 * S.relative_rms_error(K, Kt)


def marching_cubes_main(args) -> int:
    """The marching-cubes family (see the module docstring): one row per mesh, columns per method and noise."""
    noises = [float(x) for x in (args.noise or "0,0.1").split(",")]
    sizes = [int(float(x)) for x in args.sizes.split(",")]
    only = [x.strip() for x in args.methods.split(",") if x.strip()] or list(MC_METHODS)
    chosen = [x.strip() for x in args.surfaces.split(",")] if args.surfaces else [n for n, _ in MC_SURFACES]
    rows = []
    variants = [("", True)] + ([(" raw", False)] if args.raw else [])
    cases = [(t, v, n) for t in MC_SURFACES if t[0] in chosen for v in variants for n in sizes]
    for (sname, surf), (label, project), size in cases:
        base, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, size), project=project)
        row = {"surface": sname + label, "faces": base.n_faces, "cells": {}}
        for sigma in noises:
            mesh = _noisy(base, sigma, 0, f"mc {sname}")
            for mname, res in methods(mesh, False, only=only).items():
                row["cells"][(mname, sigma)] = _errors(res, mesh, surf)
            print(f"# done mc {sname}{label} {base.n_faces} faces noise {sigma}", file=sys.stderr, flush=True)
        rows.append(row)
    names = [m for m in only if any((m, noises[0]) in r["cells"] for r in rows)]

    def ratio(r, sigma, against):
        d = r["cells"].get(("default", sigma))
        others = [r["cells"][(m, sigma)][0] for m in against if (m, sigma) in r["cells"]]
        return "-" if d is None or not others else f"{d[0] / min(others):.2f}"

    head = ["surface", "faces"] + [f"{m} ({s:g})" for s in noises for m in names]
    head += [f"H default/jet ({s:g})" for s in noises] + [f"H default/best ({s:g})" for s in noises]
    table = []
    for r in rows:
        cells = [r["surface"], str(r["faces"])]
        cells += [("{:.3g} / {:.3g}".format(*r["cells"][(m, s)]) if (m, s) in r["cells"] else "-")
                  for s in noises for m in names]
        cells += [ratio(r, s, ["jet"]) for s in noises] + [ratio(r, s, ["jet", "libigl"]) for s in noises]
        table.append(cells)
    if args.markdown:
        print("Marching-cubes meshes (vertices projected onto the surface; `raw`: where marching cubes puts them): "
              "H / K relative RMS error (%), vertex noise in mean edge lengths in brackets; best = the better of jet "
              "and libigl.\n")
    print_table(head, table, args.markdown)
    return 0


def print_table(head: list[str], rows: list[list[str]], markdown: bool) -> None:
    """``rows`` of strings under ``head``: a Markdown table, or columns aligned for a terminal."""
    if markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---|" * len(head))
        for cells in rows:
            print("| " + " | ".join(cells) + " |")
        return
    width = [max(len(c[i]) for c in [head] + rows) for i in range(len(head))]
    for cells in [head] + rows:
        print("  ".join(c.ljust(w) for c, w in zip(cells, width, strict=True)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--family", choices=("standard", "marching-cubes"), default="standard",
                    help="the standard surfaces (default) or the marching-cubes meshes")
    ap.add_argument("--sizes", default="5000,20000,80000", help="marching cubes: approximate face counts")
    ap.add_argument("--raw", action="store_true", help="marching cubes: also the unprojected meshes")
    ap.add_argument("--noise", default=None, help="noise levels (default 0,0.1,0.3; marching cubes 0,0.1)")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--methods", default="", help="comma-separated subset of the rows (default all): "
                    + ", ".join(METHODS))
    ap.add_argument("--surfaces", default="",
                    help="comma-separated subset of: " + ", ".join(n for n, _, _ in SURFACES)
                    + "; with --family marching-cubes: " + ", ".join(n for n, _ in MC_SURFACES))
    ap.add_argument("--moving", action="store_true")
    ap.add_argument("--moving-weights", default="", metavar="[PRESET,]NAME=VALUE,...[;...]",
                    help="weights of the moving-vertex runs (implies --moving); ';' separates several runs")
    args = ap.parse_args(argv)
    if args.family == "marching-cubes":
        return marching_cubes_main(args)
    noises = [float(x) for x in (args.noise or "0,0.1,0.3").split(",")]
    moving_weights = tuple(s.strip() for s in args.moving_weights.split(";")) if args.moving_weights else ("",)
    moving = args.moving or bool(args.moving_weights)
    table: dict[tuple[str, str], list[str]] = {}
    order: list[str] = []
    chosen = [x.strip() for x in args.surfaces.split(",")] if args.surfaces else [n for n, _, _ in SURFACES]
    surfaces = [t for t in SURFACES if t[0] in chosen]
    for sname, make, surf in surfaces:
        base = make()
        for sigma in noises:
            mesh = _noisy(base, sigma, NOISE_SEEDS.get(sname, 0), sname)
            only = [x.strip() for x in args.methods.split(",") if x.strip()]
            for mname, res in methods(mesh, moving, moving_weights, only).items():
                cell = "{:.3g} / {:.3g}".format(*_errors(res, mesh, surf))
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
