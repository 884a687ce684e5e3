"""Estimated vertex normals: the initial congruence vectors ``e_i`` (Sect. 5, "Numerical examples").

All estimators are weighted sums of unit face normals over the faces around a vertex, so they
point to the side of the face winding (outward on a closed, outward-oriented mesh).
"""

from __future__ import annotations

import numpy as np

from congviz.core.mesh import TriMesh
from congviz.core.scipy_sparse import sp

METHODS = ("jet", "area", "angle", "uniform", "max", "file")


def _corner_angles(mesh: TriMesh) -> np.ndarray:
    c = mesh.face_corners
    ang = np.empty((mesh.n_faces, 3))
    for q in range(3):
        u = c[:, (q + 1) % 3] - c[:, q]
        v = c[:, (q + 2) % 3] - c[:, q]
        cos = np.einsum("ij,ij->i", u, v)
        sin = np.linalg.norm(np.cross(u, v), axis=1)
        ang[:, q] = np.arctan2(sin, cos)
    return ang


def vertex_normals(mesh: TriMesh, method: str = "area") -> np.ndarray:
    """Unit vertex normals ``V×3``.

    ``jet``: the normals of the osculating jets of :func:`congviz.core.estimators.jet_fit_curvatures`
    (24 nearest neighbours, degree 3; the default of the analysis, see docs/accuracy.md: on irregular
    triangulations they are ~50× closer to the exact normals than the face-normal averages);
    ``area``: area-weighted face normals (the paper's example); ``angle``: weighted by
    corner angles; ``uniform``: plain average; ``max``: Nelson Max's weights
    (``sin α / (|u||v|)``, exact on meshes inscribed in a sphere); ``file``: the normals stored in
    the mesh file (re-normalised, oriented to agree with the area-weighted ones).
    """
    if method not in METHODS:
        raise ValueError(f"unknown normal estimator {method!r}; choose one of {', '.join(METHODS)}")
    if method == "jet":
        # here: the k-d tree (SciPy's spatial, ~0.2 s) loads for "jet" only
        from congviz.core.estimators import jet_fit_curvatures

        return unit_rows(np.array(jet_fit_curvatures(mesh).normal), lambda: vertex_normals(mesh, "area"))
    if method == "file":
        if mesh.vertex_normals_file is None:
            raise ValueError(f"{mesh.name or 'mesh'}: the file has no vertex normals")
        n = np.array(mesh.vertex_normals_file, dtype=np.float64)
        ref = vertex_normals(mesh, "area")
        flip = np.einsum("ij,ij->i", n, ref) < 0
        n[flip] *= -1.0
        return unit_rows(n, ref)
    if method == "area":
        return np.array(mesh.area_weighted_normals)  # the one implementation, cached on the mesh
    fn = mesh.face_normals
    F = mesh.n_faces
    if method == "angle":
        w = _corner_angles(mesh)
    elif method == "uniform":
        w = np.ones((F, 3))
    else:  # max
        c = mesh.face_corners
        w = np.empty((F, 3))
        for q in range(3):
            u = c[:, (q + 1) % 3] - c[:, q]
            v = c[:, (q + 2) % 3] - c[:, q]
            w[:, q] = 1.0 / np.maximum(
                np.einsum("ij,ij->i", u, u) * np.einsum("ij,ij->i", v, v), 1e-300
            ) * np.linalg.norm(np.cross(u, v), axis=1)
    W = sp.csr_matrix((w.reshape(-1), (mesh.faces.reshape(-1), np.repeat(np.arange(F), 3))), shape=(mesh.n_vertices, F))
    n = W @ fn
    return unit_rows(n, None)


def unit_rows(n: np.ndarray, fallback) -> np.ndarray:
    """Unit rows of ``n``; zero rows from ``fallback`` (an array, or a callable returning one, called
    only when there are zero rows; ``None``: +z)."""
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    bad = ~(norm[:, 0] > 1e-300)
    out = n / np.where(bad[:, None], 1.0, norm)
    if bad.any():
        if callable(fallback):
            fallback = fallback()
        out[bad] = fallback[bad] if fallback is not None else np.array([0.0, 0.0, 1.0])
    return out


def neighbour_agreement(faces: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Per vertex the cosine between its normal and the sum of its 1-ring neighbours' normals (each
    neighbour counted once per shared face; NaN where that sum vanishes). Below 0 the vertex's
    normal points against its ring: an inverted estimate (a folded sliver of a noisy scan) or a
    fold of the surface itself."""
    f = np.asarray(faces, dtype=np.int64)
    n = np.asarray(normals, dtype=np.float64)
    V = len(n)
    s = n[f[:, 0]] + n[f[:, 1]] + n[f[:, 2]]  # F×3: the face's three normals
    count = np.bincount(f.reshape(-1), minlength=V)
    ring = np.stack([np.bincount(f.reshape(-1), weights=np.repeat(s[:, d], 3), minlength=V) for d in range(3)],
                    axis=1) - count[:, None] * n  # the vertex's own normal out, once per incident face
    nr = np.linalg.norm(ring, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(nr > 0, np.einsum("ij,ij->i", n, ring) / nr, np.nan)


def right_inverted_normals(faces, normals) -> tuple[np.ndarray, int]:
    """``normals`` with every one that points against its 1-ring (an inverted estimate: noise folds
    a sliver, and the area-weighted normal that orients its jet points inward) turned over, and how
    many were. Done before the optimisation, so that no optimised normal has to turn by 180°."""
    bad = neighbour_agreement(faces, normals) < 0.0
    n = int(np.count_nonzero(bad))
    if not n:
        return normals, 0
    out = np.array(normals)
    out[bad] *= -1.0
    return out, n
