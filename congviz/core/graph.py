"""Connected components of an undirected graph given by its edges, in numpy.

Every load needs them (the repair's vertex merge, bow-tie split and winding fix), and
``scipy.sparse.csgraph`` brings ``scipy.sparse.linalg`` and ``scipy.linalg`` with it: a fifth of a
command's start-up for three calls of a few milliseconds. Here: a union-find over all edges at once
(each root hooked to the smallest root it is joined to, then the pointers compressed), a handful of
rounds on a mesh's graphs. A graph that needs more rounds than :data:`MAX_ROUNDS` (no mesh measured
does) is handed to SciPy.
"""

from __future__ import annotations

import numpy as np

#: Hooking rounds before the components are left to ``scipy.sparse.csgraph``.
MAX_ROUNDS = 32


def connected_components(n: int, rows, cols) -> tuple[int, np.ndarray]:
    """``(count, labels)`` of the graph on nodes ``0..n-1`` with the undirected edges
    ``(rows[k], cols[k])``; the labels number the components in the order of their smallest node,
    as ``scipy.sparse.csgraph.connected_components(..., directed=False)`` does."""
    u = np.asarray(rows, dtype=np.int64).reshape(-1)
    v = np.asarray(cols, dtype=np.int64).reshape(-1)
    parent = np.arange(n, dtype=np.int64)
    for _ in range(MAX_ROUNDS):
        pu, pv = parent[u], parent[v]  # the roots (the pointers are compressed)
        apart = pu != pv
        if not apart.any():
            break
        u, v, pu, pv = u[apart], v[apart], pu[apart], pv[apart]  # only edges still between trees
        np.minimum.at(parent, np.maximum(pu, pv), np.minimum(pu, pv))  # hook the larger root lower
        while True:  # every pointer to its root (they only point to smaller nodes: no cycles)
            up = parent[parent]
            if np.array_equal(up, parent):
                break
            parent = up
    else:
        return _scipy_components(n, u, v, parent)
    roots = parent == np.arange(n)
    rank = np.cumsum(roots) - 1  # the roots are the components' smallest nodes: number them in order
    return int(roots.sum()), rank[parent]


def _scipy_components(n: int, u: np.ndarray, v: np.ndarray, parent: np.ndarray) -> tuple[int, np.ndarray]:
    """The components of the trees so far joined by the edges still between them, by SciPy."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components as cc

    G = sp.coo_matrix((np.ones(len(u), dtype=np.int8), (parent[u], parent[v])), shape=(n, n))
    _, lab = cc(G, directed=False)
    _, first, inv = np.unique(lab[parent], return_index=True, return_inverse=True)  # nodes with their roots
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))  # numbered by their smallest node
    return len(first), rank[inv.reshape(-1)]
