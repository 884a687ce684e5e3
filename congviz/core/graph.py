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
    from scipy.sparse.csgraph import connected_components as cc

    from congviz.core.scipy_sparse import sp

    G = sp.coo_matrix((np.ones(len(u), dtype=np.int8), (parent[u], parent[v])), shape=(n, n))
    _, lab = cc(G, directed=False)
    _, first, inv = np.unique(lab[parent], return_index=True, return_inverse=True)  # nodes with their roots
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))  # numbered by their smallest node
    return len(first), rank[inv.reshape(-1)]


#: Breadth-first searches (components of more than one node) before the order is left to
#: ``scipy.sparse.csgraph``: each is a Python loop over its levels.
MAX_SEARCHES = 64


def reverse_cuthill_mckee(indptr, indices) -> np.ndarray:
    """The reverse Cuthill-McKee order of the symmetric graph with the CSR structure ``(indptr,
    indices)``, the same permutation as ``scipy.sparse.csgraph.reverse_cuthill_mckee(G,
    symmetric_mode=True)``: breadth-first searches from the unvisited node of lowest degree (the
    nodes taken in ``np.argsort`` order of their degrees: a row's entries, one more with a diagonal
    entry), every node's unvisited neighbours appended in the order of its row and then stably
    sorted by degree, the whole order reversed. Here one level of a search at a time, in numpy
    (the optimiser's long solves need the order, and ``scipy.sparse.csgraph`` would load
    ``scipy.linalg`` with it, ~40 ms of a command); a graph of more than :data:`MAX_SEARCHES`
    components with edges is handed to SciPy."""
    indptr = np.asarray(indptr, dtype=np.int64)
    indices = np.asarray(indices, dtype=np.int64)
    n = len(indptr) - 1
    rows = np.repeat(np.arange(n), np.diff(indptr))
    diagonal = np.zeros(n, dtype=bool)
    diagonal[rows[indices == rows]] = True
    # SciPy's degrees are its index type (int32), sorted as such
    degree = (np.diff(indptr) + diagonal).astype(np.int32)
    seeds = np.argsort(degree)
    order = np.empty(n, dtype=np.int64)
    visited = np.zeros(n, dtype=bool)
    isolated = int(np.count_nonzero(degree == 0))  # the first seeds: each its own search
    order[:isolated] = seeds[:isolated]
    visited[seeds[:isolated]] = True
    count = isolated
    searches = 0
    wide = int(degree.max(initial=0)) + 1  # parent · wide + degree orders by parent, then degree
    for seed in seeds[isolated:]:
        if visited[seed]:
            continue
        searches += 1
        if searches > MAX_SEARCHES:
            return _scipy_rcm(indptr, indices)
        order[count] = seed
        visited[seed] = True
        start, count = count, count + 1
        while start < count:  # one level: the nodes order[start:count]
            level = order[start:count]
            lo = indptr[level]
            lengths = indptr[level + 1] - lo
            ends = np.cumsum(lengths)
            total = int(ends[-1])
            if total == 0:
                break
            # the neighbours of the level's nodes, in the level's order and each row's; the sort key
            # of each: its parent's place in the level, then its degree
            nb = indices[np.arange(total) + np.repeat(lo - ends + lengths, lengths)]
            key = np.repeat(np.arange(len(level)) * wide, lengths)
            new = ~visited[nb]
            nb, key = nb[new], key[new]
            # a node reached from several of the level's nodes belongs to the first of them
            _, first = np.unique(nb, return_index=True)
            first.sort()
            nb = nb[first]
            # per parent, stably by degree (SciPy's insertion sort)
            nb = nb[np.argsort(key[first] + degree[nb], kind="stable")]
            visited[nb] = True
            order[count : count + len(nb)] = nb
            start, count = count, count + len(nb)
    return order[::-1].copy()


def _scipy_rcm(indptr, indices) -> np.ndarray:
    from scipy.sparse.csgraph import reverse_cuthill_mckee as rcm

    from congviz.core.scipy_sparse import sp

    n = len(indptr) - 1
    G = sp.csr_matrix((np.ones(len(indices)), indices, indptr), shape=(n, n))
    return np.asarray(rcm(G, symmetric_mode=True), dtype=np.int64)
