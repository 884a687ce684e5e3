"""TriMesh owns the combinatorial kernels: half-edges, edges and area-weighted normals."""

from __future__ import annotations

import numpy as np
import pytest

from congviz.core.mesh import TriMesh, edges_of, half_edges_of
from congviz.core.normality import unique_edges
from congviz.core.normals import vertex_normals
from congviz.core.surfaces import irregular_torus_mesh, saddle_mesh


def test_half_edges_and_edges_are_one_kernel():
    for m in (irregular_torus_mesh(800, seed=2), saddle_mesh(7)):
        he = half_edges_of(m.faces)
        np.testing.assert_array_equal(m.half_edges, he)
        F = m.n_faces
        # h = c*F + f runs from corner c to corner c+1 of face f
        f, c = 5, 2
        assert tuple(he[c * F + f]) == (m.faces[f, 2], m.faces[f, 0])
        edges, h2e = edges_of(m.faces)
        np.testing.assert_array_equal(m.edges, edges)
        np.testing.assert_array_equal(m.half_edge_to_edge, h2e)
        np.testing.assert_array_equal(unique_edges(m.faces), edges)
        np.testing.assert_array_equal(np.sort(he, axis=1), edges[h2e])  # every half-edge maps to its edge
        assert np.all(edges[:, 0] < edges[:, 1]) and len(np.unique(edges, axis=0)) == len(edges)
        assert m.euler_characteristic == (0 if m.is_closed else 1)  # torus / disk


def test_area_weighted_normals_are_the_normals_of_the_area_estimator():
    m = irregular_torus_mesh(800, seed=2)
    n = m.area_weighted_normals
    np.testing.assert_array_equal(vertex_normals(m, "area"), n)
    assert not n.flags.writeable and np.allclose(np.linalg.norm(n, axis=1), 1)
    # the sum of area × unit face normal over the incident faces, by hand for one vertex
    v = 17
    fs = np.flatnonzero((m.faces == v).any(axis=1))
    s = (m.face_areas[fs, None] * m.face_normals[fs]).sum(axis=0)
    np.testing.assert_allclose(n[v], s / np.linalg.norm(s), atol=1e-14)
    # invariant under rotation and scaling (rotated with the mesh)
    R = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    R *= np.sign(np.linalg.det(R))
    np.testing.assert_allclose(m.transformed(3.0, R).area_weighted_normals, n @ R.T, atol=1e-12)
    # a vertex whose incident normals cancel gets a unit fallback, not NaN
    flat = TriMesh([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 1]])
    assert np.isfinite(flat.area_weighted_normals).all()


def test_edges_in_buckets_equal_one_sort_and_poll_cancel(monkeypatch):
    """edges_of sorts big meshes in buckets of the lower vertex with cancel polls between them;
    the edges and the half-edge → edge map are those of one np.unique."""
    from congviz.core import mesh as M
    from congviz.core import surfaces as S
    from congviz.core.linalg import Cancelled

    m = S.torus_mesh(40, 20)
    rng = np.random.default_rng(3)
    faces = m.faces[rng.permutation(m.n_faces)]
    he = M.half_edges_of(faces)
    lo, hi = he.min(axis=1), he.max(axis=1)
    keys, inv = np.unique(lo * m.n_vertices + hi, return_inverse=True)
    monkeypatch.setattr(M, "EDGE_BUCKET", 97)
    polls = []
    edges, h2e = M.edges_of(faces, m.n_vertices, cancel=lambda: polls.append(1) and False)
    assert len(polls) > 10
    np.testing.assert_array_equal(edges, np.stack([keys // m.n_vertices, keys % m.n_vertices], axis=1))
    np.testing.assert_array_equal(h2e, inv.reshape(-1))
    np.testing.assert_array_equal(edges[h2e].min(axis=1), lo)
    with pytest.raises(Cancelled):
        M.edges_of(faces, m.n_vertices, cancel=lambda: len(polls) > 12 or bool(polls.append(1)))
    t = TriMesh(m.vertices, faces)
    t.compute_edges()
    np.testing.assert_array_equal(t.edges, edges)
