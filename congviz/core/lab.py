"""The face lab: one triangle ``a_1 a_2 a_3`` with vectors ``e_i`` as a hands-on model of Sect. 2-3.

Pure numpy (no Qt, no VTK). :class:`LabState` is what the lab shows (the face, ``λ``, the visible
objects, the camera) and what ``congviz lab --state FILE.json`` renders; :data:`PRESETS` are the
teaching examples (Fig. 2 generic face, Figs. 6-7 version-2-normal face, umbilic, parabolic,
hyperbolic, random); :func:`lab_numbers` collects the numbers beside the picture (residuals of
Eqs. 6, 6*, 11, H, K, k1, k2 of Eq. 13, focal points against ``1/k_i`` (Prop. 4.2), the
trihedron's max |cos|, the line kind); :func:`make_normal` is "Make it normal": the smallest
change of the ``e_i`` (least squares, unit length kept) after which the chosen normality
condition holds exactly. :data:`TOUR` is the guided tour's text.

The geometry itself comes from :mod:`congviz.core.focal`.
"""

from __future__ import annotations

import copy
import functools
import json
import math
from dataclasses import dataclass, field, replace

import numpy as np

from congviz.core import focal as fc
from congviz.core.atomic import atomic_write_text
from congviz.core.curvature import face_curvatures
from congviz.core.jsonfile import JsonFileError, read_json_file
from congviz.core.normality import jacobian_v1, jacobian_v2, residuals_v1, residuals_v2

ONE = np.array([[0, 1, 2]])
#: the three edges of the face, in the order of Eq. 11's residuals
EDGES = np.array([[0, 1], [1, 2], [2, 0]])
STATE_FORMAT = 1

#: the lab's toggleable objects: key, label, shown by default
LAB_OBJECTS = (
    ("vectors", "vectors e_i, lines through a_i", True),
    ("planes_P", "plane P_λ (triangle a_i + λ e_i)", True),
    ("barycenter_line", "barycenter line L(1/3, 1/3)", True),
    ("normal_lines", "normal line N_λ ⟂ P_λ (Prop. 3.2)", True),
    ("focal_points", "focal points on the chosen line (Eq. 3)", True),
    ("torsal_planes", "torsal planes of the chosen line (Eq. 1)", False),
    ("focal_surface", "focal surface F, both sheets, cubic r (Fig. 2b)", False),
    ("regression_parabola", "regression parabola r_λ in P_λ (Fig. 2a)", False),
    ("trihedron", "principal trihedron at λ (Prop. 3.2)", True),
    ("apex_line", "apex line of the trihedra (Prop. 3.3)", False),
    ("trihedron_surface", "ruled surfaces of the trihedron edges (Fig. 7b)", False),
    ("monge_cone", "Monge cone (Fig. 6)", False),
    ("normals_conic", "conic of normals N_λ ∩ P_0 (Fig. 7a)", False),
)
OBJECT_KEYS = tuple(k for k, _, _ in LAB_OBJECTS)
DEFAULT_VISIBLE = tuple(k for k, _, on in LAB_OBJECTS if on)
LINES = ("barycenter", "normal")


class LabStateError(ValueError):
    """A lab state could not be read; ``str(exc)`` is one line naming the file and the problem."""


# ------------------------------------------------------------------------------------- presets
def _unit_rows(x):
    x = np.asarray(x, dtype=float)
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-300)


_TRIANGLE = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.4, 0.85, 0.0]])


def _generic():
    """Fig. 2: a face whose vectors are tilted and twisted (not normal; a hyperbolic barycenter line)."""
    e = _unit_rows([[-0.55, -0.18, 1.0], [0.42, -0.12, 1.0], [-0.12, 0.36, 1.0]])
    return _TRIANGLE.copy(), e


def _v2_normal():
    """Figs. 6-7: the generic face made version-2 normal by :func:`make_normal`."""
    a, e = _generic()
    return a, make_normal(a, e, 2).e


def _umbilic(R=2.0):
    """Three points of a sphere of radius ``R`` with their outward unit normals (H = −1/R)."""
    c = _TRIANGLE.mean(axis=0) - np.array([0.0, 0.0, R])
    a = c + R * _unit_rows(_TRIANGLE + np.array([0.0, 0.0, 0.05]) - c)
    return a, _unit_rows(a - c)


def _parabolic(R=1.5):
    """Three points of a cylinder (axis ∥ y) with their unit normals; ``a_1 a_3`` runs along the axis,
    so ``e_1 = e_3`` and K = 0 exactly: one focal point at infinity."""
    x = np.array([0.0, 1.0, 0.0])
    y = np.array([0.0, 0.0, 0.85])
    phi = (x - 0.5) / R
    a = np.c_[0.5 + R * np.sin(phi), y, R * np.cos(phi) - R]
    return a, np.c_[np.sin(phi), np.zeros(3), np.cos(phi)]


def _hyperbolic(k=0.7):
    """Three points of the saddle ``z = k (x² − y²)/2`` with their unit normals (K < 0)."""
    t = _TRIANGLE - _TRIANGLE.mean(axis=0)
    x, y = t[:, 0], t[:, 1]
    a = np.c_[x, y, 0.5 * k * (x * x - y * y)]
    return a, _unit_rows(np.c_[-k * x, k * y, np.ones(3)])


def random_face(seed=0):
    """A random triangle with vectors scattered around its normal (seeded)."""
    rng = np.random.default_rng(int(seed))
    while True:
        a = rng.normal(scale=0.6, size=(3, 3))
        n = np.cross(a[1] - a[0], a[2] - a[0])
        L = np.mean(np.linalg.norm(a - np.roll(a, 1, axis=0), axis=1))
        if np.linalg.norm(n) > 0.4 * L * L:
            break
    n = n / np.linalg.norm(n)
    return a - a.mean(axis=0), _unit_rows(n + 0.45 * rng.normal(size=(3, 3)))


#: name -> (description, maker)
PRESETS = {
    "generic": ("a generic face (Fig. 2): not normal", _generic),
    "v2-normal": ("a version-2-normal face (Figs. 6, 7): principal trihedra exist", _v2_normal),
    "umbilic": ("an umbilic face (sphere, radius 2): k1 = k2", _umbilic),
    "parabolic": ("a parabolic face (cylinder): one focal point at infinity", _parabolic),
    "hyperbolic": ("a hyperbolic face (saddle): K < 0, focal points on both sides", _hyperbolic),
    "random": ("a random face (seeded)", None),
}
PRESET_NAMES = tuple(PRESETS)


#: Seeds of the random preset: what numpy's generator takes (a non-negative integer), in 63 bits.
MAX_SEED = 2 ** 63 - 1
#: The largest coordinate of a face, its vectors and the camera (a face of size ~1 drawn with
#: coordinates of 1e308 overflows the renderer: an all-white picture).
MAX_COORDINATE = 1e6


def check_seed(seed) -> int:
    """``seed`` as an int in ``[0, MAX_SEED]``; ``ValueError`` (one line) otherwise."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed must be an integer from 0 to {MAX_SEED}, got {str(seed)[:40]}")
    return int(seed)


def check_lambda(lam) -> float:
    """``λ`` of ``P_λ`` as a finite float within ``±MAX_COORDINATE``; ``ValueError`` otherwise."""
    lam = float(lam)
    if not (math.isfinite(lam) and abs(lam) <= MAX_COORDINATE):
        raise ValueError(f"lambda must be a finite number within ±{MAX_COORDINATE:g}, got {lam}")
    return lam


def preset_face(name: str, seed: int = 0):
    """``(a, e)`` (3×3 each) of preset ``name``; raises ``ValueError`` for an unknown name."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r} (choose from {', '.join(PRESET_NAMES)})")
    check_seed(seed)
    if name == "random":
        return random_face(seed)
    return PRESETS[name][1]()


# ---------------------------------------------------------------------------------------- state
@dataclass
class LabState:
    """What the lab shows: the face ``a`` (3×3), vectors ``e`` (3×3), the ``lam`` of ``P_λ``,
    the normality ``version`` (curvatures, "Make it normal"), the ``line`` whose focal points and
    torsal planes are shown (``"barycenter"`` or ``"normal"`` = ``N_λ``), the ``visible`` objects
    (keys of :data:`LAB_OBJECTS`), the ``camera`` (``position``, ``focal_point``, ``view_up``, or
    None for the default view) and the ``preset`` it came from (informative)."""

    a: np.ndarray
    e: np.ndarray
    lam: float = 0.5
    version: int = 2
    line: str = "barycenter"
    visible: tuple = DEFAULT_VISIBLE
    camera: dict | None = None
    preset: str | None = None
    seed: int = 0
    extent: float = 4.0  #: half size of the drawn lines and surfaces, in face sizes

    @classmethod
    def from_preset(cls, name: str = "generic", seed: int = 0, **kw) -> LabState:
        a, e = preset_face(name, seed)
        return cls(a=a, e=e, preset=name, seed=int(seed), **kw)

    def copy(self, **changes) -> LabState:
        return replace(self, a=np.array(self.a, dtype=float), e=np.array(self.e, dtype=float), **changes)

    def to_dict(self) -> dict:
        return {
            "format": STATE_FORMAT,
            "preset": self.preset,
            "seed": int(self.seed),
            "a": np.asarray(self.a, dtype=float).tolist(),
            "e": np.asarray(self.e, dtype=float).tolist(),
            "lambda": float(self.lam),
            "normality": int(self.version),
            "line": self.line,
            "visible": [k for k in OBJECT_KEYS if k in set(self.visible)],
            "camera": None if self.camera is None else {
                k: [float(x) for x in v] if isinstance(v, (list, tuple, np.ndarray)) else v
                for k, v in self.camera.items()},
            "extent": float(self.extent),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)

    @classmethod
    def from_dict(cls, d: dict, source: str = "lab state") -> LabState:
        def bad(msg):
            return LabStateError(f"{source}: {msg}")

        if not isinstance(d, dict):
            raise bad("not a JSON object")
        unknown = set(d) - {"format", "preset", "seed", "a", "e", "lambda", "normality", "line", "visible",
                            "camera", "extent"}
        if unknown:
            raise bad(f"unknown key(s) {', '.join(sorted(unknown))}")
        if d.get("format", STATE_FORMAT) != STATE_FORMAT:
            raise bad(f"unsupported format {d.get('format')!r} (expected {STATE_FORMAT})")
        preset = d.get("preset")
        try:
            seed = check_seed(d.get("seed", 0))
        except ValueError as exc:
            raise bad(str(exc)) from None
        if "a" in d or "e" in d:
            if "a" not in d or "e" not in d:
                raise bad("give both 'a' and 'e' (3 points and 3 vectors) or neither")
            try:
                a = np.asarray(d["a"], dtype=float)
                e = np.asarray(d["e"], dtype=float)
            except (TypeError, ValueError):
                raise bad("'a' and 'e' must be 3×3 lists of numbers") from None
            if a.shape != (3, 3) or e.shape != (3, 3):
                raise bad(f"'a' and 'e' must be 3×3, got {a.shape} and {e.shape}")
            if not (np.all(np.isfinite(a)) and np.all(np.isfinite(e))):
                raise bad("'a' and 'e' must be finite numbers")
            if max(np.abs(a).max(), np.abs(e).max()) > MAX_COORDINATE:
                raise bad(f"'a' and 'e' must be within ±{MAX_COORDINATE:g}")
        elif preset is not None:
            try:
                a, e = preset_face(str(preset), seed)
            except ValueError as exc:
                raise bad(str(exc)) from None
        else:
            raise bad("give a 'preset' or the face ('a' and 'e')")
        check_face(a, e, source)
        try:
            lam = float(d.get("lambda", 0.5))
        except (TypeError, ValueError):
            raise bad(f"lambda must be a number, got {d.get('lambda')!r}") from None
        try:
            lam = check_lambda(lam)
        except ValueError as exc:
            raise bad(str(exc)) from None
        version = d.get("normality", 2)
        if version not in (1, 2, 3):
            raise bad(f"normality must be 1, 2 or 3, got {version!r}")
        line = d.get("line", "barycenter")
        if line not in LINES:
            raise bad(f"line must be one of {', '.join(LINES)}, got {line!r}")
        visible = d.get("visible", list(DEFAULT_VISIBLE))
        if not isinstance(visible, list) or any(v not in OBJECT_KEYS for v in visible):
            wrong = [v for v in visible if v not in OBJECT_KEYS] if isinstance(visible, list) else visible
            raise bad(f"unknown visible object(s) {wrong!r} (known: {', '.join(OBJECT_KEYS)})")
        camera = d.get("camera")
        if camera is not None:
            try:
                camera = {k: [float(x) for x in camera[k]] for k in ("position", "focal_point", "view_up")}
            except (TypeError, KeyError, ValueError):
                raise bad("camera must have 'position', 'focal_point' and 'view_up' (3 numbers each)") from None
            if any(len(v) != 3 for v in camera.values()):
                raise bad("camera vectors must have 3 numbers each")
            if not all(math.isfinite(x) and abs(x) <= MAX_COORDINATE for v in camera.values() for x in v):
                raise bad(f"camera coordinates must be finite and within ±{MAX_COORDINATE:g}")
            if camera["position"] == camera["focal_point"] or not any(camera["view_up"]):
                raise bad("camera: position and focal_point coincide, or view_up is zero")
        try:
            extent = float(d.get("extent", 4.0))
        except (TypeError, ValueError):
            raise bad("extent must be a number") from None
        if not 0.5 <= extent <= 100:
            raise bad(f"extent must be in [0.5, 100] face sizes, got {extent}")
        return cls(a=a, e=e, lam=lam, version=int(version), line=line, visible=tuple(visible), camera=camera,
                   preset=None if preset is None else str(preset), seed=seed, extent=extent)


def check_face(a, e, source="face"):
    """Raise :class:`LabStateError` for a degenerate triangle or a zero vector."""
    a = np.asarray(a, dtype=float)
    e = np.asarray(e, dtype=float)
    L = np.mean(np.linalg.norm(a - np.roll(a, 1, axis=0), axis=1))
    area2 = np.linalg.norm(np.cross(a[1] - a[0], a[2] - a[0]))
    if not L > 0 or area2 <= 1e-9 * L * L:
        raise LabStateError(f"{source}: the triangle a_1 a_2 a_3 is degenerate (zero area)")
    if np.min(np.linalg.norm(e, axis=1)) <= 1e-9 * L:
        raise LabStateError(f"{source}: a vector e_i is zero")


#: Limits of a lab state file (the writer's is under 2 KB, nested 3 deep).
STATE_MAX_BYTES = 1 << 20
STATE_MAX_DEPTH = 8


def load_state(path) -> LabState:
    """Read a lab state JSON; :class:`LabStateError` (one line naming the file) on any problem.

    Read as every JSON file congviz reads (:func:`congviz.core.jsonfile.read_json_file`: a regular
    file, bounded size and depth, finite numbers only), then checked by :meth:`LabState.from_dict`."""

    try:
        d = read_json_file(path, what="lab state", max_bytes=STATE_MAX_BYTES, max_depth=STATE_MAX_DEPTH)
    except JsonFileError as exc:
        raise LabStateError(str(exc)) from None
    return LabState.from_dict(d, str(path))


def save_state(state: LabState, path):
    """Write ``state`` as JSON through :func:`congviz.core.atomic.atomic_write_text`."""

    return atomic_write_text(path, state.to_json() + "\n")


# -------------------------------------------------------------------------------------- numbers
def residuals(a, e) -> dict:
    """The three normality residuals of the face: ``v1`` (Eq. 6/7, projection along the barycenter
    line), ``v2`` (Eq. 6*/7*), ``v3`` (Eq. 11, the three edges) and ``unit`` (max ``||e_i|² − 1|``)."""
    a = np.asarray(a, dtype=float)
    e = np.asarray(e, dtype=float)
    r3 = np.einsum("ij,ij->i", a[EDGES[:, 1]] - a[EDGES[:, 0]], e[EDGES[:, 0]] + e[EDGES[:, 1]])
    return {
        "v1": float(residuals_v1(a, ONE, e)[0]),
        "v2": float(residuals_v2(a, ONE, e)[0]),
        "v3": float(np.max(np.abs(r3))),
        "v3_edges": [float(x) for x in r3],
        "unit": float(np.max(np.abs(np.einsum("ij,ij->i", e, e) - 1.0))),
    }


def line_uv(a, e, lam, line):
    """``(u, v)`` of the chosen line: the barycenter line, or ``N_λ`` (⟂ ``P_λ``, Prop. 3.2)."""
    if line == "barycenter":
        return 1.0 / 3.0, 1.0 / 3.0, True
    nl = fc.normal_line(a, e, fc.plane_normal(a, e, lam))
    return float(nl.u), float(nl.v), bool(nl.valid)


def barycenter_torsal_orthogonality(a, e) -> float:
    """|cos| of the angle between the two torsal planes of the barycenter line (0 when the
    congruence is normal in the barycenter, version 1 / Prop. 3.1); NaN when they are not real."""
    td = fc.torsal_directions(a, e, 1 / 3, 1 / 3)
    if int(td.kind) == fc.DEGENERATE:
        return 0.0
    if int(td.kind) != fc.HYPERBOLIC:
        return math.nan
    return float(abs(td.plane_normals[0] @ td.plane_normals[1]))


@functools.lru_cache(maxsize=4)
def _trihedron(a_bytes: bytes, e_bytes: bytes, lam: float) -> fc.Trihedron:
    a = np.frombuffer(a_bytes, dtype=float).reshape(3, 3)
    e = np.frombuffer(e_bytes, dtype=float).reshape(3, 3)
    return fc.principal_trihedron(a, e, lam)


def principal_trihedron(a, e, lam: float) -> fc.Trihedron:
    """:func:`congviz.core.focal.principal_trihedron` of ``P_λ`` (Prop. 3.2), cached on the face and
    ``λ``: a drag frame asks for it twice (the picture, then the numbers one event-loop turn later).
    The result is shared between callers: do not modify its arrays."""
    a = np.ascontiguousarray(a, dtype=float)
    e = np.ascontiguousarray(e, dtype=float)
    return _trihedron(a.tobytes(), e.tobytes(), float(lam))


@functools.lru_cache(maxsize=8)
def _face_numbers(a_bytes: bytes, e_bytes: bytes, version: int) -> dict:
    """The λ-independent numbers of a face (residuals, Eq. 13, Prop. 4.2, barycenter torsal planes),
    cached on the face's bytes: a λ-slider drag does not recompute them."""
    a = np.frombuffer(a_bytes, dtype=float).reshape(3, 3)
    e = np.frombuffer(e_bytes, dtype=float).reshape(3, 3)
    out: dict = {"residuals": residuals(a, e)}
    curv = face_curvatures(a, ONE, e, version)
    k1, k2 = float(curv.k1[0]), float(curv.k2[0])
    out.update(H=float(curv.H[0]), K=float(curv.K[0]), k1=k1, k2=k2, complex_eigen=bool(curv.complex_eigen[0]),
               umbilic=bool(curv.umbilic(fc.UMBILIC_TOL)[0]))
    # Prop. 4.2: λ on the normal line (v2, v3) or the barycenter line (v1) against 1/k_i
    chk = fc.focal_distance_check(a, ONE, e, curv, version=version)
    out["prop42"] = {"expected": [float(x) for x in chk.expected[0]], "measured": [float(x) for x in chk.measured[0]],
                     "distance": [float(x) for x in chk.distance[0]],
                     "curvature_error": float(chk.curvature_error[0])}
    out["barycenter_torsal_cos"] = barycenter_torsal_orthogonality(a, e)
    out["e_lengths"] = [float(x) for x in np.linalg.norm(e, axis=1)]
    return out


def lab_numbers(state: LabState) -> dict:
    """The numbers beside the picture (plain floats; ``inf`` for points at infinity, NaN undefined)."""
    a = np.ascontiguousarray(state.a, dtype=float)
    e = np.ascontiguousarray(state.e, dtype=float)
    lam = float(state.lam)
    out = copy.deepcopy(_face_numbers(a.tobytes(), e.tobytes(), int(state.version)))
    # focal points on the chosen line (Eq. 3); distance = λ |e(u, v)| along the line from a(u, v)
    u, v, ok = line_uv(a, e, lam, state.line)
    fr = fc.focal_points(a, e, u, v)
    d = fc.line_direction(a, e, u, v)
    pts = []
    for q in range(2):
        if bool(fr.real[q]):
            lq = float(fr.lam[q])
            pts.append({"lambda": lq, "distance": lq * float(np.linalg.norm(d)), "at_infinity": math.isinf(lq),
                        "point": fr.points[q] if bool(fr.finite[q]) else None})
    out["line"] = state.line
    out["line_valid"] = ok
    out["line_uv"] = (u, v)
    out["line_kind"] = fc.KIND_NAMES[int(fr.kind)]
    out["focal_points"] = pts
    tri = principal_trihedron(a, e, lam)
    out["trihedron_cos"] = float(tri.orthogonality) if tri.valid else math.nan
    out["trihedron_kind"] = fc.KIND_NAMES[int(tri.kind)]
    return out


# ------------------------------------------------------------------------------- make it normal
@dataclass
class MakeNormalResult:
    """``e``: the new unit vectors; ``change``: ``|e_new − e_old|`` (Frobenius); ``iterations``;
    ``residual``: the chosen version's residual after (max abs); ``converged``."""

    e: np.ndarray
    change: float
    iterations: int
    residual: float
    converged: bool
    history: list = field(default_factory=list)


def _constraints(a, x, version):
    """Constraint values ``g`` and Jacobian ``J`` (w.r.t. the 9 coordinates of ``e``): the
    normality condition(s) of ``version`` and the three unit-length conditions ``|e_i|² − 1``."""
    e = x.reshape(3, 3)
    if version == 2:
        g_n = residuals_v2(a, ONE, e)

        J_n = jacobian_v2(a, ONE).toarray()
    elif version == 1:
        g_n = residuals_v1(a, ONE, e)
        J_n = jacobian_v1(a, ONE, e).toarray()
    else:
        d = a[EDGES[:, 1]] - a[EDGES[:, 0]]
        g_n = np.einsum("ij,ij->i", d, e[EDGES[:, 0]] + e[EDGES[:, 1]])
        J_n = np.zeros((3, 9))
        for q, (i, j) in enumerate(EDGES):
            J_n[q, 3 * i : 3 * i + 3] += d[q]
            J_n[q, 3 * j : 3 * j + 3] += d[q]
    g_u = np.einsum("ij,ij->i", e, e) - 1.0
    J_u = np.zeros((3, 9))
    for i in range(3):
        J_u[i, 3 * i : 3 * i + 3] = 2.0 * e[i]
    return np.r_[g_n, g_u], np.vstack([J_n, J_u]), len(g_n)


def make_normal(a, e, version: int = 2, tol: float = 1e-15, max_iter: int = 100) -> MakeNormalResult:
    """"Make it normal": the unit vectors ``e'`` nearest to ``e`` (least squares, ``min Σ|e'_i − e_i|²``)
    that satisfy the normality condition of ``version`` exactly — Eq. 7 (v1), Eq. 7* (v2) or Eq. 11
    on all three edges (v3) — together with ``|e'_i| = 1``.

    Newton's method on the Lagrange (KKT) conditions of this equality-constrained least-squares
    problem (exact Hessian of the unit-length terms, the Gauss-Newton one for Eq. 7), started at
    the normalised ``e``, finished by minimum-norm Newton steps on the constraints alone so that they
    hold to rounding. Lengths are in the face's own units; the tolerance is relative to the face size.
    """
    if version not in (1, 2, 3):
        raise ValueError(f"normality version must be 1, 2 or 3, got {version!r}")
    a = np.asarray(a, dtype=float)
    e0 = np.asarray(e, dtype=float)
    L = float(np.mean(np.linalg.norm(a - np.roll(a, 1, axis=0), axis=1)))
    x0 = e0.ravel()
    x = _unit_rows(e0).ravel()
    mu = np.zeros(3 + (1 if version != 3 else 3))
    hist = []
    iterations = 0
    converged = False
    for iterations in range(1, max_iter + 1):  # noqa: B007 (reported after the loop)
        g, J, nn = _constraints(a, x, version)
        H = np.eye(9)
        for i in range(3):  # Hessian of μ_i (|e_i|² − 1)
            H[3 * i : 3 * i + 3, 3 * i : 3 * i + 3] += 2.0 * mu[nn + i] * np.eye(3)
        m = len(g)
        K = np.block([[H, J.T], [J, np.zeros((m, m))]])
        rhs = -np.r_[(x - x0) + J.T @ mu, g]
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
        dx = sol[:9]
        x = x + dx
        mu = mu + sol[9:]
        gn = float(np.max(np.abs(_constraints(a, x, version)[0])))
        hist.append(gn)
        if np.linalg.norm(dx) <= 1e-14 * (1 + np.linalg.norm(x)) and gn <= tol * max(L, 1.0):
            converged = True
            break
    for _ in range(5):  # polish feasibility (minimum-norm Newton steps on g = 0)
        g, J, _ = _constraints(a, x, version)
        if np.max(np.abs(g)) <= 1e-17:
            break
        x = x - np.linalg.lstsq(J, g, rcond=None)[0]
    g, _, nn = _constraints(a, x, version)
    en = x.reshape(3, 3)
    converged = converged or bool(np.max(np.abs(g)) < 1e-13)
    return MakeNormalResult(e=en, change=float(np.linalg.norm(en - e0)), iterations=iterations,
                            residual=float(np.max(np.abs(g[:nn]))), converged=converged, history=hist)


def interpolate_vectors(e_old, e_new, t: float) -> np.ndarray:
    """The animation of "Make it normal": directions by spherical interpolation, lengths linearly
    (``t = 0`` gives ``e_old``, ``t = 1`` gives ``e_new``)."""
    e_old = np.asarray(e_old, dtype=float)
    e_new = np.asarray(e_new, dtype=float)
    t = float(np.clip(t, 0.0, 1.0))
    l0, l1 = np.linalg.norm(e_old, axis=1), np.linalg.norm(e_new, axis=1)
    u0, u1 = e_old / l0[:, None], e_new / l1[:, None]
    c = np.clip(np.einsum("ij,ij->i", u0, u1), -1.0, 1.0)
    om = np.arccos(c)
    s = np.sin(om)
    small = s < 1e-9
    w0 = np.where(small, 1 - t, np.sin((1 - t) * om) / np.where(small, 1, s))
    w1 = np.where(small, t, np.sin(t * om) / np.where(small, 1, s))
    u = _unit_rows(w0[:, None] * u0 + w1[:, None] * u1)
    if t == 1.0:
        return e_new.copy()
    return u * ((1 - t) * l0 + t * l1)[:, None]


# ---------------------------------------------------------------------------------------- tour
#: The guided tour: (title, text (HTML), visible objects, λ or None, camera hint). λ ``"parabola"``: the λ
#: whose regression parabola r_λ has its vertex nearest to P_λ's triangle (the app computes it).
TOUR = (
    ("1. A congruence of lines",
     "<p>Take a triangle a<sub>1</sub>a<sub>2</sub>a<sub>3</sub> and at each corner a vector e<sub>i</sub> "
     "(grey arrows; drag their tips b<sub>i</sub> = a<sub>i</sub> + e<sub>i</sub>). Interpolating linearly, "
     "every point a(u, v) of the triangle gets a vector e(u, v), and the line L(u, v) through a(u, v) in "
     "direction e(u, v) (Eq. 5). All these lines form a <b>line congruence</b>: a two-parameter family "
     "of lines. Its points are x(u, v, λ) = a(u, v) + λ e(u, v) (Eq. 4). The blue line L(1/3, 1/3) joins "
     "the barycenters.</p>",
     ("vectors", "barycenter_line"), None, "side"),
    ("2. The planes P_λ",
     "<p>Fix λ and move every corner to a<sub>i</sub> + λ e<sub>i</sub>: you get the triangle of the plane "
     "<b>P<sub>λ</sub></b> (move the λ slider). λ = 0 is the face, λ = 1 the triangle of the tips. The map "
     "x(u, v, α) ↦ x(u, v, β) between two such planes is affine, and every line P<sub>α</sub> ∩ "
     "P<sub>β</sub> belongs to the congruence (Sect. 2, property (i)). Surprisingly, each P<sub>λ</sub> "
     "contains a whole planar developable of congruence lines tangent to a parabola r<sub>λ</sub> "
     "(purple, Fig. 2a). This step sets λ where the vertex of r<sub>λ</sub> is near the triangle (for a "
     "generic face, close to the focal points of step 3, where the triangle of P<sub>λ</sub> is small); "
     "far from there r<sub>λ</sub> looks almost straight near the face.</p>",
     ("vectors", "planes_P", "barycenter_line", "regression_parabola"), "parabola", "parabola"),
    ("3. Focal points and torsal planes",
     "<p>A <b>focal point</b> is where a line meets its infinitely close neighbours: the roots λ of the "
     "quadratic Eq. 3, [x<sub>u</sub>, x<sub>v</sub>, x<sub>λ</sub>] = 0 (red spheres on the chosen line). "
     "Two real roots: the line is <i>hyperbolic</i>; a double root: <i>parabolic</i>; complex roots: "
     "<i>elliptic</i>, no focal points. A root can also be at infinity (try the parabolic preset). The "
     "ruled surfaces of the congruence that are developable follow the <b>torsal directions</b> of Eq. 1; "
     "their tangent planes along a line are its <b>torsal planes</b> (orange). The envelope of all "
     "P<sub>λ</sub> is the <b>focal surface</b> F, the tangent surface of a cubic curve r, with two "
     "sheets (Fig. 2b).</p>",
     ("vectors", "barycenter_line", "focal_points", "torsal_planes", "focal_surface"), 0.5, "far"),
    ("4. Normality, versions 1-3",
     "<p>The normals of a surface are a <b>normal congruence</b>: Eq. 2, ⟨a<sub>u</sub>, e<sub>v</sub>⟩ = "
     "⟨a<sub>v</sub>, e<sub>u</sub>⟩, and then the two torsal planes of every line are orthogonal. A "
     "linear congruence is never exactly normal, so the paper offers three discrete versions: "
     "<b>version 1</b> (Eqs. 6, 7) asks for it along the barycenter line after projecting along that "
     "line; <b>version 2</b> (Eqs. 6*, 7*) asks ⟨a<sub>j</sub> − a<sub>i</sub>, e<sub>k</sub> − "
     "e<sub>i</sub>⟩ = ⟨a<sub>k</sub> − a<sub>i</sub>, e<sub>j</sub> − e<sub>i</sub>⟩ with no projection; "
     "<b>version 3</b> (Eq. 11) asks each edge to be orthogonal to the mean of its two vectors. Watch the "
     "residuals in the panel, then press <i>Make it normal</i>: the vectors move as little as possible "
     "(keeping unit length) until the chosen condition holds exactly.</p>",
     ("vectors", "barycenter_line", "torsal_planes", "focal_points"), 0.0, "side"),
    ("5. Principal trihedra and the Monge cone",
     "<p>For a version-2-normal face, every plane P<sub>λ</sub> has a congruence line N<sub>λ</sub> "
     "orthogonal to it (green) whose two torsal planes are orthogonal to each other and to P<sub>λ</sub>: "
     "the <b>principal trihedron</b> (gold, Prop. 3.2; its max |cos| is in the panel). As λ moves, the "
     "apex c<sub>λ</sub> runs along a straight line (blue, Eq. 10, Prop. 3.3), the edges of the "
     "trihedron sweep ruled surfaces (Fig. 7b), the lines N<sub>λ</sub> meet P<sub>0</sub> in a conic "
     "(red, Fig. 7a), and the trihedra moved to one point are tangent to a quadratic cone with infinitely "
     "many orthogonal circumscribed trihedra: a <b>Monge cone</b> (Fig. 6).</p>",
     ("planes_P", "normal_lines", "trihedron", "apex_line", "trihedron_surface", "normals_conic"), 0.5, "far"),
    ("6. Curvatures from the Steiner formula",
     "<p>Offsetting the face to a<sub>i</sub> + t e<sub>i</sub> changes its projected area by the factor "
     "1 − 2tH + t²K, as for a smooth surface (Steiner formula, Eq. 12). This defines the face's mean and "
     "Gaussian curvature H and K (Eq. 13) and principal curvatures k<sub>1</sub>, k<sub>2</sub> "
     "(k<sub>1</sub> + k<sub>2</sub> = 2H, k<sub>1</sub>k<sub>2</sub> = K). For a version-2-normal face "
     "the focal points of the normal line lie exactly at λ = 1/k<sub>i</sub> (Prop. 4.2; for version 1 the "
     "barycenter line): compare the two columns in the panel. On the sphere preset both are at the "
     "centre, −1/H = radius (the paper's sign: outward normals give H &lt; 0).</p>",
     ("vectors", "normal_lines", "focal_points", "planes_P"), 0.0, "far"),
)
