"""Principal, asymptotic and torsal lines traced across the faces of a mesh (Fig. 3, 10, 11).

Pure numpy/scipy (no Qt, no VTK). The pipeline is

1. a per-face *line field* (:class:`LineField`, sign-free unit directions in the face planes plus a
   per-face stop code): :func:`principal_field`, :func:`asymptotic_fields`, :func:`torsal_fields`;
2. seeds: :func:`even_seeds` (Poisson-disk face barycenters) or :func:`seed_from_point` (a pick);
3. :func:`trace_lines` (or :func:`trace_even`, evenly spaced lines à la Jobard-Lefer) returning
   :class:`Polylines`;
4. for torsal lines, :func:`torsal_lines` maps the polylines traced on ``A`` to ``B = A + e`` and
   builds the piecewise-flat developable strips between them (:class:`TorsalLines`).

Two tracers, both vectorised over all active half-lines (every step advances every active line by
one face, or by one sub-step):

- ``method="face"`` (**the default, used by the app and the CLI**): the field is constant on each
  face; a line enters a face through an edge, follows the face's direction (its sign chosen to
  agree with the incoming direction) to the exit edge and continues in the neighbour. One point per
  edge crossing; every segment lies in one face.
- ``method="vertex"``: the face field is averaged to the vertices (area-weighted structure tensor
  ``Σ d dᵀ``, so the sign-free line field averages with sign alignment; its coherence weights the
  interpolation and vanishes at field singularities) and interpolated with barycentric
  coordinates inside each face; lines advance by midpoint (RK2) sub-steps of ``step`` (default a
  third of the mean edge length). Smoother lines, ~3× more points.

Lines stop at boundary edges (``"boundary"``), on entering a face whose field is undefined (its
code: ``"umbilic"``, ``"parabolic"``, ``"elliptic"``, ``"no-torsal"``, ``"invalid"``), at field
singularities (``"singularity"``: the direction turns by more than ``singularity_angle`` between
neighbouring faces, or points back through the entry edge twice), when closing a loop (``"loop"``),
at the length / step caps (``"length"``, ``"steps"``) and, with a ``separation``, when they come
closer than it to another line (``"separation"``).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from congviz.core.atomic import atomic_write_npz
from congviz.core.curvature import face_curvatures, without_roundoff
from congviz.core.focal import ELLIPTIC, HYPERBOLIC, torsal_parameters
from congviz.core.linalg import is_cancelled
from congviz.core.mesh import TriMesh

_EPS = 1e-300

class Stop(IntEnum):
    """Stop codes of faces (``OK``: the field is defined there) and of line ends; their names
    (:data:`STOP_REASONS`, lower case with ``-``) are what the traced polylines record.

    ``PARABOLIC``/``ELLIPTIC`` are where the asymptotic fields end (K ≈ 0 / K > 0): stop reasons,
    not line kinds; the kinds of congruence lines are :class:`congviz.core.focal.LineKind`.
    """

    OK = 0
    BOUNDARY = 1
    UMBILIC = 2
    PARABOLIC = 3
    ELLIPTIC = 4
    NO_TORSAL = 5
    INVALID = 6
    SINGULARITY = 7
    LOOP = 8
    LENGTH = 9
    STEPS = 10
    SEPARATION = 11
    SEED = 12

    @property
    def reason(self) -> str:
        return self.name.lower().replace("_", "-")


#: Names of the stop codes (index = :class:`Stop` value).
STOP_REASONS = tuple(c.reason for c in Stop)
#: Stop reason name → code (what ``.vtp`` files store as ``stop_start`` / ``stop_end``).
STOP_CODES = {c.reason: int(c) for c in Stop}
OK, BOUNDARY, UMBILIC, NO_TORSAL, INVALID = Stop.OK, Stop.BOUNDARY, Stop.UMBILIC, Stop.NO_TORSAL, Stop.INVALID
SINGULARITY, LOOP, LENGTH, STEPS, SEPARATION = Stop.SINGULARITY, Stop.LOOP, Stop.LENGTH, Stop.STEPS, Stop.SEPARATION


# ============================================================================ line fields
@dataclass(frozen=True)
class LineField:
    """A sign-free per-face direction field.

    ``directions`` is ``F×3`` (unit vectors; NaN where undefined), ``stop`` the ``F`` stop codes
    (indices into :data:`STOP_REASONS`, 0 where the field is defined), ``kind`` a label written to
    the traced polylines (``"principal-max"``, ``"asymptotic-1"``, ``"torsal-2"``, ...).
    """

    directions: np.ndarray
    stop: np.ndarray
    kind: str = "field"

    @property
    def valid(self) -> np.ndarray:
        return self.stop == OK

    @property
    def n_faces(self) -> int:
        return int(self.directions.shape[0])

    @classmethod
    def from_directions(cls, directions, valid=None, kind: str = "field") -> LineField:
        """A field from arbitrary ``F×3`` directions (normalised; zero/NaN rows become ``invalid``)."""
        d = np.asarray(directions, dtype=np.float64)
        n = np.linalg.norm(d, axis=1)
        ok = np.isfinite(n) & (n > 1e-14)
        if valid is not None:
            ok &= np.asarray(valid, dtype=bool)
        d = np.where(ok[:, None], d / np.where(ok, n, 1.0)[:, None], np.nan)
        stop = np.where(ok, OK, INVALID).astype(np.int8)
        return cls(d, stop, kind)

    def with_stop(self, mask, reason: str) -> LineField:
        """A copy where faces in ``mask`` (and still valid) get stop ``reason``."""
        stop = self.stop.copy()
        stop[np.asarray(mask, dtype=bool) & (stop == OK)] = STOP_CODES[reason]
        return LineField(self.directions, stop, self.kind)


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.maximum(n, _EPS)


def _lift_to_faces(d: np.ndarray, n_proj: np.ndarray, face_normals: np.ndarray) -> np.ndarray:
    """Lift directions of the projection plane (normal ``n_proj``) into the face planes along ``n_proj``.

    Version 2 projects onto the face plane itself, so this is the identity there; for version 1 the
    shape operator lives on the plane orthogonal to the barycenter line and a direction of that
    plane corresponds to the face direction that projects onto it.
    """
    dn = np.einsum("ij,ij->i", d, face_normals)
    nn = np.einsum("ij,ij->i", n_proj, face_normals)
    nn = np.where(np.abs(nn) > 1e-12, nn, 1.0)
    return _unit(d - (dn / nn)[:, None] * n_proj)


def _curv_stop(curv, umbilic_tol: float) -> np.ndarray:
    stop = np.zeros(curv.n_faces, dtype=np.int8)
    bad = ~(np.isfinite(curv.k1) & np.isfinite(curv.k2))
    scale = np.maximum(np.abs(curv.k1), np.abs(curv.k2))
    umb = ((curv.k1 - curv.k2) <= umbilic_tol * scale + _EPS) | np.asarray(curv.complex_eigen, dtype=bool)
    stop[umb] = UMBILIC
    stop[bad] = INVALID
    return stop


def principal_field(curv, which: str = "max", *, umbilic_tol: float = 1e-2, mesh: TriMesh | None = None) -> LineField:
    """Principal directions ``dir1`` (``which="max"``, for k1) or ``dir2`` (``"min"``) as a line field.

    Faces with ``(k1 − k2) <= umbilic_tol · max(|k1|, |k2|)`` (or complex eigenvalues) are
    ``"umbilic"``. With ``mesh`` the directions are lifted into the face planes (needed for
    version-1 curvatures, whose frame is the projection plane; a no-op for version 2).
    """
    if which not in ("max", "min"):
        raise ValueError("which must be 'max' or 'min'")
    d = np.array(curv.dir1 if which == "max" else curv.dir2, dtype=np.float64)
    if mesh is not None:
        d = _lift_to_faces(d, curv.normal, mesh.face_normals)
    stop = _curv_stop(curv, umbilic_tol)
    d[stop != OK] = np.nan
    return LineField(d, stop, f"principal-{which}")


def asymptotic_fields(
    curv, *, parabolic_tol: float = 1e-2, mesh: TriMesh | None = None
) -> tuple[LineField, LineField]:
    """The two asymptotic line fields: directions ``t`` with ``<Λt, t> = 0`` where ``K < 0``.

    ``<Λt, t>`` only sees the symmetric part ``S`` of Λ; with ``s1 >= s2`` its eigenvalues and
    ``u1``, ``u2 = n × u1`` its unit eigenvectors (``u1 = dir1``, ``s_i = k_i`` when Λ is symmetric),
    ``t = cos θ u1 ± sin θ u2`` with ``s1 cos²θ + s2 sin²θ = 0``. Family 1 takes ``+θ``, family 2
    ``−θ``; with a consistently oriented mesh the families are consistent across faces.
    Faces with ``|K| <= parabolic_tol · max(k1², k2²)`` are ``"parabolic"``, faces with ``K > 0``
    ``"elliptic"``.
    """
    L = np.asarray(curv.shape_operator, dtype=np.float64)
    T = np.asarray(curv.frame, dtype=np.float64)  # F×2×3
    S = 0.5 * (L + np.swapaxes(L, 1, 2))
    p, q, s = S[:, 0, 0], S[:, 0, 1], S[:, 1, 1]
    half_tr = 0.5 * (p + s)
    root = np.sqrt(np.maximum(0.25 * (p - s) ** 2 + q * q, 0.0))
    s1, s2 = half_tr + root, half_tr - root
    phi = 0.5 * np.arctan2(2.0 * q, p - s)  # angle of u1 in the frame
    ratio = np.where(s2 < 0, -s1 / np.where(s2 < 0, s2, -1.0), np.nan)
    theta = np.arctan(np.sqrt(np.maximum(ratio, 0.0)))
    K = np.asarray(curv.K, dtype=np.float64)
    kmax2 = np.maximum(np.asarray(curv.k1) ** 2, np.asarray(curv.k2) ** 2)
    stop = np.zeros(len(K), dtype=np.int8)
    stop[K > 0] = Stop.ELLIPTIC
    stop[np.abs(K) <= parabolic_tol * kmax2 + _EPS] = Stop.PARABOLIC
    stop[(s1 * s2 >= 0) & (stop == OK)] = Stop.PARABOLIC
    stop[~np.isfinite(K) | ~np.isfinite(theta) & (stop == OK)] = INVALID
    out = []
    for sign, label in ((1.0, "asymptotic-1"), (-1.0, "asymptotic-2")):
        ang = phi + sign * theta
        d2 = np.stack([np.cos(ang), np.sin(ang)], axis=1)
        d = np.einsum("fk,fkj->fj", d2, T)
        if mesh is not None:
            d = _lift_to_faces(d, curv.normal, mesh.face_normals)
        d[stop != OK] = np.nan
        out.append(LineField(d, stop.copy(), label))
    return out[0], out[1]


def torsal_fields(
    mesh: TriMesh, normals, curv=None, *, umbilic_tol: float = 1e-2
) -> tuple[LineField, LineField]:
    """The two torsal directions of the face congruence through the barycenter line (Eq. 1).

    The directions and their classification are :func:`congviz.core.focal.torsal_parameters` at
    ``(u, v) = (1/3, 1/3)`` (the coefficients ``A, B, C`` of Eq. 1 live there, once): the face
    direction of a root ``(u_t, v_t)`` is ``u_t a_u + v_t a_v``. For a normal congruence these are
    the principal directions; family 1 is the one closer to ``dir1`` of ``curv`` (version-2 face
    curvatures, computed if not given). Stops follow the one rule of
    :func:`congviz.core.focal.quadratic_kind` with the double-root tolerance ``umbilic_tol²``:
    :data:`~congviz.core.focal.ELLIPTIC` faces (no real torsal directions) are ``"no-torsal"``;
    :data:`~congviz.core.focal.PARABOLIC` and :data:`~congviz.core.focal.DEGENERATE` ones (the two
    directions coincide within ``umbilic_tol``, or every direction is torsal) are ``"umbilic"``.
    """
    e = np.asarray(normals, dtype=np.float64)
    if curv is None:
        curv = face_curvatures(mesh.vertices, mesh.faces, e, version=2)
    third = np.full(mesh.n_faces, 1.0 / 3.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        kind, uv = torsal_parameters(mesh.face_corners, e[mesh.faces], third, third, double_tol=umbilic_tol**2)
    c = mesh.face_corners
    au, av = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]
    d1 = _unit(uv[:, 0, :1] * au + uv[:, 0, 1:] * av)
    d2 = _unit(uv[:, 1, :1] * au + uv[:, 1, 1:] * av)
    ref = np.asarray(curv.dir1, dtype=np.float64)
    swap = np.abs(np.einsum("ij,ij->i", d2, ref)) > np.abs(np.einsum("ij,ij->i", d1, ref))
    d1, d2 = np.where(swap[:, None], d2, d1), np.where(swap[:, None], d1, d2)
    kind = np.asarray(kind)
    stop = np.full(mesh.n_faces, UMBILIC, dtype=np.int8)
    stop[kind == HYPERBOLIC] = OK
    stop[kind == ELLIPTIC] = NO_TORSAL
    stop[~np.isfinite(e[mesh.faces]).all(axis=(1, 2)) | (mesh.face_areas <= 0)] = INVALID
    stop[(stop == OK) & ~(np.isfinite(d1).all(axis=1) & np.isfinite(d2).all(axis=1))] = INVALID
    out = []
    for d, label in ((d1, "torsal-1"), (d2, "torsal-2")):
        d = d.copy()
        d[stop != OK] = np.nan
        out.append(LineField(d, stop.copy(), label))
    return out[0], out[1]


# ============================================================================ seeds
@dataclass(frozen=True)
class Seeds:
    """Seed points: face index, barycentric coordinates (``n×3``) and positions (``n×3``)."""

    faces: np.ndarray
    bary: np.ndarray
    points: np.ndarray

    def __len__(self) -> int:
        return int(self.faces.shape[0])

    def subset(self, idx) -> Seeds:
        return Seeds(self.faces[idx], self.bary[idx], self.points[idx])


def barycentric(mesh: TriMesh, faces, points) -> np.ndarray:
    """Barycentric coordinates of ``points`` projected onto the planes of ``faces``."""
    faces = np.asarray(faces, dtype=np.int64)
    return _bary_coords(mesh.face_corners[faces], np.asarray(points, dtype=np.float64).reshape(-1, 3))


def _bary_coords(c: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points ``p`` (``n×3``) projected onto the triangles ``c`` (``n×3×3``)."""
    v0, v1, v2 = c[:, 1] - c[:, 0], c[:, 2] - c[:, 0], p - c[:, 0]
    d00 = np.einsum("ij,ij->i", v0, v0)
    d01 = np.einsum("ij,ij->i", v0, v1)
    d11 = np.einsum("ij,ij->i", v1, v1)
    d20 = np.einsum("ij,ij->i", v2, v0)
    d21 = np.einsum("ij,ij->i", v2, v1)
    den = d00 * d11 - d01 * d01
    den = np.where(np.abs(den) > _EPS, den, 1.0)
    l1 = (d11 * d20 - d01 * d21) / den
    l2 = (d00 * d21 - d01 * d20) / den
    return np.stack([1.0 - l1 - l2, l1, l2], axis=1)


def seeds_from(mesh: TriMesh, faces, points=None, bary=None) -> Seeds:
    """Seeds from face indices and points (projected into the faces) or barycentric coordinates.

    Without ``points``/``bary`` the face barycenters are used.
    """
    faces = np.atleast_1d(np.asarray(faces, dtype=np.int64))
    if bary is None:
        if points is None:
            bary = np.full((len(faces), 3), 1.0 / 3.0)
        else:
            bary = barycentric(mesh, faces, points)
    bary = np.clip(np.asarray(bary, dtype=np.float64).reshape(-1, 3), 0.0, None)
    bary = bary / np.maximum(bary.sum(axis=1, keepdims=True), _EPS)
    pts = np.einsum("nk,nkj->nj", bary, mesh.face_corners[faces])
    return Seeds(faces, bary, pts)


def seed_from_point(mesh: TriMesh, face: int, point=None) -> Seeds:
    """A single seed from a picked point (face index and the picked 3D point, clamped into the face)."""
    return seeds_from(mesh, [int(face)], None if point is None else np.asarray(point, float).reshape(1, 3))


def even_seeds(mesh: TriMesh, spacing: float, *, rng=0) -> Seeds:
    """Face barycenters with Poisson-disk spacing (no two seeds closer than ``spacing``).

    Greedy dart throwing over the barycenters in a random order (``rng`` seed), with a
    :class:`scipy.spatial.cKDTree` for the neighbourhood queries.
    """
    if spacing <= 0:
        raise ValueError("spacing must be positive")
    bc = np.asarray(mesh.face_barycenters)
    order = np.random.default_rng(rng).permutation(mesh.n_faces)
    tree = cKDTree(bc)
    blocked = np.zeros(mesh.n_faces, dtype=bool)
    chosen = []
    for fi in order:
        if blocked[fi]:
            continue
        chosen.append(fi)
        blocked[tree.query_ball_point(bc[fi], spacing)] = True
    return seeds_from(mesh, np.asarray(chosen, dtype=np.int64))


# ============================================================================ polylines
@dataclass
class Polylines:
    """Traced lines on a mesh.

    ``points`` ``N×3``; ``faces`` ``N`` (a face containing the point: the one the segment ending
    there runs in, the seed's face for the first point); ``bary`` ``N×3`` barycentric coordinates
    of the point in that face; ``offsets`` ``L+1`` (line ``i`` is ``points[offsets[i]:offsets[i+1]]``);
    per line: ``kind``, ``stop_start`` / ``stop_end`` (why the line ends at its first / last point,
    names from :data:`STOP_REASONS`) and ``seed`` (index of the seed point inside the line).
    ``info`` holds run metadata (method, spacing, skipped seeds, timing), saved as JSON.
    """

    points: np.ndarray
    faces: np.ndarray
    bary: np.ndarray
    offsets: np.ndarray
    kind: np.ndarray
    stop_start: np.ndarray
    stop_end: np.ndarray
    seed: np.ndarray
    info: dict = field(default_factory=dict)

    @classmethod
    def empty(cls) -> Polylines:
        z = np.zeros(0, dtype=str)
        return cls(np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(1, np.int64), z, z, z,
                   np.zeros(0, np.int64))

    @property
    def n_lines(self) -> int:
        return int(len(self.offsets) - 1)

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def counts(self) -> np.ndarray:
        return np.diff(self.offsets)

    @property
    def stop_reasons(self) -> np.ndarray:
        """``L×2`` stop reasons (start, end)."""
        return np.stack([self.stop_start, self.stop_end], axis=1) if self.n_lines else np.zeros((0, 2), str)

    @property
    def line_index(self) -> np.ndarray:
        """Line of every point (``N``)."""
        return np.repeat(np.arange(self.n_lines), self.counts)

    def line(self, i: int) -> np.ndarray:
        return self.points[self.offsets[i] : self.offsets[i + 1]]

    def lines(self):
        return [self.line(i) for i in range(self.n_lines)]

    def segments(self) -> np.ndarray:
        """``S×2`` point index pairs of consecutive points on the same line."""
        idx = np.arange(self.n_points - 1)
        same = self.line_index[:-1] == self.line_index[1:] if self.n_points > 1 else np.zeros(0, bool)
        i = idx[same]
        return np.stack([i, i + 1], axis=1)

    def lengths(self) -> np.ndarray:
        seg = self.segments()
        sl = np.linalg.norm(self.points[seg[:, 1]] - self.points[seg[:, 0]], axis=1)
        return np.bincount(self.line_index[seg[:, 0]], weights=sl, minlength=self.n_lines)

    def stop_counts(self) -> dict[str, int]:
        """How many line ends stopped for each reason."""
        names, cnt = np.unique(np.r_[self.stop_start, self.stop_end], return_counts=True)
        return {str(n): int(c) for n, c in zip(names, cnt, strict=True)}

    def select(self, mask) -> Polylines:
        """The lines where ``mask`` (``L`` bool or indices) holds."""
        keep = np.zeros(self.n_lines, dtype=bool)
        keep[mask] = True
        pmask = np.repeat(keep, self.counts)
        off = np.r_[0, np.cumsum(self.counts[keep])].astype(np.int64)
        return Polylines(self.points[pmask], self.faces[pmask], self.bary[pmask], off, self.kind[keep],
                         self.stop_start[keep], self.stop_end[keep], self.seed[keep], dict(self.info))

    def nonempty(self, min_points: int = 2) -> Polylines:
        """The lines with at least ``min_points`` points."""
        return self.select(self.counts >= min_points)

    def with_points(self, points) -> Polylines:
        """The same lines with other point positions (e.g. mapped to mesh ``B``)."""
        return Polylines(np.asarray(points, float), self.faces, self.bary, self.offsets, self.kind,
                         self.stop_start, self.stop_end, self.seed, dict(self.info))

    @staticmethod
    def concatenate(parts) -> Polylines:
        parts = [p for p in parts if p is not None]
        if not parts:
            return Polylines.empty()
        off = [np.zeros(1, np.int64)]
        base = 0
        for p in parts:
            off.append(p.offsets[1:] + base)
            base += p.n_points
        info = {}
        for p in parts:
            info.update(p.info)
        return Polylines(
            np.concatenate([p.points for p in parts]).reshape(-1, 3),
            np.concatenate([p.faces for p in parts]).astype(np.int64),
            np.concatenate([p.bary for p in parts]).reshape(-1, 3),
            np.concatenate(off).astype(np.int64),
            np.concatenate([p.kind for p in parts]).astype(str),
            np.concatenate([p.stop_start for p in parts]).astype(str),
            np.concatenate([p.stop_end for p in parts]).astype(str),
            np.concatenate([p.seed for p in parts]).astype(np.int64),
            info,
        )

    # ------------------------------------------------------------------ files
    def arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        return {
            prefix + "points": self.points,
            prefix + "faces": self.faces,
            prefix + "bary": self.bary,
            prefix + "offsets": self.offsets,
            prefix + "kind": self.kind.astype(str),
            prefix + "stop_start": self.stop_start.astype(str),
            prefix + "stop_end": self.stop_end.astype(str),
            prefix + "seed": self.seed,
            prefix + "info": np.asarray(json.dumps(self.info, default=str)),
        }

    @classmethod
    def from_arrays(cls, d, prefix: str = "") -> Polylines:
        info = json.loads(str(d[prefix + "info"])) if prefix + "info" in d else {}
        return cls(
            np.asarray(d[prefix + "points"], float).reshape(-1, 3),
            np.asarray(d[prefix + "faces"], np.int64),
            np.asarray(d[prefix + "bary"], float).reshape(-1, 3),
            np.asarray(d[prefix + "offsets"], np.int64),
            np.asarray(d[prefix + "kind"]).astype(str),
            np.asarray(d[prefix + "stop_start"]).astype(str),
            np.asarray(d[prefix + "stop_end"]).astype(str),
            np.asarray(d[prefix + "seed"], np.int64),
            info,
        )

    def to_npz(self, path) -> Path:
        """Save as ``.npz`` (keys ``points, faces, bary, offsets, kind, stop_start, stop_end, seed, info``)."""
        return atomic_write_npz(path, self.arrays())

    @classmethod
    def from_npz(cls, path) -> Polylines:
        with np.load(path, allow_pickle=False) as d:
            return cls.from_arrays(d)


# ============================================================================ tracer
class _Geometry:
    """Per-face arrays the tracer needs (computed once per mesh)."""

    def __init__(self, mesh: TriMesh):
        c = mesh.face_corners
        n = np.asarray(mesh.face_normals)
        area2 = np.linalg.norm(mesh.face_cross, axis=1)
        inv = np.where(area2 > 0, 1.0 / np.where(area2 > 0, area2, 1.0), 0.0)
        # ∇λ_i = n × (a_{i+2} − a_{i+1}) / (2 area); δλ = G d
        G = np.stack([np.cross(n, c[:, (i + 2) % 3] - c[:, (i + 1) % 3]) for i in range(3)], axis=1)
        self.G = G * inv[:, None, None]
        self.corners = c
        self.normals = n
        self.faces = mesh.faces
        self.adj = mesh.face_adjacency
        self.degenerate = area2 <= 0


def _vertex_field(mesh: TriMesh, fld: LineField, dirs: np.ndarray):
    """Vertex directions (structure-tensor average with sign alignment) and their coherence."""
    w = np.where(fld.valid, mesh.face_areas, 0.0)
    d = np.where(fld.valid[:, None], dirs, 0.0)
    T = w[:, None, None] * d[:, :, None] * d[:, None, :]
    Tv = np.zeros((mesh.n_vertices, 3, 3))
    for c in range(3):
        np.add.at(Tv, mesh.faces[:, c], T)
    evals, evecs = np.linalg.eigh(Tv)
    vd = evecs[:, :, 2]
    l1, l2 = evals[:, 2], evals[:, 1]
    coh = np.where(l1 > 0, (l1 - l2) / np.maximum(l1 + l2, _EPS), 0.0)
    return vd, coh


def _face_dirs(geom: _Geometry, fld: LineField) -> np.ndarray:
    d = np.asarray(fld.directions, dtype=np.float64)
    n = geom.normals
    d = d - np.einsum("ij,ij->i", d, n)[:, None] * n
    return _unit(np.nan_to_num(d))


def _trace_tracks(geom, dirs, stop, fstart, bstart, sign, opts, tree, vfield):
    """Advance all half-lines (tracks) together. Returns per-track point lists and stop codes.

    ``fstart``/``bstart``: seed face and barycentric coordinates per track, ``sign`` ±1.
    """
    K = len(fstart)
    f = fstart.copy()
    lam = bstart.copy()
    entry = np.full(K, -1, dtype=np.int64)
    dprev = np.zeros((K, 3))
    length = np.zeros(K)
    steps = np.zeros(K, dtype=np.int64)
    seedp = np.einsum("nk,nkj->nj", lam, geom.corners[f])
    code = np.zeros(K, dtype=np.int8)
    active = np.arange(K)
    rec_track, rec_face, rec_bary = [np.arange(K)], [f.copy()], [lam.copy()]
    cos_sing = np.cos(np.radians(opts["singularity_angle"]))
    h = opts["step"]
    rows = np.arange(K)
    while active.size:
        a = active
        fa, la = f[a], lam[a]
        G = geom.G[fa]
        nrm = geom.normals[fa]
        first = steps[a] == 0
        dp = dprev[a] - np.einsum("ij,ij->i", dprev[a], nrm)[:, None] * nrm
        dp = _unit(dp)
        if vfield is None:
            d = dirs[fa].copy()
        else:
            d = _interp_dir(geom, vfield, fa, la, np.where(first[:, None], sign[a, None] * dirs[fa], dp), nrm)
        ref = np.where(first[:, None], sign[a, None] * dirs[fa], dp)
        s = np.einsum("ij,ij->i", d, ref)
        d = np.where((s < 0)[:, None], -d, d)
        c = np.abs(s)
        bad = ~first & (c < cos_sing)
        if vfield is not None:
            bad |= ~np.isfinite(d).all(axis=1) | (np.linalg.norm(d, axis=1) < 0.5)
            # midpoint (RK2) direction inside the face
            lm = la + 0.5 * h * np.einsum("nij,nj->ni", G, d)
            d2 = _interp_dir(geom, vfield, fa, lm, d, nrm)
            ok2 = np.isfinite(d2).all(axis=1) & (np.linalg.norm(d2, axis=1) > 0.5)
            d = np.where(ok2[:, None], d2, d)
        dl = np.einsum("nij,nj->ni", G, d)
        ea = entry[a]
        has_entry = ea >= 0
        back = np.zeros(len(a), dtype=bool)
        back[has_entry] = dl[has_entry, ea[has_entry]] < 0
        if back.any():
            # the face's direction points back through the entry edge: keep going straight
            d[back] = dp[back]
            dl[back] = np.einsum("nij,nj->ni", G[back], dp[back])
            still = np.zeros(len(a), dtype=bool)
            still[back] = dl[back, ea[back]] <= 0
            bad |= still & ~first
        tcand = np.where(dl < 0, -la / np.where(dl < 0, dl, -1.0), np.inf)
        tcand[has_entry, ea[has_entry]] = np.inf
        tcand = np.maximum(tcand, 0.0)
        iexit = np.argmin(tcand, axis=1)
        t = tcand[np.arange(len(a)), iexit]
        bad |= ~np.isfinite(t) & (h == np.inf)
        inside = t > h  # sub-step ends inside the face (vertex method)
        t = np.where(inside, h, t)
        t = np.where(np.isfinite(t), t, 0.0)
        lnew = la + t[:, None] * dl
        cross = ~inside & ~bad
        lnew[cross, iexit[cross]] = 0.0
        lnew = np.clip(lnew, 0.0, None)
        lnew /= np.maximum(lnew.sum(axis=1, keepdims=True), _EPS)
        code_a = np.where(bad, SINGULARITY, 0).astype(np.int8)
        mv = ~bad
        # record the new point (in the face traversed)
        rec_track.append(a[mv])
        rec_face.append(fa[mv])
        rec_bary.append(lnew[mv])
        length[a] += np.where(mv, t, 0.0)
        steps[a] += 1
        lam[a] = np.where(mv[:, None], lnew, la)
        dprev[a] = np.where(mv[:, None], d, dprev[a])
        entry[a] = np.where(mv & inside, -1, entry[a])
        # crossing into the neighbour
        ci = np.flatnonzero(cross)
        if ci.size:
            tr = a[ci]
            ie = iexit[ci]
            fc = fa[ci]
            nb = geom.adj[fc, (ie + 1) % 3]
            is_b = nb < 0
            code_a[ci[is_b]] = BOUNDARY
            go = ~is_b
            nbg = nb[go]
            nst = stop[nbg]
            code_a[ci[go][nst != OK]] = nst[nst != OK]
            cont = np.flatnonzero(go)[nst == OK]
            if cont.size:
                c2 = ci[cont]
                fc2, ie2, nb2 = fc[cont], ie[cont], nb[cont]
                va = geom.faces[fc2, (ie2 + 1) % 3]
                vb = geom.faces[fc2, (ie2 + 2) % 3]
                lam_a = lnew[c2, (ie2 + 1) % 3]
                lam_b = lnew[c2, (ie2 + 2) % 3]
                fn = geom.faces[nb2]
                ma, mb = fn == va[:, None], fn == vb[:, None]
                lb = ma * lam_a[:, None] + mb * lam_b[:, None]
                tr2 = tr[cont]
                f[tr2] = nb2
                lam[tr2] = lb
                entry[tr2] = np.argmin(ma | mb, axis=1)
        # loops, caps, separation
        pa = np.einsum("nk,nkj->nj", lam[a], geom.corners[f[a]])
        live = code_a == 0
        loop = live & (length[a] > opts["min_loop"]) & (
            (f[a] == fstart[a]) | (np.linalg.norm(pa - seedp[a], axis=1) < opts["loop_tol"])
        )
        if loop.any():
            li = a[loop]
            # close the loop exactly with a segment to the seed inside the seed face
            close = f[li] == fstart[li]
            rec_track.append(li[close])
            rec_face.append(fstart[li[close]])
            rec_bary.append(bstart[li[close]])
            code_a[loop] = LOOP
        code_a[(code_a == 0) & (length[a] >= opts["max_length"])] = LENGTH
        code_a[(code_a == 0) & (steps[a] >= opts["max_steps"])] = STEPS
        if tree is not None:
            chk = np.flatnonzero(code_a == 0)
            if chk.size:
                dist, _ = tree.query(pa[chk], distance_upper_bound=opts["separation"])
                code_a[chk[np.isfinite(dist)]] = SEPARATION
        done = code_a != 0
        code[a[done]] = code_a[done]
        active = a[~done]
    tr = np.concatenate(rec_track)
    order = np.argsort(tr, kind="stable")
    tr = tr[order]
    fcs = np.concatenate(rec_face)[order]
    bry = np.concatenate(rec_bary)[order]
    starts = np.searchsorted(tr, rows)
    ends = np.searchsorted(tr, rows, side="right")
    return fcs, bry, starts, ends, code


def _interp_dir(geom, vfield, fa, la, ref, nrm):
    vd, coh = vfield
    vv = vd[geom.faces[fa]]  # n×3×3
    s = np.sign(np.einsum("nkj,nj->nk", vv, ref))
    s[s == 0] = 1.0
    w = la * coh[geom.faces[fa]] * s
    d = np.einsum("nk,nkj->nj", w, vv)
    d = d - np.einsum("ij,ij->i", d, nrm)[:, None] * nrm
    wsum = np.maximum(np.einsum("nk->n", np.abs(la * coh[geom.faces[fa]])), 1e-12)
    mag = np.linalg.norm(d, axis=1)
    out = d / np.maximum(mag, _EPS)[:, None]
    # magnitude relative to the total weight: small where the vertex directions cancel
    return out * np.where(mag / wsum > 0.5, 1.0, 0.25)[:, None]


def _default_opts(mesh: TriMesh, method, max_length, max_steps, singularity_angle, loop_tol, step, separation):
    h = mesh.mean_edge_length
    if method not in ("face", "vertex"):
        raise ValueError("method must be 'face' or 'vertex'")
    return {
        "max_length": float(max_length) if max_length is not None else 5.0 * mesh.bounding_box_diagonal,
        "max_steps": int(max_steps) if max_steps is not None else 4 * mesh.n_faces + 10,
        "singularity_angle": float(singularity_angle),
        "loop_tol": float(loop_tol) if loop_tol is not None else 0.5 * h,
        "min_loop": 4.0 * h,
        "step": (float(step) if step is not None else h / 3.0) if method == "vertex" else np.inf,
        "separation": None if separation is None else float(separation),
    }


def _bary_in(corners: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Barycentric coordinates of points lying on the triangles ``corners`` (``n×3×3``), clipped."""
    b = np.clip(_bary_coords(corners, points), 0.0, None)
    return b / np.maximum(b.sum(axis=1, keepdims=True), _EPS)


def _refaced(geom, faces_old, bary_old, faces_new):
    """Express points given in ``faces_old`` in ``faces_new`` (a face containing them)."""
    pts = np.einsum("nk,nkj->nj", bary_old, geom.corners[faces_old])
    b = bary_old.copy()
    ch = faces_new != faces_old
    if ch.any():
        b[ch] = _bary_in(geom.corners[faces_new[ch]], pts[ch])
    return b


def _assemble(geom, fcs, bry, starts, ends, code, nseeds, kind, keep_single=True):
    """Join the backward (track 2i+1) and forward (track 2i) halves of every seed into lines.

    Point faces follow the :class:`Polylines` convention: segment ``(i, i+1)`` runs in
    ``faces[i+1]`` and ``faces[0] = faces[1]``. Track points carry the face of the segment
    reaching them, so a reversed (backward) half shifts its faces by one.
    """

    def reverse(f, b):
        f, b = f[::-1], b[::-1]
        if len(f) < 2:
            return f, b
        fn = np.r_[f[0], f[:-1]]
        return fn, _refaced(geom, f, b, fn)

    faces_l, bary_l, cnt, seed_idx, s_start, s_end = [], [], [], [], [], []
    for i in range(nseeds):
        fw, bw = 2 * i, 2 * i + 1
        cf, cb = STOP_REASONS[code[fw]], STOP_REASONS[code[bw]]
        ffw, bfw = fcs[starts[fw] : ends[fw]], bry[starts[fw] : ends[fw]]
        fbw, bbw = fcs[starts[bw] : ends[bw]], bry[starts[bw] : ends[bw]]
        if cf == "loop" or cb == "loop":
            # a closed loop: one half is the whole line
            if cf == "loop":
                fi, bi, sidx = ffw, bfw, 0
            else:
                fi, bi = reverse(fbw, bbw)
                sidx = len(fi) - 1
            ss = se = "loop"
        else:
            rf, rb = reverse(fbw, bbw)
            fi = np.r_[rf, ffw[1:]]
            bi = np.concatenate([rb.reshape(-1, 3), bfw[1:].reshape(-1, 3)])
            if len(rf) == 1 and len(ffw) > 1:
                fi[0] = ffw[1]
            sidx = len(rf) - 1
            ss, se = cb, cf
        if len(fi) < 2 and not keep_single:
            continue
        faces_l.append(fi)
        bary_l.append(bi.reshape(-1, 3))
        cnt.append(len(fi))
        seed_idx.append(sidx)
        s_start.append(ss)
        s_end.append(se)
    if not cnt:
        return Polylines.empty()
    fcat = np.concatenate(faces_l).astype(np.int64)
    bcat = np.concatenate(bary_l)
    pts = np.einsum("nk,nkj->nj", bcat, geom.corners[fcat])
    off = np.r_[0, np.cumsum(cnt)].astype(np.int64)
    n_lines = len(cnt)
    return Polylines(pts, fcat, bcat, off, np.full(n_lines, kind, dtype="<U32"), np.asarray(s_start, "<U16"),
                     np.asarray(s_end, "<U16"), np.asarray(seed_idx, np.int64))


def _seed_codes(stop, seeds: Seeds) -> np.ndarray:
    return stop[seeds.faces]


def trace_lines(
    mesh: TriMesh,
    fld: LineField,
    seeds: Seeds,
    *,
    method: str = "face",
    max_length: float | None = None,
    max_steps: int | None = None,
    singularity_angle: float = 60.0,
    loop_tol: float | None = None,
    step: float | None = None,
    separation: float | None = None,
    seed_separation: float | None = None,
    batch_size: int = 32,
    kind: str | None = None,
    cancel=None,
) -> Polylines:
    """Trace the line field ``fld`` both ways from every seed; see the module docstring.

    ``method="face"`` (default, the app's choice) or ``"vertex"`` (smooth variant). ``max_length``
    defaults to 5× the bounding-box diagonal, ``loop_tol`` (a line stops as ``"loop"`` when it
    re-enters its seed face or passes closer than this to the seed) to half the mean edge length.

    Without ``separation`` all seeds are traced at once and a seed in a face without field gives a
    one-point line whose stop reason is that face's code (e.g. ``"umbilic"``). With a
    ``separation`` (Jobard-Lefer), seeds are taken in order in batches of ``batch_size``: a seed
    closer than ``seed_separation`` (default ``2 × separation``) to an accepted line, or in a face
    without field, is skipped (counted in ``info["skipped_seeds"]``); lines stop (``"separation"``)
    closer than ``separation`` to lines of earlier batches and are trimmed against earlier lines of
    their own batch in seed order. ``cancel`` is checked before every batch; when it is set the
    lines of the batches traced so far are returned (``info["cancelled"]`` True).
    """
    t0 = time.perf_counter()
    geom = _Geometry(mesh)
    dirs = _face_dirs(geom, fld)
    stop = fld.stop.astype(np.int8).copy()
    stop[geom.degenerate & (stop == OK)] = INVALID
    stop[~np.isfinite(fld.directions).all(axis=1) & (stop == OK)] = INVALID
    opts = _default_opts(mesh, method, max_length, max_steps, singularity_angle, loop_tol, step, separation)
    vfield = _vertex_field(mesh, LineField(dirs, stop, fld.kind), dirs) if method == "vertex" else None
    kind = kind or fld.kind
    info = {"method": method, "kind": kind, "n_seeds": len(seeds)}
    if separation is None:
        out = _trace_batch(geom, dirs, stop, seeds, opts, None, vfield, kind)
        info["time_s"] = time.perf_counter() - t0
        out.info = info
        return out
    seed_sep = 2.0 * separation if seed_separation is None else float(seed_separation)
    codes = _seed_codes(stop, seeds)
    skipped: dict[str, int] = {}
    for cd in codes[codes != OK]:
        skipped[STOP_REASONS[cd]] = skipped.get(STOP_REASONS[cd], 0) + 1
    cand = np.flatnonzero(codes == OK)
    parts: list[Polylines] = []
    committed: list[np.ndarray] = []
    tree = None
    pos = 0
    n_close = 0
    while pos < len(cand):
        if is_cancelled(cancel):
            info["cancelled"] = True
            break
        batch: list[int] = []
        while pos < len(cand) and len(batch) < batch_size:
            chunk = cand[pos : pos + 4 * batch_size]
            pts = seeds.points[chunk]
            near = np.zeros(len(chunk), dtype=bool)
            if tree is not None:
                dist, _ = tree.query(pts, distance_upper_bound=seed_sep)
                near = np.isfinite(dist)
            used = 0
            for ci, p, nr in zip(chunk, pts, near, strict=True):
                if len(batch) >= batch_size:
                    break
                used += 1
                if nr or (batch and np.min(np.linalg.norm(seeds.points[batch] - p, axis=1)) < seed_sep):
                    n_close += 1
                    continue
                batch.append(int(ci))
            pos += used
        if not batch:
            break
        part = _trace_batch(geom, dirs, stop, seeds.subset(np.asarray(batch)), opts, tree, vfield, kind)
        part = _trim_batch(geom, part, separation)
        if part.n_lines:
            parts.append(part)
            committed.append(part.points)
            tree = cKDTree(np.concatenate(committed))
    skipped["close"] = n_close
    out = Polylines.concatenate(parts)
    info.update({"separation": separation, "seed_separation": seed_sep, "skipped_seeds": skipped,
                 "time_s": time.perf_counter() - t0})
    out.info = info
    return out


def _trace_batch(geom, dirs, stop, seeds: Seeds, opts, tree, vfield, kind) -> Polylines:
    n = len(seeds)
    if n == 0:
        return Polylines.empty()
    fstart = np.repeat(seeds.faces, 2)
    bstart = np.repeat(seeds.bary, 2, axis=0)
    sign = np.tile([1.0, -1.0], n)
    seed_code = stop[fstart]
    run = seed_code == OK
    K = len(fstart)
    fcs, bry, starts, ends, code = _trace_tracks(
        geom, dirs, stop, fstart[run], bstart[run], sign[run], opts, tree, vfield
    )
    # tracks whose seed face has no field: just the seed point, stop = the face code
    full_f, full_b, full_s, full_e = [], [], np.zeros(K, np.int64), np.zeros(K, np.int64)
    full_code = seed_code.astype(np.int8).copy()
    ridx = np.flatnonzero(run)
    full_code[ridx] = code
    base = 0
    pieces_f, pieces_b = [], []
    j = 0
    for k in range(K):
        if run[k]:
            sl = slice(starts[j], ends[j])
            pieces_f.append(fcs[sl])
            pieces_b.append(bry[sl])
            j += 1
        else:
            pieces_f.append(fstart[k : k + 1])
            pieces_b.append(bstart[k : k + 1])
        full_s[k] = base
        base += len(pieces_f[-1])
        full_e[k] = base
    full_f = np.concatenate(pieces_f)
    full_b = np.concatenate(pieces_b)
    return _assemble(geom, full_f, full_b, full_s, full_e, full_code, n, kind)


def _trim_batch(geom, part: Polylines, separation: float) -> Polylines:
    """Sequential Jobard-Lefer trimming inside one batch: line j stops before coming closer than
    ``separation`` to the kept part of lines i < j; a line whose seed is that close is dropped."""
    if part.n_lines <= 1 or part.n_points == 0:
        return part.nonempty()
    tree = cKDTree(part.points)
    pairs = tree.query_pairs(separation, output_type="ndarray")
    li = part.line_index
    if pairs.size == 0:
        return part.nonempty()
    p, q = np.r_[pairs[:, 0], pairs[:, 1]], np.r_[pairs[:, 1], pairs[:, 0]]
    other = li[p] != li[q]
    p, q = p[other], q[other]
    later = li[q] < li[p]
    p, q = p[later], q[later]
    order = np.argsort(li[p], kind="stable")
    p, q = p[order], q[order]
    bounds = np.searchsorted(li[p], np.arange(part.n_lines + 1))
    kept = np.zeros(part.n_points, dtype=bool)
    keep_line = np.ones(part.n_lines, dtype=bool)
    lo_new = part.offsets[:-1].copy()
    hi_new = part.offsets[1:].copy()
    ss, se = part.stop_start.copy(), part.stop_end.copy()
    seed = part.seed.copy()
    for j in range(part.n_lines):
        o0 = part.offsets[j]
        pj, qj = p[bounds[j] : bounds[j + 1]], q[bounds[j] : bounds[j + 1]]
        conflict = np.unique(pj[kept[qj]])
        s_glob = o0 + part.seed[j]
        if conflict.size:
            if np.any(conflict == s_glob):
                keep_line[j] = False
                continue
            before = conflict[conflict < s_glob]
            after = conflict[conflict > s_glob]
            if before.size:
                lo_new[j] = before.max() + 1
                ss[j] = "separation"
            if after.size:
                hi_new[j] = after.min()
                se[j] = "separation"
        kept[lo_new[j] : hi_new[j]] = True
        seed[j] = s_glob - lo_new[j]
    mask = np.zeros(part.n_points, dtype=bool)
    for j in np.flatnonzero(keep_line):
        mask[lo_new[j] : hi_new[j]] = True
    cnt = (hi_new - lo_new)[keep_line]
    off = np.r_[0, np.cumsum(cnt)].astype(np.int64)
    out = Polylines(part.points[mask], part.faces[mask].copy(), part.bary[mask].copy(), off, part.kind[keep_line],
                    ss[keep_line], se[keep_line], seed[keep_line], dict(part.info))
    # a trimmed start: the first point takes the face of the first segment
    first = out.offsets[:-1][out.counts >= 2]
    fn = out.faces[first + 1]
    out.bary[first] = _refaced(geom, out.faces[first], out.bary[first], fn)
    out.faces[first] = fn
    out.points[first] = np.einsum("nk,nkj->nj", out.bary[first], geom.corners[fn])
    return out.nonempty()


def trace_even(mesh: TriMesh, fld: LineField, spacing: float, *, rng=0, **kwargs) -> Polylines:
    """Evenly spaced lines (Jobard-Lefer style) with a user ``spacing``.

    Candidate seeds are :func:`even_seeds` at ``spacing / 2``; a candidate is traced when farther
    than ``spacing`` from accepted lines, and lines stop at ``spacing / 2`` from other lines.
    """
    seeds = even_seeds(mesh, 0.5 * spacing, rng=rng)
    kwargs.setdefault("separation", 0.5 * spacing)
    kwargs.setdefault("seed_separation", spacing)
    out = trace_lines(mesh, fld, seeds, **kwargs)
    out.info["spacing"] = float(spacing)
    return out


# ============================================================================ torsal lines
@dataclass
class TorsalLines:
    """Corresponding polylines on ``A`` and on ``B = A + e`` and the developable strips between them.

    ``strip_vertices`` is ``[on_a.points; on_b.points]`` (``2N×3``), ``strip_faces`` ``T×3``
    triangles (two per segment: ``(p_k, p_k+1, q_k+1)``, ``(p_k, q_k+1, q_k)``), ``strip_line`` the
    line of every strip triangle.
    """

    on_a: Polylines
    on_b: Polylines
    strip_vertices: np.ndarray
    strip_faces: np.ndarray
    strip_line: np.ndarray

    def flatness(self) -> np.ndarray:
        """Per strip quad ``p_k p_k+1 q_k+1 q_k``: how far it is from planar.

        The sine of the angle between ``Δe = (q_k+1 − p_k+1) − (q_k − p_k)`` and the plane spanned
        by the segment ``p_k p_k+1`` and the line ``p_k q_k`` (0 for an exact torsal strip; 0 where
        ``Δe`` vanishes).
        """
        seg = self.on_a.segments()
        P, Q = self.on_a.points, self.on_b.points
        p0, p1, q0, q1 = P[seg[:, 0]], P[seg[:, 1]], Q[seg[:, 0]], Q[seg[:, 1]]
        n = np.cross(p1 - p0, q0 - p0)
        nn = np.linalg.norm(n, axis=1)
        de = (q1 - p1) - (q0 - p0)
        dn = np.linalg.norm(de, axis=1)
        s = np.abs(np.einsum("ij,ij->i", de, n)) / np.maximum(nn * dn, _EPS)
        return np.where((nn > 1e-14) & (dn > 1e-14), s, 0.0)

    def to_npz(self, path) -> Path:
        return atomic_write_npz(path, {**self.on_a.arrays(), **self.on_b.arrays("b_"),
                                       "strip_vertices": self.strip_vertices, "strip_faces": self.strip_faces,
                                       "strip_line": self.strip_line})

    @classmethod
    def from_npz(cls, path) -> TorsalLines:
        with np.load(path, allow_pickle=False) as d:
            return cls(Polylines.from_arrays(d), Polylines.from_arrays(d, "b_"), d["strip_vertices"],
                       d["strip_faces"], d["strip_line"])


def map_to_b(mesh: TriMesh, normals, polylines: Polylines, scale: float = 1.0) -> Polylines:
    """The polylines mapped to ``B = A + scale · e`` by their barycentric coordinates (same faces)."""
    e = np.asarray(normals, dtype=np.float64)
    b = mesh.vertices + scale * e
    pts = np.einsum("nk,nkj->nj", polylines.bary, b[mesh.faces[polylines.faces]])
    out = polylines.with_points(pts)
    out.kind = np.asarray([k + "-B" for k in polylines.kind], dtype=str)
    return out


def torsal_lines(mesh: TriMesh, normals, polylines: Polylines, scale: float = 1.0) -> TorsalLines:
    """Fig. 3: polylines traced on ``A`` (with any per-face line field, normally
    :func:`torsal_fields`), their images on ``B = A + scale · e`` and the strips between them."""
    on_b = map_to_b(mesh, normals, polylines, scale)
    N = polylines.n_points
    seg = polylines.segments()
    i, j = seg[:, 0], seg[:, 1]
    tri = np.concatenate([np.stack([i, j, N + j], 1), np.stack([i, N + j, N + i], 1)], axis=0)
    line = np.tile(polylines.line_index[i], 2)
    return TorsalLines(polylines, on_b, np.concatenate([polylines.points, on_b.points]).reshape(-1, 3),
                       tri.astype(np.int64), line.astype(np.int64))


def trace_torsal(
    mesh: TriMesh,
    normals,
    seeds: Seeds | None = None,
    *,
    spacing: float | None = None,
    families=(1, 2),
    curv=None,
    umbilic_tol: float = 1e-2,
    scale: float = 1.0,
    **kwargs,
) -> TorsalLines:
    """Trace torsal lines of the congruence ``(A, e)`` (both families by default) and build Fig. 3.

    Either explicit ``seeds`` or an even ``spacing`` (:func:`trace_even`). Use the default
    ``method="face"`` here: each segment then follows its face's torsal direction exactly and the
    strip quads are flat up to the variation of the torsal direction inside the face (exactly flat
    for a normal congruence with exact normals); ``method="vertex"`` blurs the directions.
    """
    fields_ = torsal_fields(mesh, normals, curv, umbilic_tol=umbilic_tol)
    parts = []
    for fam in families:
        if is_cancelled(kwargs.get("cancel")):
            break
        fld = fields_[int(fam) - 1]
        if spacing is not None:
            parts.append(trace_even(mesh, fld, spacing, **kwargs))
        elif seeds is not None:
            parts.append(trace_lines(mesh, fld, seeds, **kwargs))
        else:
            raise ValueError("give seeds or spacing")
    return torsal_lines(mesh, normals, Polylines.concatenate(parts), scale)


# ============================================================================ by kind
#: The line kinds of the CLI and the app.
LINE_KINDS = ("principal-max", "principal-min", "principal", "asymptotic", "torsal")
#: The default line spacing is the bounding-box diagonal over this (the app's density slider starts here).
DEFAULT_LINE_DENSITY = 30.0


def default_spacing(mesh: TriMesh) -> float:
    """The one default line spacing (CLI, app, ``render --lines``, sessions): bounding-box diagonal / 30."""
    return mesh.bounding_box_diagonal / DEFAULT_LINE_DENSITY


def trace_kind(mesh: TriMesh, curv, kind: str, spacing: float | None = None, normals=None, *, cancel=None,
               **kwargs):
    """Evenly spaced lines of one kind on a mesh with face curvatures ``curv`` (Fig. 10, Fig. 3).

    The one line-tracing entry point: the CLI (``congviz lines``), the app and ``render --lines``
    (through :func:`congviz.scene.mesh.trace_overlay_lines`) all call it, so the same settings give
    the same lines. ``principal-max``/``principal-min``: the ``dir1``/``dir2`` field; ``principal``:
    both; ``asymptotic``: both asymptotic families (where K < 0); ``torsal``: the torsal lines of the
    congruence ``(mesh, normals)`` — returns :class:`TorsalLines` (with strips) instead of
    :class:`Polylines`. Curvatures below round-off count as 0
    (:func:`congviz.core.curvature.without_roundoff`). ``spacing`` defaults to
    :func:`default_spacing`. ``cancel`` (a ``threading.Event``-like object) is checked between
    families and between seed batches; when it is set the lines traced so far are returned.
    """
    if kind not in LINE_KINDS:
        raise ValueError(f"unknown line kind {kind!r} (choose {', '.join(LINE_KINDS)})")
    spacing = default_spacing(mesh) if spacing is None else float(spacing)
    if not spacing > 0:
        raise ValueError("spacing must be > 0")
    curv = without_roundoff(curv, mesh)
    if kind == "torsal":
        if normals is None:
            raise ValueError("torsal lines need the congruence normals")
        return trace_torsal(mesh, normals, spacing=spacing, curv=curv, cancel=cancel, **kwargs)
    if kind == "asymptotic":
        fields_ = asymptotic_fields(curv, mesh=mesh)
    elif kind == "principal":
        fields_ = [principal_field(curv, "max", mesh=mesh), principal_field(curv, "min", mesh=mesh)]
    else:
        fields_ = [principal_field(curv, kind.split("-")[1], mesh=mesh)]
    parts = []
    for f in fields_:
        if is_cancelled(cancel):
            break
        parts.append(trace_even(mesh, f, spacing, cancel=cancel, **kwargs))
    return Polylines.concatenate(parts)
