"""The face inspector's numbers and objects, without Qt (the app's panel and ``render --session``).

:func:`face_report` (numpy only) collects, for a face of an :class:`~congviz.core.analysis.Analysis`,
the values the app's inspector shows: the analysis' own H, K, k1, k2, beta, normality residual and
shape-operator asymmetry for that face, and the focal geometry of
:func:`congviz.core.focal.face_geometry` (principal directions, focal λ next to ``1/k_i``
(Prop. 4.2), umbilic/parabolic flags, the trihedron and the apex line).

:func:`inspector_scene` turns a report into PyVista objects: the highlighted face, the congruence
lines at its vertices and barycenter, focal points, principal directions, torsal planes, the
principal trihedron of ``P_λ`` at λ (its apex ``c_λ`` runs along the apex line, Prop. 3.3), the
Monge cone and the conic of Fig. 7a. Everything is sized relative to the face
(:func:`congviz.scene.focal.default_extent`, or ``extent`` face sizes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from congviz.core.focal import NORMAL_TOL, TRIHEDRON_TOL, face_geometry, principal_trihedron

# The PyVista side (scene.focal, scene.mesh, scene.builders) is imported inside the functions that
# draw: face_report and the notes serve the headless ``congviz inspect`` without VTK.

#: Steps of the λ slider on each side of 0, and the largest zoom extent (face sizes) of the extent box.
LAMBDA_STEPS = 1000
MAX_EXTENT = 200.0

#: Prefix of the viewport actor names of the inspector's objects.
PREFIX = "inspect:"

#: Toggleable diagnostics: key, label, the :func:`face_geometry_scene` objects, shown by default.
DIAGNOSTICS = (
    ("lines", "congruence lines (vertices, barycenter, normal line)", ("barycenter_line", "normal_line"), True),
    ("focal_points", "focal points", ("focal_points",), True),
    ("principal", "principal directions (k1 crimson, k2 blue)", ("principal_directions",), True),
    ("torsal_planes", "torsal planes", ("torsal_planes",), False),
    ("trihedron", "principal trihedron at λ, apex line", ("apex_line",), True),
    ("planes_P", "plane P_λ (a_i + λ e_i)", ("planes_P",), False),
    ("monge_cone", "Monge cone (Fig. 6)", ("monge_cone",), False),
    ("conic", "conic of normals, lines N_λ (Fig. 7a)", ("normals_conic", "normal_lines"), False),
    ("focal_surface", "focal surface, regression curve (Fig. 2b)", ("focal_surface", "regression_curve"), False),
)
DIAGNOSTIC_KEYS = tuple(d[0] for d in DIAGNOSTICS)
DEFAULT_DIAGNOSTICS = frozenset(d[0] for d in DIAGNOSTICS if d[3])
HIGHLIGHT_COLOR = "magenta"
#: Objects drawn within :data:`NEAR_EXTENT` face sizes of the face (the lines reach the focal points).
NEAR_OBJECTS = frozenset({"torsal_planes", "monge_cone", "normals_conic", "normal_lines", "focal_surface",
                          "regression_curve"})
NEAR_EXTENT = 5.0


@dataclass
class FaceReport:
    """What the inspector shows for one face: ``values`` (name → float), the geometry ``fg``."""

    face: int
    values: dict
    fg: object  # congviz.core.focal.FaceGeometry
    method: str
    version: int
    patch: str = "face"  # the Steiner patch of ``values`` (the geometry ``fg`` is always the face's own)
    mu: float = math.nan  # the proximity μ of the optimisation
    exact: bool = False  # optimised with exact normality (the paper's normal congruence)

    @property
    def lam_max(self) -> float:
        """Range ``±lam_max`` of the λ slider: the drawn extent in units of ``|e|`` at the face."""
        e = np.asarray(self.fg.vectors, dtype=float)
        scale = max(float(np.linalg.norm(e.mean(axis=0))), 1e-12)
        from congviz.scene.focal import default_extent

        return float(default_extent(self.fg) / scale)

    def to_dict(self) -> dict:
        d = self.fg.to_dict()
        d["analysis"] = {k: _f(v) for k, v in self.values.items()}
        d["method"] = self.method
        return d


def _f(x):
    x = float(x)
    return x if math.isfinite(x) else None


class FaceReportError(ValueError):
    """The inspector cannot compute a face's geometry (one line, user-facing)."""


def face_report(analysis, face: int) -> FaceReport:
    """The inspector's numbers for ``face`` of ``analysis``; raises ``IndexError`` for a bad index."""
    mesh = analysis.mesh
    face = int(face)
    if not 0 <= face < mesh.n_faces:
        raise IndexError(f"face {face} out of range (the mesh has {mesh.n_faces} faces)")
    s = analysis.settings
    try:
        with np.errstate(all="ignore"):
            fg = face_geometry(mesh.vertices, mesh.faces, analysis.normals, face, version=s.normality)
    except (np.linalg.LinAlgError, FloatingPointError, OverflowError) as exc:  # e.g. coordinates ~1e150
        raise FaceReportError(f"face {face}: its congruence geometry cannot be computed "
                              f"({type(exc).__name__}: {exc}); the mesh's coordinates may be too large "
                              f"(bounding box {mesh.bounding_box_diagonal:.3g})") from None
    from congviz.scene.mesh import display_quantity  # round-off curvatures are shown as 0

    values = {q: float(display_quantity(analysis, q)[face])
              for q in ("H", "K", "k1", "k2", "beta", "residual", "asymmetry")}
    mu, exact = explain_notes(fg, analysis)
    return FaceReport(face=face, values=values, fg=fg, method=s.method, version=s.normality,
                      patch=getattr(analysis, "patch", "face"), mu=mu, exact=exact)


def explain_notes(fg, analysis) -> tuple[float, bool]:
    """Replace the core's terse "no principal trihedron" note of ``fg`` by :func:`trihedron_note`
    (the trade-off of the analysis' μ); returns ``(μ, exact_normality)``. Numpy only: the CLI's
    ``inspect`` uses it too."""
    s = analysis.settings
    mu = float(getattr(analysis, "regularization", math.nan))
    exact = bool(getattr(s, "exact_normality", False))
    if s.method == "congruence":
        fg.notes = [trihedron_note(fg, mu, exact) if n.startswith("no principal trihedron: Eq. 6* fails") else n
                    for n in fg.notes]
    return mu, exact


def _approximate_trihedron(fg) -> bool:
    """Eq. 6* misses :data:`~congviz.core.focal.NORMAL_TOL` but the trihedron of ``P_0`` is orthogonal
    (max |cos| ≤ :data:`~congviz.core.focal.TRIHEDRON_TOL`): an approximately normal face."""
    o = float(fg.trihedron_orthogonality)
    return (not fg.trihedron_exists and float(fg.eq6_relative) > NORMAL_TOL and math.isfinite(o)
            and o <= TRIHEDRON_TOL)


def trihedron_note(fg, mu: float, exact: bool) -> str:
    """Why a face of an optimised congruence has no principal trihedron, with the trade-off behind it:
    Prop. 3.2 needs Eq. 6* exactly (relative residual ≤ ``NORMAL_TOL``); the default proximity
    μ keeps the vectors near the input normals, so the congruence is only approximately normal."""
    rel, o = float(fg.eq6_relative), float(fg.trihedron_orthogonality)
    how = (f"the optimisation with exact normality (μ = {_g(mu, 3)}) stopped at relative {rel:.3g}" if exact else
           f"the congruence was optimised with proximity μ = {_g(mu, 3)}, which keeps the vectors close to the "
           f"input normals (better curvatures on real meshes) and so is only approximately normal")
    head = (f"Eq. 6* holds only approximately on this face (relative residual {rel:.3g}, Prop. 3.2 needs "
            f"≤ {NORMAL_TOL:.0e}): {how}.")
    if _approximate_trihedron(fg):
        why = ("on an umbilic face every plane through the normal line is torsal" if fg.umbilic else
               "the error is of the order of the residual")
        body = (f" The trihedron drawn at P_0 is nevertheless orthogonal to max |cos| = {o:.3g} ({why}), but "
                "it is not a principal trihedron for every λ.")
    elif math.isfinite(o):
        body = f" The trihedron of P_0 is not orthogonal (max |cos| = {o:.3g} between its planes)."
    else:
        body = " The line orthogonal to P_0 has no real focal planes (elliptic)."
    fix = ("" if exact else " For the paper's normal congruence tick “exact normality (paper)” in the analysis "
           "panel (CLI: --exact-normality): the normals are projected onto zero residual (on tori and open meshes "
           "the vertices move a little too, and a warning says so), and this note then gives the residual reached.")
    return head + body + fix


def _inv(k: float) -> float:
    return math.inf if k == 0 else 1.0 / k


def format_number(x, digits: int = 6) -> str:
    """``x`` with ``digits`` significant digits; ``—`` for None/NaN, ``∞`` for infinities."""
    if x is None:
        return "—"
    x = float(x)
    if math.isinf(x):
        return "∞" if x > 0 else "−∞"
    if math.isnan(x):
        return "—"
    return f"{x:.{digits}g}"


_g = format_number


def _vec(v) -> str:
    v = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(v)):
        return "undetermined"
    return "(" + ", ".join(f"{x:+.4f}" for x in v) + ")"


def report_rows(rep: FaceReport) -> list[tuple[str, str]]:
    """(label, text) rows of the panel, in order."""
    v, fg = rep.values, rep.fg
    fd = fg.focal_distances
    rows = [("face", str(rep.face)),
            ("estimate", f"congruence, version {rep.version}" if rep.method == "congruence" else rep.method)]
    for q, label in (("H", "H"), ("K", "K"), ("k1", "k1"), ("k2", "k2"), ("beta", "β (deg)"),
                     ("residual", f"residual (v{rep.version})"), ("asymmetry", "asymmetry of Λ")):
        rows.append((label, _g(v[q])))
    if rep.method != "congruence":
        rows.append(("Eq. 13 of its normals", f"H {_g(fg.H, 4)}, K {_g(fg.K, 4)}"))
    elif rep.patch != "face":  # values above are patch means; focal points etc. are the face's own
        rows.append(("this face alone (Eq. 13)", f"H {_g(fg.H, 4)}, K {_g(fg.K, 4)} (above: {rep.patch} patch)"))
    rows.append(("dir1 (k1)", _vec(fg.dir1)))
    rows.append(("dir2 (k2)", _vec(fg.dir2)))
    for i in range(2):  # λ of Eq. 3 (Prop. 4.2 compares λ with 1/k); the distance is λ·<e, n>
        rows.append((f"focal λ {i + 1}",
                     f"{_g(fd['measured'][i])}   vs 1/k{i + 1} = {_g(_inv(fg.k1 if i == 0 else fg.k2))}"
                     f"   (distance {_g(fd['distance'][i], 4)})"))
    flags = [name for name, on in (("umbilic", fg.umbilic), ("parabolic", fg.parabolic),
                                   ("e_i dependent", fg.e_dependent), ("complex eigenvalues", fg.complex_eigen)) if on]
    rows.append(("flags", ", ".join(flags) if flags else "none"))
    rows.append(("focal line kind", f"{fg.line_kind} (torsal {fg.torsal_kind})"))
    if fg.trihedron_exists:
        tri = "exists (Eq. 6* holds)"
    elif _approximate_trihedron(fg):
        tri = (f"approximate only: Eq. 6* to relative {fg.eq6_relative:.2g} (see the note), "
               f"max |cos| {_g(fg.trihedron_orthogonality, 2)}")
    else:
        tri = f"no (Eq. 6* relative {fg.eq6_relative:.2g}, max |cos| {_g(fg.trihedron_orthogonality, 3)})"
    rows.append(("principal trihedron", tri))
    if fg.apex_line_straightness is not None:
        rows.append(("apex line", f"straightness {_g(fg.apex_line_straightness, 3)} face sizes"))
    return rows


# ----------------------------------------------------------------------------- scene (GUI thread)
def _lift(fg) -> np.ndarray:
    n = np.asarray(fg.normal, dtype=float)
    return 0.02 * float(fg.size) * n


def trihedron_at(fg, lam: float):
    """The trihedron of ``P_λ`` of the face (:func:`congviz.core.focal.principal_trihedron`)."""
    return principal_trihedron(fg.corners, fg.vectors, float(lam))


def inspector_scene(rep: FaceReport, lam: float = 0.0, show=DEFAULT_DIAGNOSTICS, extent: float | None = None) -> dict:
    """``name -> (dataset, add_mesh style)`` of the inspected face; names start with :data:`PREFIX`.

    ``show``: keys of :data:`DIAGNOSTICS`; ``extent``: half size of the drawn objects in face sizes
    (None: :func:`~congviz.scene.focal.default_extent`); ``lam``: the λ of the trihedron and of ``P_λ``.
    """
    import pyvista as pv

    from congviz.scene.builders import spheres, square
    from congviz.scene.focal import default_extent, face_geometry_scene
    from congviz.scene.mesh import segments_polydata

    fg = rep.fg
    L = float(fg.size)
    h = default_extent(fg) if not extent else float(extent) * L
    show = set(show)
    out: dict = {}
    a = np.asarray(fg.corners, dtype=float) + _lift(fg)
    hl = pv.PolyData(a, faces=np.array([3, 0, 1, 2]))
    out["highlight"] = (hl, {"color": HIGHLIGHT_COLOR, "opacity": 0.55, "reset_camera": False})
    ring = pv.PolyData(np.vstack([a, a[:1]]), lines=np.array([4, 0, 1, 2, 3]))
    out["outline"] = (ring, {"color": HIGHLIGHT_COLOR, "line_width": 5, "reset_camera": False})
    include = [name for key, _, names, _ in DIAGNOSTICS if key in show for name in names]
    # lines reach the focal points; planes, cones and surfaces stay near the face
    near = [name for name in include if name in NEAR_OBJECTS]
    far = [name for name in include if name not in NEAR_OBJECTS]
    lams = np.array([float(lam)])
    for names, ext in ((far, h), (near, min(h, NEAR_EXTENT * L))):
        if names:
            for name, (ds, style) in face_geometry_scene(fg, extent=ext, lams=lams, include=names).items():
                out[name] = (ds, {**style, "reset_camera": False})
    if "lines" in show:
        c, e = np.asarray(fg.corners, dtype=float), np.asarray(fg.vectors, dtype=float)
        eu = e / np.maximum(np.linalg.norm(e, axis=1, keepdims=True), 1e-300)
        out["vertex_lines"] = (segments_polydata(c - h * eu, c + h * eu),
                               {"color": "dimgray", "line_width": 2, "reset_camera": False})
    if "focal_points" in out:
        pts = [p for _, p in fg.focal_points if p is not None]
        out["focal_points"] = (spheres(pts, 0.15 * L), {**out["focal_points"][1]})
    if "trihedron" in show:
        tri = trihedron_at(fg, lam)
        if np.all(np.isfinite(tri.apex)):
            out["trihedron_apex"] = (spheres([tri.apex], 0.07 * L),
                                     {"color": "black", "smooth_shading": True, "reset_camera": False})
            normals = [n for n in np.asarray(tri.plane_normals) if np.all(np.isfinite(n))]
            if normals:
                sq = square(tri.apex, normals[0], 1.5 * L)
                for n in normals[1:]:
                    sq = sq.merge(square(tri.apex, n, 1.5 * L))
                out["trihedron"] = (sq, {"color": "gold", "opacity": 0.45, "show_edges": True,
                                         "reset_camera": False})
    return {PREFIX + k: v for k, v in out.items()}


def face_view(rep: FaceReport, direction=None, extent: float | None = None) -> dict:
    """A camera looking at the face from its front side: ``{position, focal_point, view_up, radius}``.

    ``direction`` (unit, from the face towards the camera) is kept when it looks at the front of the
    face; otherwise the face normal tilted towards ``dir1`` (so lines along the normal stay visible).
    """
    from congviz.scene.focal import default_extent

    fg = rep.fg
    L = float(fg.size)
    bary = np.asarray(fg.corners, dtype=float).mean(axis=0)
    n = np.asarray(fg.normal, dtype=float)
    h = default_extent(fg) if not extent else float(extent) * L
    # centred on the face, out to the nearer focal point of those within the drawn extent
    dist = [float(np.linalg.norm(np.asarray(p) - bary)) for _, p in fg.focal_points if p is not None]
    dist = [x for x in dist if x <= h]
    c = bary
    radius = float(np.clip(0.8 * min(dist) + 2.0 * L if dist else 4.0 * L, 4.0 * L, 15.0 * L))
    d = None if direction is None else np.asarray(direction, dtype=float)
    if d is None or not np.all(np.isfinite(d)) or not 0.2 < float(d @ n) < 0.8:
        t = np.asarray(fg.dir1, dtype=float)
        if not np.all(np.isfinite(t)):
            t = np.asarray(fg.corners[1] - fg.corners[0], dtype=float)
        t = t - (t @ n) * n
        t /= max(float(np.linalg.norm(t)), 1e-300)
        d = 0.6 * n + t  # from the side: lines along the normal run up the screen
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    up = np.cross(d, np.cross(n, d)) if abs(float(d @ n)) < 0.999 else np.asarray(fg.corners[1] - fg.corners[0])
    up = up / max(float(np.linalg.norm(up)), 1e-300)
    return {"position": c + 3.7 * radius * d, "focal_point": c, "view_up": up, "radius": radius}


# ----------------------------------------------------------------------------- the panel
