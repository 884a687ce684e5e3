"""Nearest neighbours of points in space: the jet fit's neighbourhoods, the loader's duplicate vertices.

A k-d tree from ``pykdtree`` (its queries run on OpenMP threads and release the interpreter lock, so a
polled pass (:func:`congviz.core.linalg.polling`) can wrap them). Not ``scipy.spatial``: importing that
package loads Qhull, the distance metrics, the rotations and ``scipy.special``, about a fifth of a
second of every command's start-up for one k-d tree.
"""

from __future__ import annotations

import numpy as np
from pykdtree.kdtree import KDTree

#: Relative distance under which two neighbours count as equally near (:meth:`NeighbourTree.query_whole_groups`):
#: far above the rounding of distances, far below any spacing a mesh resolves.
TIE_RTOL = 1e-9

#: Neighbours asked for first when looking for close pairs; doubled while a point has that many
#: within the distance (a cluster of near-duplicates larger than the query).
_PAIR_NEIGHBOURS = 8


class NeighbourTree:
    """A k-d tree over ``points`` (``N×3``): :meth:`query` gives the ``k`` nearest of each query point."""

    def __init__(self, points):
        self.points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
        if not np.isfinite(self.points).all():
            raise ValueError("the points of a k-d tree must be finite")
        self._tree = KDTree(self.points)

    def query(self, queries, k: int, dtype=np.int64) -> np.ndarray:
        """Indices (``M×k``, nearest first; a query point in the tree is its own first neighbour) of
        the ``k ≤ N`` nearest points of the tree to each row of ``queries``; ``dtype`` of the indices
        (``np.uint32`` halves a big query's memory)."""
        q = _finite_queries(queries)
        k = int(k)
        if not 1 <= k <= len(self.points):
            raise ValueError(f"k = {k} neighbours of {len(self.points)} points")
        _, idx = self._tree.query(q, k=k)
        return np.asarray(idx, dtype=dtype).reshape(len(q), k)

    def query_whole_groups(self, queries, k: int, dtype=np.int64) -> tuple[np.ndarray, np.ndarray | None]:
        """``(indices, mask)``: the ``k`` nearest points to each query point and, where the ``k``-th
        lies inside a group of equally near points (within :data:`TIE_RTOL`), the whole group; rows
        padded to the widest (``mask`` False on the padding, a valid index there; ``None`` when no row
        has such a group). On a grid (voxel models, regular meshes, an icosphere) many points are
        equally near, and which of them make the ``k`` would otherwise be the tree's pick, depending
        on the order of the points: this neighbourhood is the same for any order and under rigid
        motions."""
        q = _finite_queries(queries)
        n, k = len(self.points), int(k)
        if not 1 <= k <= n:
            raise ValueError(f"k = {k} neighbours of {n} points")
        if k == n:
            return self.query(q, k, dtype), None
        d, idx = self._tree.query(q, k=k + 1)
        d, idx = np.asarray(d, dtype=np.float64).reshape(len(q), k + 1), np.asarray(idx).reshape(len(q), k + 1)
        cut = d[:, k - 1] * (1.0 + TIE_RTOL)
        rows = np.flatnonzero(d[:, k] <= cut)  # the (k + 1)-th as near as the k-th: a group split
        if rows.size == 0:
            return np.asarray(idx[:, :k], dtype=dtype), None
        m = k + 1
        while True:  # widen those rows until each one's last neighbour is beyond its group
            m = min(m + max(8, m // 2), n)
            dt, it = self._tree.query(q[rows], k=m)
            dt, it = np.asarray(dt, dtype=np.float64).reshape(len(rows), m), np.asarray(it).reshape(len(rows), m)
            if m == n or not (dt[:, -1] <= cut[rows]).any():
                break
        inside = dt <= cut[rows, None]  # a prefix of each row (sorted by distance)
        width = int(inside.sum(axis=1).max())
        out = np.empty((len(q), width), dtype=dtype)
        out[:, :k] = idx[:, :k]
        out[:, k:] = idx[:, :1]
        mask = np.zeros((len(q), width), dtype=bool)
        mask[:, :k] = True
        out[rows] = np.where(inside[:, :width], it[:, :width], it[:, :1])
        mask[rows] = inside[:, :width]
        return out, mask

    def query_within(self, queries, k: int, distance: float) -> tuple[np.ndarray, np.ndarray]:
        """``(distances, indices)`` (``M×k``) of up to ``k`` nearest tree points within ``distance``
        (inclusive) of each query point; missing neighbours have distance ``inf`` and index ``N``."""
        q = _finite_queries(queries)
        k = int(k)
        # the tree's bound is exclusive: widen it by a rounding, then keep d ≤ distance exactly
        d, idx = self._tree.query(q, k=k, distance_upper_bound=float(np.nextafter(distance, np.inf)))
        d, idx = np.asarray(d, dtype=np.float64).reshape(len(q), k), np.asarray(idx, dtype=np.int64).reshape(len(q), k)
        far = (idx >= len(self.points)) | ~(d <= distance)  # (the tree marks a missing one by its index)
        d[far], idx[far] = np.inf, len(self.points)
        return d, idx


def _finite_queries(queries) -> np.ndarray:
    q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if not np.isfinite(q).all():
        raise ValueError("the query points of a k-d tree must be finite")
    return q


def k_nearest(points, k: int, queries=None) -> np.ndarray:
    """The ``k`` nearest of ``points`` to each of ``queries`` (default: the points themselves, each
    then its own first neighbour), as ``M×k`` int64 indices."""
    tree = NeighbourTree(points)
    return tree.query(tree.points if queries is None else queries, k)


def close_pairs(points, distance: float) -> np.ndarray:
    """All pairs ``(i, j)``, ``i < j``, of distinct rows of ``points`` at most ``distance`` apart
    (``P×2`` int64, sorted), as ``scipy.spatial.cKDTree.query_pairs`` would give them."""
    tree = NeighbourTree(points)
    n = len(tree.points)
    if n < 2 or not distance >= 0:
        return np.zeros((0, 2), dtype=np.int64)
    # the nearest other point of every point first (the usual answer: none that close), then more
    # neighbours of the few points that have one, until no point has all of them that close
    d, idx = tree.query_within(tree.points, 2, distance)
    near = np.flatnonzero(np.isfinite(d[:, 1]))
    k = 2
    while near.size and k < n and np.isfinite(d[:, -1]).any():
        k = min(max(_PAIR_NEIGHBOURS, 2 * k), n)
        d, idx = tree.query_within(tree.points[near], k, distance)
    rows = near if k > 2 else np.arange(n, dtype=np.int64)
    i = np.repeat(rows, k).reshape(len(rows), k)
    keep = np.isfinite(d) & (idx != i)
    a, b = i[keep], idx[keep]
    pairs = np.stack([np.minimum(a, b), np.maximum(a, b)], axis=1)
    return np.unique(pairs, axis=0) if len(pairs) else np.zeros((0, 2), dtype=np.int64)
