"""The k-d tree of the jet fit and the loader against scipy's (the reference implementation)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from congviz.core.nearest import NeighbourTree, close_pairs, k_nearest


def _points(n=2000, seed=0):
    return np.random.default_rng(seed).standard_normal((n, 3))


def test_k_nearest_matches_scipy_distances():
    pts = _points()
    q = _points(300, seed=1)
    idx = k_nearest(pts, 25, q)
    d_ref, _ = cKDTree(pts).query(q, k=25)
    assert idx.shape == (300, 25) and idx.dtype == np.int64
    # the same neighbours, nearest first (compared by distance: ties may be ordered either way)
    np.testing.assert_allclose(np.linalg.norm(pts[idx] - q[:, None], axis=2), d_ref, rtol=0, atol=1e-12)


def test_a_point_of_the_tree_is_its_own_first_neighbour():
    pts = _points(500)
    idx = k_nearest(pts, 4)
    assert np.array_equal(idx[:, 0], np.arange(500))


def test_query_dtype_and_bad_k():
    tree = NeighbourTree(_points(50))
    assert tree.query(tree.points, 3, np.uint32).dtype == np.uint32
    with pytest.raises(ValueError):
        tree.query(tree.points, 51)
    with pytest.raises(ValueError):
        tree.query(tree.points, 0)


@pytest.mark.parametrize("cluster", [1, 3, 12, 40])
def test_close_pairs_match_query_pairs(cluster):
    # well separated points plus one cluster of `cluster` near-duplicates: larger than the first
    # query (8 neighbours), so the query must widen to find every pair
    rng = np.random.default_rng(cluster)
    pts = 10.0 * rng.standard_normal((3000, 3))
    pts[:cluster] = pts[0] + 1e-4 * rng.standard_normal((cluster, 3))
    tol = 1e-3
    ref = cKDTree(pts).query_pairs(tol, output_type="ndarray")
    ref = np.unique(np.sort(ref, axis=1), axis=0) if len(ref) else np.zeros((0, 2), dtype=np.int64)
    got = close_pairs(pts, tol)
    assert got.dtype == np.int64
    assert np.array_equal(got, ref)
    assert len(got) >= cluster * (cluster - 1) // 2


def test_close_pairs_distance_is_inclusive():
    pts = np.array([[0.0, 0, 0], [0.5, 0, 0], [2.0, 0, 0]])
    assert close_pairs(pts, 0.5).tolist() == [[0, 1]]
    assert close_pairs(pts, 0.4999).shape == (0, 2)
    assert close_pairs(pts[:1], 1.0).shape == (0, 2)


def test_non_finite_points_are_refused():
    pts = _points(20)
    bad = pts.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        NeighbourTree(bad)
    with pytest.raises(ValueError, match="finite"):
        NeighbourTree(pts).query(bad, 2)


def test_missing_neighbours_are_marked_whatever_the_scale():
    # far beyond the tree's own marker distance (~1.3e154): a missing neighbour is still missing
    pts = 1e200 * _points(10)
    d, idx = NeighbourTree(pts).query_within(pts, 3, 1e190)
    assert np.array_equal(idx[:, 0], np.arange(10)) and (idx[:, 1:] == 10).all() and np.isinf(d[:, 1:]).all()


def _grid(n=12):
    g = np.arange(n, dtype=np.float64)
    return np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)


def test_a_group_of_equally_near_points_is_never_split():
    pts = _grid()
    centre = np.flatnonzero((pts == 5.0).all(axis=1))
    tree = NeighbourTree(pts)
    # lattice shells of 1 + 6 + 12 points around a point: the 10th nearest lies in the √2 shell,
    # which is taken whole
    idx, mask = tree.query_whole_groups(pts[centre], 10)
    got = idx[0][mask[0]]
    d = np.linalg.norm(pts[got] - pts[centre[0]], axis=1)
    assert len(got) == 19 and len(set(got.tolist())) == 19 and d.max() == pytest.approx(np.sqrt(2.0))
    assert (idx[0][~mask[0]] < len(pts)).all()  # the padding is a valid index


def test_neighbourhoods_with_ties_do_not_depend_on_the_order_of_the_points():
    pts = _grid(8)
    perm = np.random.default_rng(3).permutation(len(pts))
    a_idx, a_mask = NeighbourTree(pts).query_whole_groups(pts, 25)
    b_idx, b_mask = NeighbourTree(pts[perm]).query_whole_groups(pts[perm], 25)
    inv = np.argsort(perm)
    for v in range(0, len(pts), 7):
        mine = set(a_idx[v][a_mask[v]].tolist())
        theirs = set(perm[b_idx[inv[v]][b_mask[inv[v]]]].tolist())
        assert mine == theirs


def test_no_ties_no_mask():
    pts = _points(400)
    idx, mask = NeighbourTree(pts).query_whole_groups(pts, 25)
    assert mask is None and np.array_equal(idx, k_nearest(pts, 25))
