"""Write the generated corpus for ``benchmarks/corpus.py``: meshes of the kinds users open, made here.

    python benchmarks/make_corpus.py OUT_DIR [--only mc,coarse,cad,real] [--large]

Four families, each mesh an OBJ file; a mesh with an analytic truth also gets ``NAME.truth.json``
(``{"surface": {"name", "kind", "params"}}``: the :class:`congviz.core.surfaces.Surface` to compare with):

- ``mc``: marching-cubes meshes (:func:`congviz.core.surfaces.marching_cubes_mesh`, vertices projected
  onto the surface) of the sphere, the ellipsoid (1, .75, .5), the torus (1, .4) and the non-convex
  blobby surface at about 5k and 20k faces (``--large``: also 80k), two with Gaussian vertex
  noise of 0.1 mean edge lengths (the noise a noise rule should see), and ``-raw`` ones as level-set
  and CT data come: the vertices where marching cubes puts them, by linear interpolation on the grid
  edges, off the surface by O(h²) (smooth, correlated offsets: not noise);
- ``coarse``: random points on the ellipsoid and the torus, 150, 400 and 1,600 points, triangulated
  (convex hull, periodic Delaunay), a coarse 16 × 8 torus grid, and the 1,600-point ellipsoid with
  0.1-edge noise;
- ``cad``: shapes without a smooth truth, as CAD files and low-poly models come: a rounded box
  (flat faces, cylinder edges, sphere corners, on a coarse grid), a capped cylinder (fan-triangulated
  caps, 90° creases, long thin triangles), a blocky union of boxes (an L-bracket with a step: flat
  faces and convex and concave 90° creases), a marching-cubes mesh of a box ∪ cylinder level set
  (creases cut by the grid, as a CT scan of a part), and 15 small separate parts (~900 faces);
- ``real``: the real models of ``assets/`` with Gaussian vertex noise of 0.1 mean edge lengths
  (:func:`congviz.core.noise.add_noise`, seed 0: what a scan's noise looks like on a model the rule
  judged clean), and stand-ins for larger scans, three of them Loop-subdivided by trimesh
  (spot×16, homer×16, bunny×4: 94k-225k faces, as ``benchmarks/bench.py``'s ``standin`` rows).

All deterministic (fixed seeds). The folder is generated on demand, not kept in the repository.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from congviz.core import surfaces as S
from congviz.core.io.writers import write_obj
from congviz.core.mesh import TriMesh

FAMILIES = ("mc", "coarse", "cad", "real")
ASSETS = Path(__file__).resolve().parents[1] / "assets"
#: (model, Loop subdivisions) of the ``real`` family's stand-ins
STANDIN = [("spot", 2), ("homer", 2), ("bunny", 1)]


def _noisy(mesh: TriMesh, sigma: float, seed: int = 1) -> TriMesh:
    rng = np.random.default_rng(seed)
    v = mesh.vertices + sigma * mesh.mean_edge_length * rng.standard_normal(mesh.vertices.shape)
    return TriMesh(v, mesh.faces, name=mesh.name)


def mc_family(large: bool = False):
    """``(name, mesh, surface)`` of the marching-cubes family."""
    sizes = [5000, 20000] + ([80000] if large else [])
    for surf in (S.sphere(), S.ellipsoid(), S.torus(), S.blobby()):
        for n in sizes:
            mesh, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, n))
            yield f"mc-{surf.name}-{n // 1000}k", mesh, surf
            if n == 20000 and surf.name in ("ellipsoid", "blobby"):
                yield f"mc-{surf.name}-{n // 1000}k-noise0.1", _noisy(mesh, 0.1), surf
            if n == 20000 or (n == 5000 and surf.name == "torus"):
                raw, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, n), project=False)
                yield f"mc-{surf.name}-{n // 1000}k-raw", raw, surf


def coarse_family():
    for n in (150, 400, 1600):
        yield f"coarse-ellipsoid-{n}pts", S.irregular_ellipsoid_mesh(n, seed=n), S.ellipsoid()
        yield f"coarse-torus-{n}pts", S.irregular_torus_mesh(n, seed=n), S.torus()
    yield "coarse-torus-grid16x8", S.torus_mesh(16, 8), S.torus()
    yield "coarse-ellipsoid-1600pts-noise0.1", _noisy(S.irregular_ellipsoid_mesh(1600, seed=1600), 0.1), S.ellipsoid()


def cad_family():
    yield "cad-rounded-box", S.rounded_box(), None
    yield "cad-capped-cylinder", S.capped_cylinder(), None
    yield "cad-voxel-union", S.voxel_union(S.BRACKET_CELLS), None
    yield "cad-box-cylinder-mc", S.box_cylinder_level_set(), None
    yield "cad-small-parts", S.small_parts(), None


def real_family():
    """The real models with noise, then the Loop stand-ins (no truth)."""
    import trimesh

    from congviz.core.io import load_mesh
    from congviz.core.noise import add_noise

    models = [ASSETS / "bunny.obj", *sorted((ASSETS / "real").glob("*.obj")),
              *sorted((ASSETS / "corpus").glob("*.obj"))]
    for path in models:
        noisy, _ = add_noise(load_mesh(path)[0], 0.1, 0.0, seed=0)
        yield f"{path.stem}-noise0.1", TriMesh(noisy.vertices, noisy.faces, name=path.stem), None
    for name, k in STANDIN:
        path = ASSETS / "bunny.obj" if name == "bunny" else ASSETS / "real" / f"{name}.obj"
        m = trimesh.load(str(path), process=False, force="mesh")
        v, f = trimesh.remesh.subdivide_loop(m.vertices, m.faces, iterations=k)
        yield f"{name}x{4 ** k}", TriMesh(v, f, name=name), None


def write(out: Path, families=FAMILIES, large: bool = False) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    makers = {"mc": lambda: mc_family(large), "coarse": coarse_family, "cad": cad_family, "real": real_family}
    written = []
    for fam in families:
        for name, mesh, surf in makers[fam]():
            path = out / f"{name}.obj"
            write_obj(path, mesh.vertices, mesh.faces, comment=f"congviz corpus: {name}, {mesh.n_faces} faces")
            side = out / f"{name}.truth.json"
            if surf is not None:
                side.write_text(json.dumps({"surface": {"name": surf.name, "kind": surf.kind,
                                                        "params": list(surf.params)}}) + "\n")
            elif side.exists():
                side.unlink()
            written.append(path)
            print(f"{path}: {mesh.n_faces} faces" + (f", truth {surf.name}" if surf is not None else ""))
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--only", default=",".join(FAMILIES), help="comma-separated subset of: " + ", ".join(FAMILIES))
    ap.add_argument("--large", action="store_true", help="also the 80k-face marching-cubes meshes")
    args = ap.parse_args(argv)
    fams = [x.strip() for x in args.only.split(",") if x.strip()]
    bad = [x for x in fams if x not in FAMILIES]
    if bad:
        ap.error(f"unknown family {bad[0]!r} (choose from {', '.join(FAMILIES)})")
    write(args.out, fams, args.large)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
