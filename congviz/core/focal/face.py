"""Everything about one face's congruence (Sect. 2-4) in one record, :class:`FaceGeometry`, for the
face inspector, ``congviz inspect`` and the figures. :meth:`FaceGeometry.to_dict` is generated
(:func:`dataclasses.asdict` and one cleaning rule, :func:`jsonable`) and JSON-serialisable.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from congviz.core.curvature import face_curvatures
from congviz.core.focal.eq5 import (
    INFINITY_TOL,
    KIND_NAMES,
    NORMAL_TOL,
    PARABOLIC,
    PARABOLIC_TOL,
    TRIHEDRON_TOL,
    UMBILIC_TOL,
    FocalRoots,
    barycenter_focal_points,
    face_parametrization,
    focal_distance_check,
    focal_points,
    normal_line,
    torsal_directions,
)
from congviz.core.focal.trihedra import Trihedron, apex_line, principal_trihedron
from congviz.core.normality import face_normality_residuals
from congviz.core.signatures import mesh_first
from congviz.core.vec import TINY, norm, unit


@dataclass
class FaceGeometry:
    """Everything the face inspector shows for one face (see :func:`face_geometry`).

    Curvatures (Eq. 13, paper signs: outward normals give ``H = −1/R`` on a sphere): ``H, K, k1, k2,
    dir1, dir2``; ``beta`` (deg), ``residual`` (normality residual of ``version``),
    ``eq6_residual`` (Eq. 7* residual) and ``eq6_relative`` (it divided by
    ``|a_u||e_v| + |a_v||e_u|``). ``normal_line_uv``, ``normal_line_point`` (foot on the face
    plane), ``normal_line_direction``: the line ``L(u_0, v_0)`` ⟂ face (Prop. 3.2).
    ``focal_points``: list of :class:`FocalPoint` ``(λ, point)`` on the *primary line* — the normal line for version 2
    and 3, the barycenter line for version 1 — with ``point`` None and ``λ = ±inf`` at infinity;
    ``focal_points_normal`` / ``focal_points_barycenter`` both lines. ``focal_distances``: Prop. 4.2,
    ``expected`` = ``[1/k1, 1/k2]``, ``measured`` = matched λ's, ``distance`` from the face plane.
    ``torsal_directions``: unit tangents of the torsal directions on the primary line (ordered like
    ``k1, k2``), ``torsal_kind`` its class. ``trihedron_exists``: the face is version-2 normal
    (Prop. 3.2); ``trihedron_orthogonality``: max |cos| between the three planes of the trihedron of
    ``P_0`` (``trihedron_orthogonality_max`` over several λ); ``apex_line``: a :class:`Ray` ``(point, direction)``
    (Prop. 3.3), ``apex_line_straightness``. Flags ``umbilic``, ``parabolic``, ``e_dependent``;
    ``notes`` explain degeneracies in words.
    """

    face_index: int
    version: int
    corners: np.ndarray
    vectors: np.ndarray
    normal: np.ndarray
    size: float
    H: float
    K: float
    k1: float
    k2: float
    dir1: np.ndarray
    dir2: np.ndarray
    beta: float
    residual: float
    eq6_residual: float
    eq6_relative: float
    normal_line_uv: tuple
    normal_line_point: np.ndarray
    normal_line_direction: np.ndarray
    normal_line_valid: bool
    normal_line_unique: bool
    focal_points: list
    focal_points_normal: list
    focal_points_barycenter: list
    line_kind: str
    focal_distances: dict
    torsal_directions: list
    torsal_kind: str
    trihedron_exists: bool
    trihedron: Trihedron | None
    trihedron_orthogonality: float
    trihedron_orthogonality_max: float
    apex_line: Ray | None
    apex_line_straightness: float | None
    umbilic: bool
    parabolic: bool
    e_dependent: bool
    complex_eigen: bool
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-serialisable summary: :func:`dataclasses.asdict` cleaned by :func:`jsonable`.

        Keys are the field names (``face_index`` → ``"face"``, ``lam`` → ``"lambda"``); non-finite
        numbers, and arrays with a non-finite entry, are ``None``.
        """
        return asdict(self, dict_factory=_json_dict)


_JSON_KEYS = {"face_index": "face", "lam": "lambda"}


def jsonable(x):
    """The one cleaning rule of :meth:`FaceGeometry.to_dict`: numpy → Python, non-finite → ``None``.

    Arrays become (nested) lists, or ``None`` when any entry is not finite; tuples become lists;
    numpy scalars and :class:`~enum.IntEnum` members plain ``int``/``float``/``bool``.
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        if x.dtype.kind in "fc" and not np.all(np.isfinite(x)):
            return None
        return jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def _json_dict(items) -> dict:
    return {_JSON_KEYS.get(k, k): jsonable(v) for k, v in items}


@dataclass(frozen=True)
class FocalPoint:
    """A focal point ``x(u, v, λ)`` of a line: ``point`` is ``None`` (and ``at_infinity``) for ``λ = ±inf``.

    Unpacks as ``lam, point``."""

    lam: float
    point: np.ndarray | None
    at_infinity: bool

    def __iter__(self):
        return iter((self.lam, self.point))


@dataclass(frozen=True)
class Ray:
    """A line ``point + s · direction``; unpacks as ``point, direction``."""

    point: np.ndarray
    direction: np.ndarray

    def __iter__(self):
        return iter((self.point, self.direction))


def _fp_list(fr: FocalRoots) -> list[FocalPoint]:
    out = []
    for q in range(2):
        if not bool(fr.real[q]):
            continue
        lam = float(fr.lam[q])
        fin = bool(fr.finite[q])
        out.append(FocalPoint(lam, fr.points[q].copy() if fin else None, math.isinf(lam)))
    return out


@mesh_first
def face_geometry(
    vertices, faces, normals, face_index, version=2, trihedron_lams=None, normal_tol=NORMAL_TOL
) -> FaceGeometry:
    """Collect the focal geometry of face ``face_index`` (all of Sect. 2-4 for one face).

    ``vertices`` V×3, ``faces`` F×3, ``normals`` V×3 (the congruence vectors ``e_i``), ``version``
    the normality version used for the curvatures and the residual (1, 2 or 3). The principal
    trihedron "exists" when the relative Eq. 6* residual is at most ``normal_tol`` (otherwise the
    trihedron of ``P_0`` is still computed and its non-orthogonality reported). Raises
    ``IndexError`` for a bad face index, ``ValueError`` for a bad version.
    """
    vertices = np.asarray(vertices, dtype=float)
    faces = np.asarray(faces, dtype=np.int64)
    normals = np.asarray(normals, dtype=float)
    F = faces.shape[0]
    fi = int(face_index)
    if not 0 <= fi < F:
        raise IndexError(f"face index {face_index} out of range (mesh has {F} faces)")
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    f1 = faces[fi : fi + 1]
    curv = face_curvatures(vertices, f1, normals, version)
    a = vertices[faces[fi]]
    e = normals[faces[fi]]
    p = face_parametrization(a, e)
    L = float(p.size)
    S = float(p.lam_scale)
    notes: list[str] = []
    n0 = unit(np.cross(p.a_u, p.a_v))
    k1, k2 = float(curv.k1[0]), float(curv.k2[0])
    kmax = max(abs(k1), abs(k2))
    umbilic = bool(curv.umbilic(UMBILIC_TOL)[0]) and not bool(curv.complex_eigen[0])
    parabolic = bool(min(abs(k1), abs(k2)) <= PARABOLIC_TOL * kmax) or kmax * S <= INFINITY_TOL
    dete = abs(float(np.linalg.det(e)))
    e_dep = dete <= PARABOLIC_TOL * float(norm(p.e0) * norm(p.e_u) * norm(p.e_v)) + TINY
    r2 = float(face_normality_residuals(vertices, f1, normals, 2)[0])
    rel = abs(r2) / max(float(norm(p.a_u) * norm(p.e_v) + norm(p.a_v) * norm(p.e_u)), TINY)
    if float(norm(p.e_u) + norm(p.e_v)) <= 1e-12 * float(norm(p.e0)):
        rel = 0.0  # constant e: Eq. 6* holds trivially
    is_normal = rel <= normal_tol
    if bool(curv.complex_eigen[0]):
        notes.append("shape operator has complex eigenvalues (face far from normal): k1 = k2 = H")
    if umbilic and not (kmax * S <= INFINITY_TOL):
        notes.append("umbilic face (k1 ≈ k2): principal and torsal directions are not determined")
    planar = kmax * S <= INFINITY_TOL
    if planar:
        notes.append("planar face (k1 ≈ k2 ≈ 0, e.g. constant normals): both focal points are at infinity")
    elif parabolic:
        notes.append("parabolic face (a principal curvature ≈ 0): one focal point of the normal line is at infinity")
    if e_dep:
        notes.append("e_i are linearly dependent (det ≈ 0): Prop. 3.2 is not in its generic case")

    # normal line and its focal points (Prop. 3.2, 4.2)
    nl = normal_line(a, e)
    u0, v0 = float(nl.u), float(nl.v)
    if not bool(nl.valid):
        notes.append("no congruence line is orthogonal to the face (ν_0 = 0): normal line undefined")
    elif not bool(nl.unique):
        notes.append(
            "the lines orthogonal to the face form a 1-parameter family (K = 0); the one nearest the barycenter is used"
        )
    fpn = focal_points(a, e, u0, v0)
    fpb = barycenter_focal_points(a, e)
    # Prop. 4.2 on the line of the version: the normal line (v2, v3), the barycenter line (v1)
    chk = focal_distance_check(vertices, f1, normals, curv, version=version)
    cerr = float(chk.curvature_error[0])
    focal_distances = {
        "line": "barycenter" if version == 1 else "normal",
        "expected": [float(x) for x in chk.expected[0]],
        "measured": [float(x) for x in chk.measured[0]],
        "distance": [float(x) for x in chk.distance[0]],
        "curvature_error": cerr,
    }

    primary_bary = version == 1
    prim_u, prim_v = (1 / 3, 1 / 3) if primary_bary else (u0, v0)
    td = torsal_directions(a, e, prim_u, prim_v)
    torsal = [td.tangents[q].copy() for q in range(2) if bool(td.real[q])]
    if int(td.kind) == PARABOLIC:
        torsal = torsal[:1]
    fpp = fpb if primary_bary else fpn
    line_kind = KIND_NAMES[int(fpp.kind)]

    # trihedra (Prop. 3.2) and apex line (Prop. 3.3)
    # umbilic faces: every plane through the normal line is torsal, the trihedron is any orthogonal one
    tri0 = principal_trihedron(a, e, 0.0, umbilic=umbilic) if bool(nl.valid) else None
    orth0 = tri0.orthogonality if (tri0 is not None and tri0.valid) else math.nan
    if trihedron_lams is None:
        trihedron_lams = S * np.array([-0.5, -0.2, 0.0, 0.3, 0.7])
    orths = []
    for lam in trihedron_lams:
        t = principal_trihedron(a, e, float(lam))
        if t.valid:
            orths.append(t.orthogonality)
    orth_max = float(max(orths)) if orths else math.nan
    al = apex_line(a, e)
    tri_ok = bool(is_normal and tri0 is not None and tri0.valid and orth0 <= TRIHEDRON_TOL)
    if is_normal and tri0 is not None and tri0.valid and not tri_ok:
        notes.append(
            f"Eq. 6* holds (relative {rel:.3g}) but the face is nearly umbilic: its torsal directions are "
            f"ill-conditioned and the computed trihedron has max |cos| = {orth0:.3g}; no principal trihedron reported"
        )
    if not is_normal:
        why = (
            f"the trihedron of P_0 has max |cos| = {orth0:.3g} between its planes"
            if math.isfinite(orth0)
            else "the line orthogonal to P_0 has no real focal planes (elliptic)"
        )
        notes.append(f"no principal trihedron: Eq. 6* fails (residual {r2:.3g}, relative {rel:.3g}); {why}")
    return FaceGeometry(
        face_index=fi,
        version=int(version),
        corners=a.copy(),
        vectors=e.copy(),
        normal=n0,
        size=L,
        H=float(curv.H[0]),
        K=float(curv.K[0]),
        k1=k1,
        k2=k2,
        dir1=curv.dir1[0].copy(),
        dir2=curv.dir2[0].copy(),
        beta=float(curv.beta[0]),
        residual=float(curv.residual[0]),
        eq6_residual=r2,
        eq6_relative=float(rel),
        normal_line_uv=(u0, v0),
        normal_line_point=nl.foot.copy(),
        normal_line_direction=nl.direction.copy(),
        normal_line_valid=bool(nl.valid),
        normal_line_unique=bool(nl.unique),
        focal_points=_fp_list(fpp),
        focal_points_normal=_fp_list(fpn),
        focal_points_barycenter=_fp_list(fpb),
        line_kind=line_kind,
        focal_distances=focal_distances,
        torsal_directions=torsal,
        torsal_kind=KIND_NAMES[int(td.kind)],
        trihedron_exists=tri_ok,
        trihedron=tri0,
        trihedron_orthogonality=float(orth0),
        trihedron_orthogonality_max=orth_max,
        apex_line=None if al is None else Ray(al.point, al.direction),
        apex_line_straightness=None if al is None else al.straightness,
        umbilic=umbilic,
        parabolic=bool(parabolic),
        e_dependent=bool(e_dep),
        complex_eigen=bool(curv.complex_eigen[0]),
        notes=notes,
    )
