"""Validation and repair of a polygon mesh into a manifold, consistently oriented :class:`TriMesh`.

Every tolerance is relative to the size of the mesh, so a valid mesh at 1e12 or 1e-12 scale
survives intact. Repairs, in order (one step function each): polygons triangulated
(:mod:`~congviz.core.io.triangulation`), unreferenced vertices dropped, duplicate vertices merged
(tolerance ``1e-10`` × bounding-box diagonal), degenerate and duplicate faces removed,
non-manifold vertices (bow-ties) split, inconsistent winding fixed per component, closed
components oriented outward (positive signed volume). Each repair is announced as one line
``"<label>: <repair>"``; what cannot be repaired raises :class:`~congviz.core.io.common.MeshError`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from congviz.core.graph import connected_components
from congviz.core.hashing import row_hashes
from congviz.core.io.common import DEGENERATE_TOLERANCE, MERGE_TOLERANCE, Flat, MeshError, fmt_point
from congviz.core.io.triangulation import triangulate
from congviz.core.mesh import TriMesh, half_edges_of
from congviz.core.nearest import close_pairs
from congviz.core.scale import coordinate_scale, size_problem


def repair_mesh(vertices, polygons, *, name: str = "", vertex_normals=None) -> tuple[TriMesh, list[str]]:
    """Validate and repair an in-memory mesh.

    ``vertices``: ``V×3`` coordinates; ``polygons``: a list of vertex-index sequences (any sizes
    >= 3) or an ``F×k`` integer array, indices 0-based. ``vertex_normals``: optional ``V×3``
    normals to carry along (averaged where vertices are merged). Returns the repaired
    :class:`TriMesh` and the list of repair announcements; raises :class:`MeshError`.
    """
    return repair(vertices, polygons, label=name or "mesh", name=name, normals=vertex_normals, index_base=0)


@dataclass
class _Work:
    """The mesh being repaired: vertices, triangles, normals, each vertex's index in the input."""

    label: str
    index_base: int
    V: np.ndarray
    orig: np.ndarray
    normals: np.ndarray | None = None
    tri: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)
    #: ``V`` is the input divided by this power of two (:func:`congviz.core.scale.coordinate_scale`)
    scale: float = 1.0

    def warn(self, msg: str) -> None:
        self.warnings.append(f"{self.label}: {msg}")

    def vertex(self, i: int) -> str:
        """``vertex N (x, y, z)`` with the input's index (for messages)."""
        return f"vertex {int(self.orig[i]) + self.index_base} {fmt_point(self.V[i] * self.scale)}"

    def drop_unreferenced(self) -> int:
        used = np.zeros(len(self.V), dtype=bool)
        used[self.tri.reshape(-1)] = True
        if used.all():
            return 0
        self.tri = (np.cumsum(used) - 1)[self.tri]
        self.V, self.orig = self.V[used], self.orig[used]
        if self.normals is not None:
            self.normals = self.normals[used]
        return int((~used).sum())


def repair(vertices, polygons, *, label: str, name: str, normals, index_base: int) -> tuple[TriMesh, list[str]]:
    """The repair pipeline (see the module docstring); ``index_base`` is 1 for OBJ messages."""
    V = _checked_vertices(vertices, label, index_base)
    problem = size_problem(V)
    if problem:
        raise MeshError(label, problem)
    # the geometric tests (merging, areas, volumes) on coordinates of magnitude ~1: dividing by a
    # power of two is exact, and squares and cubes of huge or tiny coordinates stay representable
    s = coordinate_scale(V)
    w = _Work(label, index_base, V / s, np.arange(len(V)), scale=s)
    w.normals = _checked_normals(normals, w)
    idx, sizes = _checked_polygons(polygons, len(V), label)
    n_short = _triangulate_polygons(w, idx, sizes)
    n_unref = w.drop_unreferenced()
    _merge_duplicate_vertices(w)
    _remove_degenerate_faces(w, n_short, len(sizes))
    _remove_duplicate_faces(w)
    n_unref += w.drop_unreferenced()
    if n_unref:
        w.warn(f"dropped {n_unref} unreferenced vert{'ices' if n_unref != 1 else 'ex'}")
    pairs = _interior_edge_pairs(w)
    _split_bowties(w, pairs)
    comp, n_comp = _fix_winding(w, pairs)
    _orient_outward(w, pairs, comp, n_comp)
    problem = size_problem(np.zeros(0), _mean_half_edge_length(w.V, w.tri) * s)
    if problem:
        raise MeshError(label, problem)
    # the input's own coordinates (every vertex of w.V is an input vertex, w.orig says which)
    return TriMesh(V[w.orig], w.tri, name=name, vertex_normals_file=w.normals), w.warnings


# ---------------------------------------------------------------------------------- input checks
def _checked_vertices(vertices, label: str, index_base: int) -> np.ndarray:
    try:
        V = np.asarray(vertices, dtype=np.float64)
    except (TypeError, ValueError):
        raise MeshError(label, "vertex coordinates are not numbers") from None
    if V.size == 0:
        V = V.reshape(0, 3)
    if V.ndim != 2 or V.shape[1] != 3:
        if V.ndim == 2 and V.shape[1] == 2:
            raise MeshError(label, "vertices are 2-D (x y); need 3 coordinates (x y z)")
        raise MeshError(label, f"vertices must be V×3, got shape {V.shape}")
    finite = np.isfinite(V).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite)
        raise MeshError(
            label,
            f"{bad.size} vertices have NaN or infinite coordinates "
            f"(e.g. vertex {int(bad[0]) + index_base}: {fmt_point(V[bad[0]])})",
        )
    return V


def _checked_normals(normals, w: _Work):
    if normals is None:
        return None
    normals = np.asarray(normals, dtype=np.float64)
    if normals.shape != w.V.shape:
        raise MeshError(w.label, f"vertex normals must have the shape of the vertices {w.V.shape}, got {normals.shape}")
    if not np.isfinite(normals).all():
        w.warn("ignoring the normals from the file (NaN or infinite values)")
        return None
    nn = np.linalg.norm(normals, axis=1, keepdims=True)
    return normals / np.where(nn > 0, nn, 1.0)


def _checked_polygons(polygons, nV: int, label: str) -> tuple[np.ndarray, np.ndarray]:
    idx, sizes = _as_flat_polygons(polygons, label)
    if len(sizes) == 0:
        raise MeshError(label, f"no faces (the mesh has {nV} vertices but no faces)")
    if idx.size:
        bad = (idx < 0) | (idx >= nV)
        if bad.any():
            c = int(np.flatnonzero(bad)[0])
            f = int(np.searchsorted(np.cumsum(sizes), c, side="right"))
            raise MeshError(label, f"face {f} has vertex index {int(idx[c])}, out of range "
                                   f"(the mesh has {nV} vertices)")
    return idx, sizes


def _as_flat_polygons(polygons, label):
    """``(indices, sizes)`` from a tuple ``(indices, sizes)``, an ``F×k`` array or a list of sequences."""
    if isinstance(polygons, Flat):
        return np.asarray(polygons[0], dtype=np.int64), np.asarray(polygons[1], dtype=np.int64)
    if isinstance(polygons, np.ndarray) and polygons.dtype != object:
        arr = polygons
        if arr.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
        if arr.ndim != 2:
            raise MeshError(label, f"faces must be an F×k index array, got shape {arr.shape}")
        flat = _to_index_array(arr.reshape(-1), label)
        return flat, np.full(arr.shape[0], arr.shape[1], dtype=np.int64)
    seqs = [np.asarray(q).reshape(-1) for q in polygons]
    if not seqs:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    sizes = np.array([len(q) for q in seqs], dtype=np.int64)
    flat = _to_index_array(np.concatenate(seqs), label)
    return flat, sizes


def _to_index_array(a: np.ndarray, label) -> np.ndarray:
    if a.dtype.kind in "iu":
        return a.astype(np.int64)
    if a.dtype.kind == "f" or a.dtype.kind == "b":
        af = a.astype(np.float64)
        if not np.isfinite(af).all() or (af != np.round(af)).any():
            raise MeshError(label, "face indices must be integers")
        return af.astype(np.int64)
    try:
        return a.astype(np.int64)
    except (TypeError, ValueError):
        raise MeshError(label, "face indices must be integers") from None


# ---------------------------------------------------------------------------------- repairs
def _triangulate_polygons(w: _Work, idx: np.ndarray, sizes: np.ndarray) -> int:
    """Triangles from the polygons; returns the number of polygons with fewer than 3 corners."""
    n_short = int((sizes < 3).sum())
    tri, n_poly = triangulate(w.V, idx, sizes)
    if n_poly:
        n_quads = int((sizes == 4).sum())
        n_big = n_poly - n_quads
        what = " and ".join(
            s
            for s in (
                f"{n_quads} quad{'s' * (n_quads != 1)}" if n_quads else "",
                f"{n_big} polygon{'s' * (n_big != 1)} with more than 4 sides" if n_big else "",
            )
            if s
        )
        n_tri_new = int((sizes[sizes > 3] - 2).sum())
        w.warn(f"triangulated {what} into {n_tri_new} triangles")
    if len(tri) == 0:
        raise MeshError(w.label, f"all {len(sizes)} faces are degenerate (fewer than 3 vertices)")
    w.tri = tri
    return n_short


def _merge_duplicate_vertices(w: _Work) -> None:
    V = w.V
    diag = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    remap, n_groups = _merge_map(V, MERGE_TOLERANCE * diag)
    if n_groups == len(V):
        return
    n_merged = len(V) - n_groups
    first = np.full(n_groups, len(V), dtype=np.int64)
    np.minimum.at(first, remap, np.arange(len(V)))
    if w.normals is not None:
        acc = np.zeros((n_groups, 3))
        np.add.at(acc, remap, w.normals)
        nn = np.linalg.norm(acc, axis=1, keepdims=True)
        w.normals = np.where(nn > 0, acc / np.where(nn > 0, nn, 1.0), w.normals[first])
    w.V, w.orig, w.tri = V[first], w.orig[first], remap[w.tri]
    noun = "vertices" if n_merged != 1 else "vertex"
    w.warn(f"merged {n_merged} duplicate {noun} (tolerance {MERGE_TOLERANCE:g} × bounding-box diagonal)")


def _remove_degenerate_faces(w: _Work, n_short: int, n_faces_in: int) -> None:
    tri = w.tri
    rep = (tri[:, 0] == tri[:, 1]) | (tri[:, 1] == tri[:, 2]) | (tri[:, 2] == tri[:, 0])
    c = w.V[tri]
    e0 = c[:, 1] - c[:, 0]
    e1 = c[:, 2] - c[:, 0]
    e2 = c[:, 2] - c[:, 1]
    cr = np.linalg.norm(np.cross(e0, e1), axis=1)
    lmax2 = np.maximum(np.maximum((e0 * e0).sum(1), (e1 * e1).sum(1)), (e2 * e2).sum(1))
    degenerate = rep | (cr <= DEGENERATE_TOLERANCE * lmax2)
    n_deg = int(degenerate.sum()) + n_short
    if degenerate.all():
        raise MeshError(w.label, f"all {n_faces_in} faces are degenerate (zero area or repeated vertices)")
    if n_deg:
        w.tri = tri[~degenerate]
        w.warn(f"removed {n_deg} degenerate face{'s' * (n_deg != 1)} (zero area or repeated vertices)")


def _remove_duplicate_faces(w: _Work) -> None:
    _, first_f = _unique_rows(np.sort(w.tri, axis=1))
    if len(first_f) < len(w.tri):
        n_dup = len(w.tri) - len(first_f)
        w.tri = w.tri[first_f]
        w.warn(f"removed {n_dup} duplicate face{'s' * (n_dup != 1)}")


@dataclass(frozen=True)
class _EdgePairs:
    """The two half-edges ``h1, h2`` (``h = c*F + f``) of every interior edge, their faces, and
    whether both faces traverse the edge the same way (``same_dir``: inconsistent winding)."""

    h1: np.ndarray
    h2: np.ndarray
    f1: np.ndarray
    f2: np.ndarray
    same_dir: np.ndarray


def _interior_edge_pairs(w: _Work) -> _EdgePairs:
    """Pairs the half-edges of every edge; an edge in more than two faces is not repairable."""
    tri = w.tri
    F, nV = len(tri), len(w.V)
    he = half_edges_of(tri)
    lo = np.minimum(he[:, 0], he[:, 1])
    hi = np.maximum(he[:, 0], he[:, 1])
    ekey = lo * nV + hi
    n_he = len(ekey)
    if nV * nV * max(n_he, 1) < 2**62:  # keys made unique by the half-edge: a plain sort is then stable
        order = np.argsort(ekey * n_he + np.arange(n_he))
    else:
        order = np.argsort(ekey, kind="stable")
    sk = ekey[order]
    start = np.r_[True, sk[1:] != sk[:-1]]
    counts = np.bincount(np.cumsum(start) - 1)
    if (counts > 2).any():
        nm = np.flatnonzero(counts > 2)
        h0 = order[np.flatnonzero(start)[nm[0]]]
        n_nm = nm.size
        raise MeshError(
            w.label,
            f"not manifold: {n_nm} edge{'s are' if n_nm != 1 else ' is'} shared by more than 2 faces "
            f"(e.g. the edge between {w.vertex(int(lo[h0]))} and {w.vertex(int(hi[h0]))} is shared by "
            f"{int(counts[nm[0]])} faces)",
        )
    # pairs of half-edges on interior edges (consecutive in sorted order)
    pair = np.flatnonzero(~start[1:]) if len(sk) > 1 else np.zeros(0, dtype=np.int64)
    h1, h2 = order[pair], order[pair + 1]
    return _EdgePairs(h1, h2, h1 % F, h2 % F, he[h1, 0] == he[h2, 0])


def _split_bowties(w: _Work, pairs: _EdgePairs) -> None:
    """Split vertices whose corners form more than one fan (non-manifold vertices, bow-ties)."""
    tri = w.tri
    F, nV = len(tri), len(w.V)
    h1, h2, same_dir = pairs.h1, pairs.h2, pairs.same_dir

    def corner_end(h):
        return ((h // F + 1) % 3) * F + h % F

    ca = np.where(same_dir, h2, corner_end(h2))  # corner of f2 at he[h1, 0]
    cb = np.where(same_dir, corner_end(h2), h2)  # corner of f2 at he[h1, 1]
    rows = np.r_[h1, corner_end(h1)]
    cols = np.r_[ca, cb]
    n_corner = 3 * F
    n_fans, fan = connected_components(n_corner, rows, cols)
    if n_fans <= nV:
        return
    corner_v = tri.T.reshape(-1)  # corner c*F+f -> vertex tri[f, c]
    fan_v = np.zeros(n_fans, dtype=np.int64)
    fan_v[fan] = corner_v
    fans_per_v = np.bincount(fan_v, minlength=nV)
    n_bow = int((fans_per_v > 1).sum())
    new_order = np.lexsort((np.arange(n_fans), fan_v))  # by vertex, then fan
    new_id = np.empty(n_fans, dtype=np.int64)
    new_id[new_order] = np.arange(n_fans)
    w.V = w.V[fan_v[new_order]]
    w.orig = w.orig[fan_v[new_order]]
    if w.normals is not None:
        w.normals = w.normals[fan_v[new_order]]
    w.tri = new_id[fan].reshape(3, F).T.copy()
    w.warn(f"split {n_bow} non-manifold vert{'ices' if n_bow != 1 else 'ex'} (bow-ties) into "
           f"{n_bow + n_fans - nV} separate copies")


def _fix_winding(w: _Work, pairs: _EdgePairs) -> tuple[np.ndarray, int]:
    """Flip faces to the majority orientation of their component; returns (component, count)."""
    tri = w.tri
    F = len(tri)
    f1, f2, same_dir = pairs.f1, pairs.f2, pairs.same_dir
    n_comp, comp = connected_components(F, f1, f2)
    # orientation double cover: node f = face as given, f+F = face flipped
    a_ = np.where(same_dir, f2 + F, f2)
    b_ = np.where(same_dir, f2, f2 + F)
    _, lab = connected_components(2 * F, np.r_[f1, f1 + F], np.r_[a_, b_])
    if (lab[:F] == lab[F:]).any():
        f = int(np.flatnonzero(lab[:F] == lab[F:])[0])
        nbad = int(np.unique(comp[lab[:F] == lab[F:]]).size)
        raise MeshError(
            w.label,
            f"not orientable: {nbad} component{'s are' if nbad != 1 else ' is'} one-sided (like a Möbius "
            f"strip), e.g. the one with the face at {fmt_point(w.V[tri[f]].mean(axis=0) * w.scale)}",
        )
    ref = np.full(n_comp, F, dtype=np.int64)
    np.minimum.at(ref, comp, np.arange(F))
    flip = lab[:F] != lab[ref[comp]]
    n_flip_c = np.bincount(comp, weights=flip, minlength=n_comp)
    n_face_c = np.bincount(comp, minlength=n_comp)
    invert = n_flip_c > n_face_c - n_flip_c  # keep the majority orientation of each component
    flip ^= invert[comp]
    n_flip = int(flip.sum())
    if n_flip:
        tri[flip] = tri[flip][:, [0, 2, 1]]
        w.warn(f"fixed inconsistent winding: flipped {n_flip} face{'s' * (n_flip != 1)}")
    if n_comp > 1:
        w.warn(f"the mesh has {n_comp} connected components (all kept)")
    return comp, n_comp


def _orient_outward(w: _Work, pairs: _EdgePairs, comp: np.ndarray, n_comp: int) -> None:
    """Reverse closed components with negative signed volume (normals point outward)."""
    tri, V = w.tri, w.V
    F = len(tri)
    paired = np.zeros(3 * F, dtype=bool)
    paired[pairs.h1] = True
    paired[pairs.h2] = True
    open_face = ~paired.reshape(3, F).all(axis=0)
    has_boundary = np.bincount(comp, weights=open_face, minlength=n_comp) > 0
    if has_boundary.all():
        return
    center = 0.5 * (V.max(axis=0) + V.min(axis=0))
    c = V[tri] - center
    vol6 = np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2]))
    vol = np.bincount(comp, weights=vol6, minlength=n_comp)
    size = np.bincount(comp, weights=np.abs(vol6), minlength=n_comp)
    inward = ~has_boundary & (vol < -1e-9 * size)
    if inward.any():
        fl = inward[comp]
        tri[fl] = tri[fl][:, [0, 2, 1]]
        k = int(inward.sum())
        n_closed = int((~has_boundary).sum())
        w.warn(f"reversed the orientation of {k} of {n_closed} closed component{'s' * (n_closed != 1)} "
               "so that the normals point outward")


# ---------------------------------------------------------------------------------- helpers
def _mean_half_edge_length(V: np.ndarray, tri: np.ndarray) -> float:
    """The mean length of the faces' sides (interior edges counted twice): the size check's scale."""
    c = V[tri]
    return float(np.mean(np.linalg.norm(c - np.roll(c, 1, axis=1), axis=2))) if len(tri) else 0.0


def _unique_rows(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``A`` (``N×k``): group of each row, numbered by first occurrence, and the
    first row of each group (ascending)."""
    n = len(A)
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    if _all_rows_distinct(A):  # the usual answer, from one sort of 64-bit keys instead of a lexsort
        return np.arange(n, dtype=np.int64), np.arange(n, dtype=np.int64)
    order = np.lexsort(A.T[::-1])  # stable: equal rows stay in file order
    S = A[order]
    start = np.r_[True, (S[1:] != S[:-1]).any(axis=1)]
    run = np.cumsum(start) - 1
    first_of_run = order[start]
    rank = np.empty(len(first_of_run), dtype=np.int64)
    rank[np.argsort(first_of_run)] = np.arange(len(first_of_run))
    group = np.empty(n, dtype=np.int64)
    group[order] = rank[run]
    return group, np.sort(first_of_run)


def _all_rows_distinct(A: np.ndarray) -> bool:
    """True when no two rows of ``A`` (``N×k``, 8-byte entries) are equal, judged by a 64-bit hash of
    each row's bits: equal rows have equal hashes, so distinct hashes prove distinct rows (``False``
    says only "maybe equal"; the caller then compares the rows themselves)."""
    A = np.ascontiguousarray(A)
    if A.ndim != 2 or A.dtype.itemsize != 8:
        return False
    h = row_hashes(A)
    h.sort()
    return not bool((h[1:] == h[:-1]).any())


def _merge_map(V: np.ndarray, tol: float) -> tuple[np.ndarray, int]:
    """Map every vertex to its group of vertices within ``tol``; groups numbered by first occurrence."""
    n = len(V)
    remap, first = _unique_rows(V + 0.0)  # exact duplicates (+0.0 turns -0.0 into 0.0)
    U = V[first]
    if tol > 0 and len(U) > 1:
        pairs = close_pairs(U, tol)
        if len(pairs):
            m = len(U)
            _, lab = connected_components(m, pairs[:, 0], pairs[:, 1])
            fst = np.full(lab.max() + 1, m, dtype=np.int64)
            np.minimum.at(fst, lab, np.arange(m))
            r2 = np.empty(len(fst), dtype=np.int64)
            r2[np.argsort(fst, kind="stable")] = np.arange(len(fst))
            remap = r2[lab][remap]
    n_groups = int(remap.max()) + 1 if n else 0
    return remap, n_groups
