"""Write the generated corpus for ``benchmarks/corpus.py``: meshes of the kinds users open, made here.

    python benchmarks/make_corpus.py OUT_DIR [--only mc,coarse,cad] [--large]

Three families, each mesh an OBJ file; a mesh with an analytic truth also gets ``NAME.truth.json``
(``{"surface": {"name", "kind", "params"}}``: the :class:`congviz.core.surfaces.Surface` to compare with):

- ``mc``: marching-cubes meshes (:func:`congviz.core.surfaces.marching_cubes_mesh`, vertices projected
  onto the surface) of the sphere, the ellipsoid (1, .75, .5), the torus (1, .4) and the non-convex
  blobby surface at about 5k and 20k faces (``--large``: also 80k), and two with Gaussian vertex
  noise of 0.1 mean edge lengths (the noise a noise rule should see);
- ``coarse``: random points on the ellipsoid and the torus, 150, 400 and 1,600 points, triangulated
  (convex hull, periodic Delaunay), a coarse 16 × 8 torus grid, and the 1,600-point ellipsoid with
  0.1-edge noise;
- ``cad``: shapes without a smooth truth, as CAD files and low-poly models come: a rounded box
  (flat faces, cylinder edges, sphere corners, on a coarse grid), a capped cylinder (fan-triangulated
  caps, 90° creases, long thin triangles), a blocky union of boxes (an L-bracket with a step: flat
  faces and convex and concave 90° creases), a marching-cubes mesh of a box ∪ cylinder level set
  (creases cut by the grid, as a CT scan of a part), and 15 small separate parts (~900 faces).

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

FAMILIES = ("mc", "coarse", "cad")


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


def coarse_family():
    for n in (150, 400, 1600):
        yield f"coarse-ellipsoid-{n}pts", S.irregular_ellipsoid_mesh(n, seed=n), S.ellipsoid()
        yield f"coarse-torus-{n}pts", S.irregular_torus_mesh(n, seed=n), S.torus()
    yield "coarse-torus-grid16x8", S.torus_mesh(16, 8), S.torus()
    yield "coarse-ellipsoid-1600pts-noise0.1", _noisy(S.irregular_ellipsoid_mesh(1600, seed=1600), 0.1), S.ellipsoid()


def _grid_cube(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The surface of ``[−1, 1]³`` as an ``n × n`` grid per side, two triangles per cell, outward, shared vertices."""
    t = np.linspace(-1.0, 1.0, n + 1)
    A, B = np.meshgrid(t, t, indexing="ij")
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((n + 1, n + 1, 3))
            u, w = (axis + 1) % 3, (axis + 2) % 3
            p[..., axis], p[..., u], p[..., w] = sign, A, B
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + sum(len(x) for x in verts)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            q = np.stack([a, b, c, a, c, d], -1).reshape(-1, 3)
            faces.append(q if sign > 0 else q[:, ::-1])
            verts.append(p.reshape(-1, 3))
    v, f = np.concatenate(verts), np.concatenate(faces)
    key = np.round(v * n).astype(np.int64)  # the sides share their border vertices: merge them
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return v[first], inv.reshape(-1)[f]


def rounded_box(half=(1.0, 0.7, 0.5), radius: float = 0.2, n: int = 12) -> TriMesh:
    """A box with rounded edges and corners (the box ``half − radius`` swept by a ball), coarse grid."""
    v, f = _grid_cube(n)
    inner = np.asarray(half) - radius
    x = v * np.asarray(half)
    c = np.clip(x, -inner, inner)
    d = x - c
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 0, d / np.maximum(norm, 1e-300), 0.0)
    return TriMesh(c + radius * d, f, name="cad-rounded-box")


def capped_cylinder(sections: int = 24, radius: float = 0.5, height: float = 1.6) -> TriMesh:
    import trimesh

    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return TriMesh(m.vertices, m.faces, name="cad-capped-cylinder")


def voxel_union(cells, n: int = 2) -> TriMesh:
    """The boundary of a union of unit cubes (a set of integer cells), each cube side an ``n × n`` grid."""
    cells = {tuple(c) for c in cells}
    v0, f0 = _grid_cube(n)
    verts, faces = [], []
    for c in cells:
        for axis in range(3):
            for sign in (-1, 1):
                nb = list(c)
                nb[axis] += sign
                if tuple(nb) in cells:
                    continue
                keep = np.all(np.isclose(v0[f0][:, :, axis], sign), axis=1)
                verts.append(0.5 * v0 + np.asarray(c, float) + 0.5)
                faces.append(f0[keep] + sum(len(x) for x in verts[:-1]))
    v, f = np.concatenate(verts), np.concatenate(faces)
    key = np.round(v * 2 * n).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f = inv.reshape(-1)[f]
    used, f = np.unique(f, return_inverse=True)  # the grid vertices of hidden sides are unused
    return TriMesh(v[first][used], f.reshape(-1, 3), name="cad-voxel-union")


def box_cylinder_level_set(resolution: int = 40) -> TriMesh:
    """Marching cubes of ``min(box, cylinder)`` distances: a union with sharp creases, vertices where the grid cuts."""
    from skimage.measure import marching_cubes

    from congviz.core.io.repair import repair_mesh

    h = 2.4 / resolution
    axes = [np.arange(-1.2 - 0.37 * h, 1.2 + h, h)] * 3
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    q = np.abs(X) - np.array([0.9, 0.5, 0.3])
    box = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    rho = np.hypot(X[..., 0] - 0.4, X[..., 2])
    cyl = np.maximum(rho - 0.45, np.abs(X[..., 1]) - 0.9)
    v, f, _, _ = marching_cubes(np.minimum(box, cyl), 0.0, spacing=(h, h, h))
    v += axes[0][0]
    mesh, _ = repair_mesh(v, f[:, ::-1] if _inward(v, f) else f, name="cad-box-cylinder-mc")
    return mesh


def _inward(v, f) -> bool:
    c = v[f]
    return float(np.einsum("ij,ij->", c[:, 0], np.cross(c[:, 1], c[:, 2]))) < 0


def small_parts(count: int = 15) -> TriMesh:
    """``count`` small separate parts (icospheres, cylinders, capsules) in a row: ~60 faces each."""
    import trimesh

    parts = []
    for k in range(count):
        kind = k % 3
        if kind == 0:
            m = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
        elif kind == 1:
            m = trimesh.creation.cylinder(radius=0.25, height=0.6, sections=10)
        else:
            m = trimesh.creation.capsule(height=0.4, radius=0.2, count=[6, 6])
        parts.append((m.vertices + [k % 5, k // 5, 0.0], m.faces))
    offs = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    v = np.concatenate([p[0] for p in parts])
    f = np.concatenate([p[1] + o for p, o in zip(parts, offs, strict=True)])
    return TriMesh(v, f, name="cad-small-parts")


def cad_family():
    yield "cad-rounded-box", rounded_box(), None
    yield "cad-capped-cylinder", capped_cylinder(), None
    bracket = [(x, 0, z) for x in range(4) for z in range(1)] + [(0, 0, 1), (0, 0, 2), (3, 0, 1)]
    bracket += [(x, 1, 0) for x in range(2)]
    yield "cad-voxel-union", voxel_union(bracket), None
    yield "cad-box-cylinder-mc", box_cylinder_level_set(), None
    yield "cad-small-parts", small_parts(), None


def write(out: Path, families=FAMILIES, large: bool = False) -> list[Path]:
    out.mkdir(parents=True, exist_ok=True)
    makers = {"mc": lambda: mc_family(large), "coarse": coarse_family, "cad": cad_family}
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
