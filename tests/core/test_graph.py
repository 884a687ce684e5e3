"""The numpy connected components and reverse Cuthill-McKee order equal SciPy's, labels included."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components as scipy_cc

from congviz.core import graph
from congviz.core import surfaces as S


def reference(n, u, v):
    return scipy_cc(sp.coo_matrix((np.ones(len(u)), (u, v)), shape=(n, n)), directed=False)


def graphs():
    rng = np.random.default_rng(0)
    for n, m in ((1, 0), (5, 0), (50, 20), (500, 400), (500, 2000), (2000, 1500)):
        yield n, rng.integers(0, n, m), rng.integers(0, n, m)
    n = 3000  # a path with its nodes in random order (many hooking rounds for a naive scheme)
    p = rng.permutation(n)
    yield n, p[:-1], p[1:]
    yield 6, np.array([0, 0, 5, 3]), np.array([0, 0, 5, 4])  # self-loops and duplicate edges
    mesh = S.torus_mesh(30, 15)
    f = np.asarray(mesh.faces)
    yield mesh.n_vertices, np.r_[f[:, 0], f[:, 1]], np.r_[f[:, 1], f[:, 2]]


@pytest.mark.parametrize("case", list(graphs()), ids=lambda c: f"n{c[0]}-m{len(c[1])}")
def test_components_and_labels_equal_scipys(case):
    n, u, v = case
    count, labels = graph.connected_components(n, u, v)
    ref_count, ref_labels = reference(n, u, v)
    assert count == ref_count
    np.testing.assert_array_equal(labels, ref_labels)


def test_the_scipy_fallback_gives_the_same(monkeypatch):
    monkeypatch.setattr(graph, "MAX_ROUNDS", 1)
    rng = np.random.default_rng(1)
    n = 400
    p = rng.permutation(n)
    u, v = np.r_[p[:-1], rng.integers(0, n, 50)], np.r_[p[1:], rng.integers(0, n, 50)]
    u, v = u[(u % 7) != 0], v[(u % 7) != 0]  # several components
    count, labels = graph.connected_components(n, u, v)
    ref_count, ref_labels = reference(n, u, v)
    assert count == ref_count
    np.testing.assert_array_equal(labels, ref_labels)


def _symmetric(n, u, v):
    G = sp.coo_matrix((np.ones(len(u)), (u, v)), shape=(n, n)).tocsr()
    return (G + G.T).tocsr()


@pytest.mark.parametrize("case", list(graphs()), ids=lambda c: f"n{c[0]}-m{len(c[1])}")
def test_reverse_cuthill_mckee_equals_scipys(case, monkeypatch):
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    G = _symmetric(*case)  # random graphs: many components, isolated nodes, diagonal entries
    ref = reverse_cuthill_mckee(G, symmetric_mode=True)
    monkeypatch.setattr(graph, "MAX_SEARCHES", 10**9)  # the numpy searches throughout
    assert np.array_equal(graph.reverse_cuthill_mckee(G.indptr, G.indices), ref)
    # rows in another order than ascending: the searches follow the rows as SciPy does
    H = G.copy()
    rng = np.random.default_rng(1)
    for i in range(H.shape[0]):
        s = slice(H.indptr[i], H.indptr[i + 1])
        H.indices[s] = rng.permutation(H.indices[s])
    H.has_sorted_indices = False
    assert np.array_equal(graph.reverse_cuthill_mckee(H.indptr, H.indices),
                          reverse_cuthill_mckee(H, symmetric_mode=True))
    # past MAX_SEARCHES the order is SciPy's own
    monkeypatch.setattr(graph, "MAX_SEARCHES", 0)
    assert np.array_equal(graph.reverse_cuthill_mckee(G.indptr, G.indices), ref)


def test_reverse_cuthill_mckee_of_meshes_equals_scipys():
    from scipy.sparse.csgraph import reverse_cuthill_mckee

    from congviz.core.mesh import half_edges_of

    for mesh in (S.irregular_ellipsoid_mesh(800), S.torus_mesh(24, 12), S.icosphere_mesh(3)):
        he = half_edges_of(np.asarray(mesh.faces))
        G = _symmetric(mesh.n_vertices, he[:, 0], he[:, 1])
        assert np.array_equal(graph.reverse_cuthill_mckee(G.indptr, G.indices),
                              reverse_cuthill_mckee(G, symmetric_mode=True))
