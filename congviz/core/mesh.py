"""The triangle mesh `A` with vertices `a_i` and its combinatorics (cached, vectorised).

A :class:`TriMesh` is immutable: its arrays are read-only and every derived quantity is a
cached property, computed once (the trimesh model). Faces are oriented counter-clockwise seen
from the side the normals point to (docs/conventions.md); on closed meshes that side is the outside.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from congviz.core.linalg import Cancelled, is_cancelled, polling
from congviz.core.scipy_sparse import sp


def half_edges_of(faces) -> np.ndarray:
    """``3F×2`` directed edges ``(f[:,0],f[:,1]), (f[:,1],f[:,2]), (f[:,2],f[:,0])`` of an ``F×3`` array.

    Half-edge ``h = c*F + f`` is the edge of face ``f`` from corner ``c`` to ``c+1``, opposite to
    corner ``c+2``. :attr:`TriMesh.half_edges` caches it; this form serves raw face arrays (the
    repair of a mesh file, before there is a :class:`TriMesh`).
    """
    f = np.asarray(faces)
    return np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]], axis=0)


def vertex_face_matrix_of(faces, n_vertices: int, dtype=np.float64) -> sp.csr_matrix:
    """Sparse ``V×F`` 0/1 incidence of an ``F×3`` array: row ``v`` marks the faces of ``v``'s star.
    :attr:`TriMesh.vertex_face_matrix` caches it (float64)."""
    f = np.asarray(faces, dtype=np.int64)
    F = f.shape[0]
    return sp.csr_matrix((np.ones(3 * F, dtype=dtype), (f.reshape(-1), np.repeat(np.arange(F), 3))),
                         shape=(int(n_vertices), F))


#: Half-edges per bucket of :func:`edges_of` (one ``np.unique`` each, with a cancel poll between).
EDGE_BUCKET = 1 << 19


def edges_of(faces, n_vertices: int | None = None, *, cancel=None) -> tuple[np.ndarray, np.ndarray]:
    """``(edges, half_edge_to_edge)`` of an ``F×3`` array: the ``E×2`` unique undirected edges
    (``edges[:,0] < edges[:,1]``, lexicographic order) and the edge of every half-edge
    (:func:`half_edges_of` order). :attr:`TriMesh.edges` caches it.

    Big meshes are sorted in buckets of the lower vertex (a stable radix sort of small bucket ids,
    then one ``np.unique`` per bucket: the same result as one ``np.unique``), polling ``cancel``
    (a ``threading.Event`` or a callable) between buckets; raises :class:`~congviz.core.linalg.Cancelled`.
    """
    def keys_of_half_edges():
        he = half_edges_of(np.asarray(faces, dtype=np.int64))
        lo, hi = he.min(axis=1), he.max(axis=1)
        n = max(int(n_vertices) if n_vertices is not None else (int(hi.max()) + 1 if hi.size else 1), 1)
        return lo, n, lo * n + hi  # 1-D keys, ordered by the lower vertex first

    big = cancel if 3 * len(faces) > EDGE_BUCKET else None  # one bucket: no polls, as in the sort below
    lo, n, key = polling(keys_of_half_edges, big, "edge list")
    n_buckets = min(-(-len(key) // EDGE_BUCKET), 1 << 15)
    if n_buckets <= 1:
        keys, inverse = np.unique(key, return_inverse=True)
    else:
        def buckets():
            bucket = (lo * n_buckets // n).astype(np.int16)  # monotone in lo: buckets are key ranges
            order = np.argsort(bucket, kind="stable")  # radix sort of 16-bit ids
            return order, np.searchsorted(bucket[order], np.arange(1, n_buckets + 1), side="left")

        order, ends = polling(buckets, big, "edge list")
        parts, inverse, start, offset = [], np.empty(len(key), dtype=np.int64), 0, 0
        for end in ends:
            if is_cancelled(cancel):
                raise Cancelled("edge list cancelled")
            rows = order[start:end]
            u, inv = np.unique(key[rows], return_inverse=True)
            inverse[rows] = inv.reshape(-1) + offset
            parts.append(u)
            offset += len(u)
            start = end
        keys = np.concatenate(parts)
    return np.stack([keys // n, keys % n], axis=1), inverse.reshape(-1)


def _readonly(x: np.ndarray) -> np.ndarray:
    x = np.ascontiguousarray(x)
    x.setflags(write=False)
    return x


class TriMesh:
    """A manifold triangle mesh (vertices ``V×3`` float64, faces ``F×3`` int64).

    ``vertex_normals_file`` holds normals read from the file (OBJ ``vn``, PLY normals) when
    present, else ``None``. ``name`` is for display (usually the file name).
    """

    def __init__(self, vertices, faces, *, name: str = "", vertex_normals_file=None):
        v = np.asarray(vertices, dtype=np.float64)
        f = np.asarray(faces, dtype=np.int64)
        if v.ndim != 2 or v.shape[1] != 3:
            raise ValueError(f"vertices must be V×3, got shape {v.shape}")
        if f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"faces must be F×3, got shape {f.shape}")
        self.vertices = _readonly(v)
        self.faces = _readonly(f)
        self.name = name
        if vertex_normals_file is not None:
            vn = np.asarray(vertex_normals_file, dtype=np.float64)
            if vn.shape != v.shape:
                raise ValueError("vertex_normals_file must have the shape of vertices")
            vertex_normals_file = _readonly(vn)
        self.vertex_normals_file = vertex_normals_file

    # ------------------------------------------------------------------ sizes
    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    @property
    def n_edges(self) -> int:
        return int(self.edges.shape[0])

    def __repr__(self) -> str:
        return f"TriMesh(name={self.name!r}, vertices={self.n_vertices}, faces={self.n_faces})"

    # ------------------------------------------------------------------ geometry
    @cached_property
    def face_corners(self) -> np.ndarray:
        """``F×3×3`` corner positions ``a_i, a_j, a_k`` of each face."""
        return _readonly(self.vertices[self.faces])

    @cached_property
    def face_cross(self) -> np.ndarray:
        """``(a_j - a_i) × (a_k - a_i)`` per face (twice the area times the unit normal)."""
        c = self.face_corners
        return _readonly(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]))

    @cached_property
    def face_areas(self) -> np.ndarray:
        return _readonly(0.5 * np.linalg.norm(self.face_cross, axis=1))

    @cached_property
    def face_normals(self) -> np.ndarray:
        """Unit face normals, along the face winding."""
        n = self.face_cross
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        return _readonly(n / np.where(norm > 0, norm, 1.0))

    @cached_property
    def area_weighted_normals(self) -> np.ndarray:
        """Unit vertex normals ``Σ area_f n_f`` over the incident faces (the paper's example; winding side).

        The one implementation (``normals.vertex_normals(mesh, "area")`` returns it); a vertex whose
        sum vanishes gets ``(0, 0, 1)``.
        """
        n = np.asarray(self.vertex_face_matrix @ (self.face_areas[:, None] * self.face_normals))
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        bad = ~(norm[:, 0] > 1e-300)
        n = n / np.where(bad[:, None], 1.0, norm)
        n[bad] = (0.0, 0.0, 1.0)
        return _readonly(n)

    @cached_property
    def face_barycenters(self) -> np.ndarray:
        return _readonly(self.face_corners.mean(axis=1))

    @cached_property
    def edge_lengths(self) -> np.ndarray:
        """Lengths of the unique edges (order of :attr:`edges`)."""
        e = self.edges
        return _readonly(np.linalg.norm(self.vertices[e[:, 1]] - self.vertices[e[:, 0]], axis=1))

    @cached_property
    def mean_edge_length(self) -> float:
        return float(self.edge_lengths.mean()) if self.n_edges else 0.0

    @cached_property
    def bounding_box_diagonal(self) -> float:
        if self.n_vertices == 0:
            return 0.0
        return float(np.linalg.norm(self.vertices.max(axis=0) - self.vertices.min(axis=0)))

    # ------------------------------------------------------------------ combinatorics
    @cached_property
    def half_edges(self) -> np.ndarray:
        """``3F×2`` directed edges (:func:`half_edges_of`): half-edge ``h = c*F + f`` runs from
        corner ``c`` to ``c+1`` of face ``f``, opposite to corner ``c+2``."""
        return _readonly(half_edges_of(self.faces))

    @cached_property
    def _edge_map(self) -> tuple[np.ndarray, np.ndarray]:
        return edges_of(self.faces, self.n_vertices)

    def compute_edges(self, cancel=None) -> None:
        """Build (and cache) :attr:`edges` now, polling ``cancel`` between buckets of the sort
        (:func:`edges_of`): the one step of a big mesh's set-up that is a single long sort."""
        if "_edge_map" not in self.__dict__:
            self.__dict__["_edge_map"] = edges_of(self.faces, self.n_vertices, cancel=cancel)

    @cached_property
    def edges(self) -> np.ndarray:
        """``E×2`` unique undirected edges, ``edges[:,0] < edges[:,1]``."""
        return _readonly(self._edge_map[0])

    @cached_property
    def half_edge_to_edge(self) -> np.ndarray:
        """Index into :attr:`edges` of every half-edge (``3F``)."""
        return _readonly(self._edge_map[1])

    @cached_property
    def face_edges(self) -> np.ndarray:
        """``F×3`` edge indices; column ``c`` is the edge from corner ``c`` to ``c+1``."""
        return _readonly(self.half_edge_to_edge.reshape(3, -1).T)

    @cached_property
    def edge_face_count(self) -> np.ndarray:
        return _readonly(np.bincount(self.half_edge_to_edge, minlength=self.n_edges))

    @cached_property
    def edge_faces(self) -> np.ndarray:
        """``E×2`` faces on either side of each edge, ``-1`` where there is none (boundary).

        Only meaningful on a manifold mesh (each edge in at most two faces).
        """
        F = self.n_faces
        ef = np.full((self.n_edges, 2), -1, dtype=np.int64)
        he_face = np.tile(np.arange(F), 3)
        order = np.argsort(self.half_edge_to_edge, kind="stable")
        e_sorted = self.half_edge_to_edge[order]
        first = np.ones(len(order), dtype=bool)
        first[1:] = e_sorted[1:] != e_sorted[:-1]
        ef[e_sorted[first], 0] = he_face[order[first]]
        second = ~first
        ef[e_sorted[second], 1] = he_face[order[second]]
        return _readonly(ef)

    @cached_property
    def face_adjacency(self) -> np.ndarray:
        """``F×3`` neighbour face across edge ``c`` (corner ``c`` to ``c+1``), ``-1`` on the boundary."""
        ef = self.edge_faces[self.face_edges]  # F×3×2
        own = np.arange(self.n_faces)[:, None]
        nb = np.where(ef[..., 0] == own, ef[..., 1], ef[..., 0])
        return _readonly(nb)

    @cached_property
    def boundary_edges(self) -> np.ndarray:
        """Indices of edges with exactly one face."""
        return _readonly(np.flatnonzero(self.edge_face_count == 1))

    @cached_property
    def boundary_vertex_mask(self) -> np.ndarray:
        mask = np.zeros(self.n_vertices, dtype=bool)
        mask[self.edges[self.boundary_edges].reshape(-1)] = True
        mask.setflags(write=False)
        return mask

    @property
    def n_boundary_vertices(self) -> int:
        return int(self.boundary_vertex_mask.sum())

    @property
    def is_closed(self) -> bool:
        return self.boundary_edges.size == 0

    @cached_property
    def euler_characteristic(self) -> int:
        """χ = V − E + F (over referenced vertices)."""
        return self.n_vertices - self.n_edges + self.n_faces

    @property
    def degrees_of_freedom(self) -> int:
        """d.o.f. = 2χ − b of the fixed-vertex, fixed-boundary problem (Sect. 5)."""
        return 2 * self.euler_characteristic - self.n_boundary_vertices

    @cached_property
    def vertex_face_matrix(self) -> sp.csr_matrix:
        """Sparse ``V×F`` incidence (1 where vertex is a corner of the face)."""
        return vertex_face_matrix_of(self.faces, self.n_vertices)

    @cached_property
    def vertex_adjacency(self) -> sp.csr_matrix:
        """Sparse symmetric ``V×V`` adjacency of the edge graph."""
        e = self.edges
        V = self.n_vertices
        data = np.ones(2 * len(e))
        m = sp.csr_matrix((data, (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])), shape=(V, V))
        return m

    @cached_property
    def vertex_valence(self) -> np.ndarray:
        return _readonly(np.diff(self.vertex_adjacency.indptr))

    # ------------------------------------------------------------------ transforms
    def transformed(self, scale: float = 1.0, rotation=None, translation=None) -> TriMesh:
        """A copy with vertices ``scale * R a + t`` (normals from the file rotated too)."""
        v = self.vertices
        vn = self.vertex_normals_file
        if rotation is not None:
            R = np.asarray(rotation, dtype=float)
            v = v @ R.T
            vn = None if vn is None else vn @ R.T
        v = v * scale
        if translation is not None:
            v = v + np.asarray(translation, dtype=float)
        return TriMesh(v, self.faces, name=self.name, vertex_normals_file=vn)

    def with_vertices(self, vertices) -> TriMesh:
        return TriMesh(vertices, self.faces, name=self.name, vertex_normals_file=self.vertex_normals_file)
