"""PyVista objects of the face lab (:mod:`congviz.core.lab`): one face's congruence, Sect. 2-3.

Usable from a notebook::

    import pyvista as pv
    pl = pv.Plotter()
    LabScene(pl).update(LabState.from_preset("v2-normal", visible=("planes_P", "trihedron", "monge_cone")))
    pl.show()

:func:`lab_objects` returns ``{name: (dataset, add_mesh style)}`` for the visible objects of a
:class:`~congviz.core.lab.LabState`; :func:`lab_annotations` the text labels (focal points at
infinity are labelled as such); :class:`LabScene` keeps the actors in a plotter and updates their
datasets in place (dragging does not rebuild actors; the λ-independent objects are cached per face,
so the λ slider recomputes only what depends on λ); :func:`render_state` renders a state
off-screen to a PNG (``congviz lab --state FILE.json --out FILE.png``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np
import pyvista as pv

from congviz.core import focal as fc
from congviz.core import vec
from congviz.core.atomic import atomic_write
from congviz.core.lab import LabState, line_uv, principal_trihedron
from congviz.scene import focal_samplers as fs
from congviz.scene.builders import grid_surface, polydata, polylines, triangles
from congviz.scene.focal import normal_line_segments as normal_segments
from congviz.scene.focal import plane_normal_lines
from congviz.scene.render import make_plotter, write_png

PREFIX = "lab:"
COLORS = {
    "face": "white",
    "vectors": "dimgray",
    "vector_lines": "darkgray",
    "planes_P": "lightsteelblue",
    "barycenter_line": "royalblue",
    "normal_lines": "green",
    "focal_points": "red",
    "torsal_planes": "orange",
    "focal_sheet_1": "tomato",
    "focal_sheet_2": "gold",
    "regression_curve": "black",
    "regression_parabola": "purple",
    "trihedron": "goldenrod",
    "apex": "black",
    "apex_line": "blue",
    "trihedron_surface_1": "mediumseagreen",
    "trihedron_surface_2": "orchid",
    "trihedron_surface_3": "darkorange",
    "trihedron_rulings_1": "seagreen",
    "trihedron_rulings_2": "darkorchid",
    "trihedron_rulings_3": "chocolate",
    "monge_cone": "khaki",
    "normals_conic": "red",
    "conic_lines": "limegreen",
}
#: every dataset name :func:`lab_objects` can return (the app creates one actor per name)
OBJECT_NAMES = ("face", "vectors", "vector_lines", "planes_P", "barycenter_line", "normal_lines", "apex",
                "focal_points", "torsal_planes", "focal_sheet_1", "focal_sheet_2", "regression_curve",
                "regression_parabola", "trihedron", "apex_line", "trihedron_surface_1", "trihedron_surface_2",
                "trihedron_surface_3", "trihedron_rulings_1", "trihedron_rulings_2", "trihedron_rulings_3",
                "monge_cone",
                "normals_conic", "conic_lines")


#: the ruled surfaces of the trihedron edges (Fig. 7b): rulings of ±RULED_HALF face sizes about the
#: apex, apexes within RULED_RADIUS face sizes of the barycenter, RULED_SAMPLES rulings per edge
#: family (half while dragging), every RULING_EVERY-th drawn as a line
RULED_HALF = 0.8
RULED_ANGLE = 0.8  #: λ = S·tan(t), |t| ≤ RULED_ANGLE (S: the face's λ scale)
RULED_RADIUS = 1.5
RULED_SAMPLES = 64
RULING_EVERY = 8
#: while dragging: rulings per edge family (a quarter: the strip wireframes are ~2 ms of a drag frame's
#: render), every RULING_EVERY · DRAG_RULED_SAMPLES / RULED_SAMPLES-th drawn as a line (as many
#: drawn rulings as in full detail)
DRAG_RULED_SAMPLES = 16
#: the dense λ samples of the ruled surfaces (resampled to the rulings drawn), in full detail and dragging
RULED_LAMBDAS, DRAG_RULED_LAMBDAS = 801, 121
#: the Monge cone's rulings and rings, in full detail and while dragging (its wireframe is the
#: costliest drag object to draw on software OpenGL)
MONGE_RULINGS, MONGE_RINGS = 96, 9
DRAG_MONGE_RULINGS, DRAG_MONGE_RINGS = 24, 4


def _unit(x):
    x = np.asarray(x, dtype=float)
    return x / max(float(np.linalg.norm(x)), 1e-300)


def _sphere_template(theta: int, phi: int):
    s = pv.Sphere(radius=1.0, theta_resolution=theta, phi_resolution=phi)
    return np.asarray(s.points, dtype=float), np.asarray(s.faces).reshape(-1, 4)


#: the unit sphere of the small spheres: full detail, and while dragging (q = 2) a coarser one
_SPHERES = {1: _sphere_template(14, 10), 2: _sphere_template(9, 7)}


def _spheres(points, radius, q: int = 1) -> pv.PolyData:
    """Small spheres at ``points`` from one template (numpy only: dragging rebuilds them often)."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    if len(points) == 0:
        return pv.PolyData()
    tpts, tfaces = _SPHERES[q]
    n = len(tpts)
    pts = (points[:, None, :] + radius * tpts[None]).reshape(-1, 3)
    f = tfaces.copy()[None].repeat(len(points), 0)
    f[:, :, 1:] += (n * np.arange(len(points)))[:, None, None]
    # while dragging the exact point normals come along (the unit template's points: no normals
    # filter, ~0.6 ms a sphere set, in the drag frame); in full detail the scene computes them as before
    normals = np.tile(tpts / np.linalg.norm(tpts, axis=1, keepdims=True), (len(points), 1)) if q != 1 else None
    return polydata(pts, faces=f.ravel(), normals=normals)


def _squares(centers, normals, size) -> pv.PolyData:
    """Squares of side ``size`` centred at ``centers`` and orthogonal to ``normals`` (numpy only)."""
    c = np.asarray(centers, dtype=float).reshape(-1, 3)
    n = np.asarray(normals, dtype=float).reshape(-1, 3)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    ref = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    t1 = vec.cross(n, ref)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = vec.cross(n, t1)
    h = 0.5 * size
    corners = np.stack([c - h * t1 - h * t2, c + h * t1 - h * t2, c + h * t1 + h * t2, c - h * t1 + h * t2], axis=1)
    faces = np.c_[np.full(len(c), 4), np.arange(4 * len(c)).reshape(-1, 4)].ravel()
    return polydata(corners.reshape(-1, 3), faces=faces)


def _lines(pairs) -> pv.PolyData:
    return polylines([np.asarray(p, dtype=float) for p in pairs])


def face_size(state: LabState) -> float:
    return float(fc.face_parametrization(state.a, state.e).size)


def _chosen_line(state: LabState):
    a, e = np.asarray(state.a, float), np.asarray(state.e, float)
    u, v, ok = line_uv(a, e, float(state.lam), state.line)
    return u, v, ok, fc.reference_point(a, e, u, v), fc.line_direction(a, e, u, v)


def _trihedron_edges(tri) -> np.ndarray:
    """The three edges of a trihedron (rows): the intersections of its planes, pairwise."""
    n = np.asarray(tri.plane_normals, dtype=float)
    return np.stack([_unit(vec.cross(n[1], n[2])), _unit(vec.cross(n[0], n[2])), _unit(vec.cross(n[0], n[1]))])


def trihedron_surfaces(a, e, lams, half, normal=None, torsal=None):
    """Grids ``(n_λ, 2, 3)`` of the ruled surfaces swept by the three edges of the trihedra of ``P_λ``
    (Fig. 7b; their union is the quartic ruled surface of Prop. 3.3), vectorised over λ. Edge order
    and signs are kept continuous in λ; returns a list of three grids (NaN rows: no trihedron).
    ``normal``: ``(n_λ, N_λ)`` at ``lams`` (:func:`~congviz.scene.focal.plane_normal_lines`) and
    ``torsal``: the torsal directions of the ``N_λ`` at ``λ`` when the caller has them already."""
    a, e = np.asarray(a, dtype=float), np.asarray(e, dtype=float)
    lams = np.asarray(lams, dtype=float)
    if normal is None:
        n = fc.plane_normal(a, e, lams)
        nl = fc.normal_line(a, e, n)
    else:
        n, nl = normal
    td = fc.torsal_directions(a, e, nl.u, nl.v, lam_ref=lams) if torsal is None else torsal
    apex = fc.congruence_point(a, e, nl.u, nl.v, lams)
    pn = np.concatenate([(n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300))[:, None],
                         td.plane_normals], axis=1)  # (n_λ, 3 planes, 3)
    ok = np.asarray(nl.valid) & np.all(np.isfinite(pn), axis=(1, 2))
    d = np.stack([vec.cross(pn[:, 1], pn[:, 2]), vec.cross(pn[:, 0], pn[:, 2]), vec.cross(pn[:, 0], pn[:, 1])], axis=1)
    d = d / np.maximum(np.linalg.norm(d, axis=2, keepdims=True), 1e-300)
    idx = np.flatnonzero(ok)
    if len(idx) > 1:
        # the two edges in P_λ may swap from one λ to the next: swap back where that keeps each edge
        # closer to its predecessor (a running parity), then flip signs to agree with it (a running product)
        D = d[idx]
        p, c = D[:-1], D[1:]
        dot = lambda x, y: np.abs(np.einsum("ij,ij->i", x, y))  # noqa: E731
        swap = dot(c[:, 1], p[:, 2]) + dot(c[:, 2], p[:, 1]) > dot(c[:, 1], p[:, 1]) + dot(c[:, 2], p[:, 2])
        par = np.concatenate([[False], np.logical_xor.accumulate(swap)])
        D[par] = D[par][:, [0, 2, 1]]
        sign = np.where(np.einsum("kij,kij->ki", D[1:], D[:-1]) < 0, -1.0, 1.0)
        D *= np.concatenate([np.ones((1, 3)), np.cumprod(sign, axis=0)])[:, :, None]
        d[idx] = D
    out = []
    for q in range(3):
        g = np.stack([apex - half * d[:, q], apex + half * d[:, q]], axis=1)
        out.append(np.where(ok[:, None, None], g, np.nan))
    return out


def resample_rulings(grid, center, radius, n, scale, max_turn_deg=20.0):
    """Pick ``n`` rulings of an ``(m, 2, 3)`` grid (a dense sampling in λ) evenly spaced along the
    surface, over the rulings whose midpoint lies in the ball ``(center, radius)``: by the arc length
    of the ruling's farther-moving end point (in ``scale`` units), so that a fan (the apex nearly still,
    the ruling turning: near the focal points) gets as few rulings per length of its rim as a strip
    that translates. Returns the chosen rulings ``(k, 2, 3)`` and ``joined`` (k−1 booleans:
    consecutive rulings belong to one strip)."""
    return resample_rulings_families([grid], center, radius, n, scale, max_turn_deg)[0]


def resample_rulings_families(grids, center, radius, n, scale, max_turn_deg=20.0):
    """:func:`resample_rulings` of several ``(m, 2, 3)`` grids of one length at once (the three edge
    families of :func:`trihedron_surfaces`): the dense per-ruling arithmetic runs once over the stacked
    grids, element by element as for each grid alone (the same numbers); only the picks are per grid.
    Returns a list of ``(rulings, joined)``."""
    g = np.asarray(grids, dtype=float)  # (families, m, 2, 3)
    ok = np.all(np.isfinite(g), axis=(2, 3))
    gz = np.nan_to_num(g)
    mid = 0.5 * (gz[:, :, 0] + gz[:, :, 1])
    ok &= vec.norm(mid - center) <= radius
    d = gz[:, :, 1] - gz[:, :, 0]
    d = d / np.maximum(vec.norm(d)[..., None], 1e-300)
    turn = np.arccos(np.clip(np.abs(np.einsum("fij,fij->fi", d[:, :-1], d[:, 1:])), 0.0, 1.0))
    # the displacement of the end point that moves most (the two ends: apex ± half d)
    step = np.max(vec.norm(gz[:, 1:] - gz[:, :-1]), axis=2) / scale
    link = ok[:, :-1] & ok[:, 1:] & (turn <= math.radians(max_turn_deg)) & (step <= 1.0)  # no jumps across gaps
    s = np.concatenate([np.zeros((len(g), 1)), np.cumsum(np.where(link, step, 0.0), axis=1)], axis=1)
    bad = np.concatenate([np.zeros((len(g), 1), dtype=np.intp), np.cumsum(~link, axis=1)], axis=1)
    out = []
    for f in range(len(g)):
        idx = np.flatnonzero(ok[f])
        sf = s[f]
        if len(idx) < 2 or sf[idx[-1]] <= 0:
            out.append((np.zeros((0, 2, 3)), np.zeros(0, dtype=bool)))
            continue
        targets = np.linspace(sf[idx[0]], sf[idx[-1]], n)
        pick = idx[np.clip(np.searchsorted(sf[idx], targets), 0, len(idx) - 1)]
        pick = np.unique(pick)
        # two picks are joined when every dense step between them is a link
        out.append((gz[f][pick], bad[f][pick[1:]] == bad[f][pick[:-1]]))
    return out


def _ruled_strip(rulings, joined) -> pv.PolyData:
    """The strip between consecutive joined rulings ``(k, 2, 3)``. Where the family fans out (near the
    focal points) two consecutive rulings cross: one quad per pair would be a self-overlapping "bow
    tie" whose two triangles cover each other (drawn as a dark seam at every ruling of a translucent
    strip), so such a pair is cut at its closest points into two quads that are nearly triangles."""
    return _ruled_strips([(rulings, joined)])[0]


def _ruled_strips(families) -> list:
    """:func:`_ruled_strip` of several ``(rulings, joined)`` at once: the closest-point arithmetic runs
    once over all families' consecutive pairs (element by element: the same numbers)."""
    pairs = [np.flatnonzero(joined) for _, joined in families]
    counts = [len(i) for i in pairs]
    if sum(counts) == 0:
        return [pv.PolyData() for _ in families]
    r0 = np.concatenate([r[i] for (r, _), i in zip(families, pairs, strict=True) if len(i)])
    r1 = np.concatenate([r[i + 1] for (r, _), i in zip(families, pairs, strict=True) if len(i)])
    p0, p1, q0, q1 = r0[:, 0], r0[:, 1], r1[:, 0], r1[:, 1]
    d, f, r = p1 - p0, q1 - q0, p0 - q0
    # closest points p0 + t d, q0 + s f of the two lines (t, s in [0, 1] on the drawn rulings)
    a, b, c = np.einsum("ij,ij->i", d, d), np.einsum("ij,ij->i", d, f), np.einsum("ij,ij->i", f, f)
    g, h = np.einsum("ij,ij->i", d, r), np.einsum("ij,ij->i", f, r)
    den = a * c - b * b
    ok = den > 1e-12 * a * c
    den = np.where(ok, den, 1.0)
    t, u = (b * h - c * g) / den, (a * h - b * g) / den
    cut = ok & (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)
    pc, qc = p0 + t[:, None] * d, q0 + u[:, None] * f
    whole = np.stack([p0, p1, q1, q0], axis=1)
    first = np.stack([p0, pc, qc, q0], axis=1)
    second = np.stack([pc, p1, q1, qc], axis=1)
    out, at = [], 0
    for k in counts:
        if k == 0:
            out.append(pv.PolyData())
            continue
        sl_, cf = slice(at, at + k), cut[at:at + k]
        at += k
        quads = np.concatenate([whole[sl_][~cf], first[sl_][cf], second[sl_][cf]])  # (n, 4, 3)
        n = len(quads)
        faces = np.c_[np.full(n, 4), np.arange(4 * n).reshape(n, 4)].ravel()
        out.append(polydata(quads.reshape(-1, 3), faces=faces))
    return out


#: objects that depend on the face (a_i, e_i) only, not on λ: cached, so that moving the λ slider
#: recomputes only P_λ, N_λ, the trihedron, r_λ and the Monge cone's position
STATIC_KEYS = frozenset({"vectors", "barycenter_line", "focal_surface", "apex_line", "trihedron_surface",
                         "normals_conic"})


class _Put(dict):
    """``{name: (dataset, style)}``, with :meth:`put` skipping empty datasets and filling in the colour."""

    def put(self, name, ds, **style):
        if ds is not None and ds.n_points > 0:
            style.setdefault("color", COLORS.get(name, "gray"))
            self[name] = (ds, style)


def _line_objects(out: _Put, a, e, u, v, ok, foot, d, vis, L, h, q: int = 1, torsal=None) -> None:
    """Focal points and torsal planes of the chosen line ``L(u, v)`` (foot ``foot``, direction ``d``);
    ``torsal``: its :func:`~congviz.core.focal.torsal_directions` when the caller has them already."""
    bary = a.mean(axis=0)
    fr = fc.focal_points(a, e, u, v) if ok and vis & {"focal_points", "torsal_planes"} else None
    if "focal_points" in vis and ok:
        pts = [fr.points[q] for q in range(2) if bool(fr.finite[q]) and np.linalg.norm(fr.points[q] - bary) < 50 * L]
        if pts:
            out.put("focal_points", _spheres(pts, 0.07 * L, q), smooth_shading=True)
    if "torsal_planes" in vis and ok:
        td = fc.torsal_directions(a, e, u, v) if torsal is None else torsal
        fin = [float(x) for x in fr.lam[np.asarray(fr.finite)]] if bool(np.any(fr.real)) else []
        # squares of 3 face sizes through the line, centred between the face and its nearer focal point
        near = min(fin, key=abs) if fin else 0.0
        mid = foot + (0.5 * near if abs(near) * np.linalg.norm(d) < h else 0.0) * d
        ns = [n for n in td.plane_normals if np.all(np.isfinite(n))]
        if ns:
            out.put("torsal_planes", _squares([mid] * len(ns), ns, 3.0 * L), opacity=0.3, show_edges=True,
                    edge_color="darkorange")


def _split_rows(td, k):
    """A batched :class:`~congviz.core.focal.TorsalDirections` of ``k + 1`` lines as the first ``k`` and
    the last one (shaped as a call for that one line)."""
    fields = [f.name for f in dataclasses.fields(td)]
    return (type(td)(**{f: getattr(td, f)[:k] for f in fields}), type(td)(**{f: getattr(td, f)[k] for f in fields}))


@functools.lru_cache(maxsize=4)
def _static_objects(a_bytes: bytes, e_bytes: bytes, extent: float, q: int, vis: frozenset) -> _Put:
    """The λ-independent objects (:data:`STATIC_KEYS`, and the barycenter line's focal points and
    torsal planes) of the face; cached on the face's bytes (callers must not modify the datasets)."""
    a = np.frombuffer(a_bytes, dtype=float).reshape(3, 3)
    e = np.frombuffer(e_bytes, dtype=float).reshape(3, 3)
    p = fc.face_parametrization(a, e)
    L, S = float(p.size), float(p.lam_scale)
    h = extent * L
    bary = a.mean(axis=0)
    out = _Put()
    out.put("face", triangles(a[None]), show_edges=True, line_width=2, opacity=1.0)
    if "vectors" in vis:
        out.put("vectors", _lines([[a[i], a[i] + e[i]] for i in range(3)]), line_width=5)
        out.put("vector_lines", _lines([[a[i] - h * _unit(e[i]), a[i] + h * _unit(e[i])] for i in range(3)]),
                line_width=1)
    eb = fc.line_direction(a, e, 1 / 3, 1 / 3)
    if "barycenter_line" in vis:
        out.put("barycenter_line", _lines([[bary - h * _unit(eb), bary + h * _unit(eb)]]), line_width=3)
    ball = (bary, 1.5 * h)
    # the lines N_λ of the apex line, the ruled surfaces, the conic and its lines N_λ at their own λ,
    # from one batched call (row by row the same numbers as a call each)
    lam_sets = {}
    if "apex_line" in vis:
        lam_sets["apex_line"] = fc.apex_line_lams(a, e)
    if "trihedron_surface" in vis:
        n_lam = RULED_LAMBDAS if q == 1 else DRAG_RULED_LAMBDAS
        lam_sets["trihedron_surface"] = S * np.tan(np.linspace(-RULED_ANGLE, RULED_ANGLE, n_lam))
    if "normals_conic" in vis:
        lam_sets["normals_conic"] = fs.normals_conic_lams(a, e, 400 // q)
        lam_sets["conic_lines"] = S * np.linspace(-1.2, 1.2, 9)
    nls = dict(zip(lam_sets, plane_normal_lines(a, e, list(lam_sets.values())), strict=True)) if lam_sets else {}
    # the barycenter line's torsal directions and those of the ruled surfaces' N_λ in one batched call too
    torsal = {}
    if "barycenter" in vis and "torsal_planes" in vis and "trihedron_surface" in vis:
        nl_t = nls["trihedron_surface"][1]
        td = fc.torsal_directions(a, e, np.append(nl_t.u, 1 / 3), np.append(nl_t.v, 1 / 3),
                                  lam_ref=np.append(lam_sets["trihedron_surface"], 0.0))
        torsal = dict(zip(("trihedron_surface", "barycenter"), _split_rows(td, len(nl_t.u)), strict=True))
    if "barycenter" in vis:  # the chosen line is the barycenter line
        _line_objects(out, a, e, 1 / 3, 1 / 3, True, bary, eb, vis, L, h, q, torsal.get("barycenter"))
    lam_span = max(2.0 * h / max(float(p.e_scale), 1e-300), 2 * S)
    if "focal_surface" in vis:
        # F = the tangent surface of r (fs.focal_surface's grid) and r itself, from one batched
        # fs.regression_curve call (row by row the same numbers as two)
        n_f = 90 // q
        r_all, t_all, ok_all = fs.regression_curve(a, e, np.r_[np.linspace(-lam_span, lam_span, n_f),
                                                             np.linspace(-lam_span, lam_span, 300 // q)])
        s_ = np.linspace(-h, h, 15 if q == 1 else 9)
        grid = r_all[:n_f, None, :] + s_[None, :, None] * t_all[:n_f, None, :]
        mid = grid.shape[1] // 2
        out.put("focal_sheet_1", grid_surface(grid[:, mid:], ball), opacity=0.55, smooth_shading=True)
        out.put("focal_sheet_2", grid_surface(grid[:, : mid + 1], ball), opacity=0.55, smooth_shading=True)
        r, okr = r_all[n_f:], ok_all[n_f:]
        out.put("regression_curve", polylines(fs.segments(np.nan_to_num(r), okr, *ball)), line_width=4)
    if "apex_line" in vis:
        al = fc.apex_line(a, e, normal=nls["apex_line"])
        if al is not None:
            out.put("apex_line", _lines([[al.point - h * al.direction, al.point + h * al.direction]]), line_width=3)
    if "trihedron_surface" in vis:
        # dense in λ (the apex moves cubically along the apex line), then resampled evenly along each
        # edge's surface and clipped to a ball of RULED_RADIUS face sizes: a translucent strip per edge
        # family in one colour, every RULING_EVERY-th ruling drawn as a line over it
        grids = trihedron_surfaces(a, e, lam_sets["trihedron_surface"], RULED_HALF * L, nls["trihedron_surface"],
                                   torsal.get("trihedron_surface"))
        n_rul = RULED_SAMPLES if q == 1 else DRAG_RULED_SAMPLES
        every = max(1, RULING_EVERY * n_rul // RULED_SAMPLES)
        fam = resample_rulings_families(grids, bary, RULED_RADIUS * L, n_rul, L)
        for k, ((rul, _), strip) in enumerate(zip(fam, _ruled_strips(fam), strict=True)):
            out.put(f"trihedron_surface_{k + 1}", strip, opacity=0.22)
            out.put(f"trihedron_rulings_{k + 1}", _lines(rul[::every]), line_width=2)
    if "normals_conic" in vis:
        _, _, _, segs = fs.normals_conic(a, e, n_samples=400 // q, radius=h, normal=nls["normals_conic"])
        out.put("normals_conic", polylines(segs), line_width=4)
        out.put("conic_lines", polylines(normal_segments(a, e, lam_sets["conic_lines"], bary, h,
                                                          nls["conic_lines"])), line_width=2)
    return out


def lab_objects(state: LabState, coarse: bool = False) -> dict:
    """``{name: (dataset, style)}`` of the visible objects of ``state`` (names of :data:`OBJECT_NAMES`);
    ``coarse``: fewer samples on the sampled curves and surfaces (while dragging). The λ-independent
    datasets are shared between calls with the same face (do not modify them)."""
    q = 2 if coarse else 1  # sampling divisor
    a = np.ascontiguousarray(state.a, dtype=float)
    e = np.ascontiguousarray(state.e, dtype=float)
    lam = float(state.lam)
    vis = set(state.visible)
    static = (vis & STATIC_KEYS) | ({"barycenter", *(vis & {"focal_points", "torsal_planes"})}
                                    if state.line == "barycenter" else set())
    out = _Put(_static_objects(a.tobytes(), e.tobytes(), float(state.extent), q, frozenset(static)))
    p = fc.face_parametrization(a, e)
    L = float(p.size)
    h = float(state.extent) * L
    bary = a.mean(axis=0)
    if "planes_P" in vis:
        out.put("planes_P", triangles(fc.plane_vertices(a, e, lam)[None]), opacity=0.45, show_edges=True,
                edge_color="steelblue", line_width=2)
    tri = principal_trihedron(a, e, lam) if vis & {"normal_lines", "trihedron", "monge_cone"} else None
    if "normal_lines" in vis and tri is not None and np.all(np.isfinite(tri.apex)):
        d = _unit(tri.line_direction)
        out.put("normal_lines", _lines([[tri.apex - h * d, tri.apex + h * d]]), line_width=4)
        out.put("apex", _spheres([tri.apex], 0.045 * L, q), smooth_shading=True)
    if state.line != "barycenter":
        u, v, ok, foot, d = _chosen_line(state)
        _line_objects(out, a, e, u, v, ok, foot, d, vis, L, h, q)
    if "regression_parabola" in vis:
        _, _, segs = fs.regression_parabola(a, e, lam, radius=h)
        out.put("regression_parabola", polylines(segs), line_width=4)
    if "trihedron" in vis and tri is not None and tri.valid and np.all(np.isfinite(tri.plane_normals)):
        out.put("trihedron", _squares([tri.apex] * 3, tri.plane_normals, 1.2 * L), opacity=0.45, show_edges=True)
    if "monge_cone" in vis:
        # while dragging a quarter of the rulings and four rings: its wireframe is the costliest drag
        # object to draw on software OpenGL (~4 ms of ~20 at 48 × 9, ~1.5 ms at 32 × 5)
        mc = fs.monge_cone(a, e, n_rulings=MONGE_RULINGS if q == 1 else DRAG_MONGE_RULINGS)
        if not mc.degenerate:
            at = tri.apex if (tri is not None and tri.valid) else bary
            grid = mc.surface(at, 0.8 * h, n_s=MONGE_RINGS if q == 1 else DRAG_MONGE_RINGS)
            out.put("monge_cone", grid_surface(grid), opacity=0.45, smooth_shading=True)
    return dict(out)


def lab_annotations(state: LabState) -> list:
    """``[(point, text)]``: the focal points on the chosen line, those at infinity labelled "at infinity"
    (placed at the end of the drawn line in their direction)."""
    if "focal_points" not in set(state.visible):
        return []
    a, e = np.asarray(state.a, dtype=float), np.asarray(state.e, dtype=float)
    u, v, ok, foot, d = _chosen_line(state)
    if not ok:
        return []
    L = face_size(state)
    h = float(state.extent) * L
    fr = fc.focal_points(a, e, u, v)
    out = []
    if not bool(np.any(fr.real)):
        return [(foot + 0.5 * h * _unit(d), "no real focal points (elliptic line)")]
    seen = []
    for q in range(2):
        if not bool(fr.real[q]):
            continue
        lq = float(fr.lam[q])
        if math.isinf(lq):  # at the end of the drawn part of the line, in the view
            out.append((foot + math.copysign(1.0, lq) * min(h, 1.2 * L) * _unit(d),
                        "focal point at infinity, this way"))
        elif not any(abs(lq - s) <= 1e-9 * max(1.0, abs(lq)) for s in seen):
            double = int(fr.kind) == fc.PARABOLIC
            out.append((fr.points[q], f"F{q + 1}: λ = {lq:.3g}" + (" (double)" if double else "")))
        seen.append(lq)
    return out


@functools.lru_cache(maxsize=1)
def greek_font() -> str | None:
    """A TrueType font with Greek letters for the 3D labels (VTK's own Arial/Courier/Times have none and
    draw "λ" as a box): matplotlib's DejaVu Sans; None if it cannot be found."""
    try:
        import matplotlib
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        return None
    path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSans.ttf"
    return str(path) if path.is_file() else None


def label_text(text: str) -> str:
    """``text`` as the 3D labels can draw it: Greek spelled out only when no font has it."""
    if greek_font() is not None:
        return text
    for g, name in (("λ", "lambda"), ("κ", "kappa"), ("μ", "mu")):
        text = text.replace(g, name)
    return text


def default_camera(state: LabState) -> dict:
    """A view from the front-left side of the face, the face normal pointing up the screen."""
    a, e = np.asarray(state.a, dtype=float), np.asarray(state.e, dtype=float)
    L = face_size(state)
    n = _unit(vec.cross(a[1] - a[0], a[2] - a[0]))
    eb = fc.line_direction(a, e, 1 / 3, 1 / 3)
    if float(eb @ n) < 0:
        n = -n
    t = _unit(a[1] - a[0])
    w = vec.cross(n, t)
    c = a.mean(axis=0)
    fr = fc.barycenter_focal_points(a, e)
    fin = [float(x) for x in fr.lam[np.asarray(fr.finite)] if abs(float(x)) * float(np.linalg.norm(eb)) < 3 * L]
    if fin:  # centre between the face and its nearer focal points
        c = c + 0.5 * float(np.mean(fin)) * eb
    d = _unit(0.35 * n - 0.8 * w + 0.45 * t)
    r = max(1.5 * L, 0.9 * (abs(float(np.mean(fin))) * float(np.linalg.norm(eb)) if fin else 1.5 * L))
    return {"position": (c + 5.0 * r * d).tolist(), "focal_point": c.tolist(),
            "view_up": _unit(n - (n @ d) * d).tolist()}


def parabola_lambda(a, e, lam_range: float = 3.0, n: int = 601, spread: float = 3.0) -> float | None:
    """A λ in ``[−lam_range, lam_range]`` whose regression parabola ``r_λ`` (Fig. 2a) shows its vertex
    region near the triangle of ``P_λ``. ``T_λ = r(λ)`` (where ``r_λ`` touches the cubic ``r``) is
    nearest to the barycenter ``x(1/3, 1/3, λ)`` at some λ*, between the focal points, where ``r_λ`` is
    a narrow hairpin and ``P_λ``'s triangle nearly degenerate; from λ* towards λ = 0 the first λ with
    ``|T_λ − x(1/3, 1/3, λ)| ≥ spread`` face sizes (λ* itself if it is already that far; far from
    there ``r_λ`` is almost straight near the face). None when the face has no regression curve
    (umbilic, cylinder)."""
    a, e = np.asarray(a, dtype=float), np.asarray(e, dtype=float)
    lams = np.linspace(-lam_range, lam_range, n)
    T, _, ok = fs.regression_curve(a, e, lams)
    if not np.any(ok):
        return None
    L = float(fc.face_parametrization(a, e).size)
    d = np.linalg.norm(np.nan_to_num(T) - fc.congruence_point(a, e, 1 / 3, 1 / 3, lams), axis=1) / L
    d = np.where(ok, d, np.inf)
    i = int(np.argmin(d))
    step = 1 if lams[i] < 0 else -1
    j = i
    while 0 <= j + step < n and d[j] < spread and (lams[j + step] <= 0 if step > 0 else lams[j + step] >= 0):
        j += step
    return float(lams[j])


def fit_camera(cam: dict, points, view_angle: float = 30.0, margin: float = 1.1, aspect: float = 0.75) -> dict:
    """``cam``'s direction and view-up, moved so that the ball around ``points`` (centre: their
    bounding box's centre) fits the view: ``view_angle`` degrees vertically (VTK's default) in a
    viewport of width/height ``aspect`` or wider (the lab's viewport is a little taller than wide)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    c = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    r = max(float(np.max(np.linalg.norm(pts - c, axis=1))), 1e-12) * margin
    d = _unit(np.asarray(cam["position"], dtype=float) - np.asarray(cam["focal_point"], dtype=float))
    half = math.atan(math.tan(math.radians(0.5 * view_angle)) * min(1.0, float(aspect)))
    dist = r / math.sin(half)
    return {"position": (c + dist * d).tolist(), "focal_point": c.tolist(), "view_up": list(cam["view_up"])}


def parabola_camera(state: LabState, near: float = 2.5) -> dict:
    """The default view's direction, framing the face, ``P_λ``'s triangle and the piece of ``r_λ``
    within ``near`` face sizes of its vertex region ``T_λ`` (what tour step 2 is about)."""
    a, e = np.asarray(state.a, dtype=float), np.asarray(state.e, dtype=float)
    lam = float(state.lam)
    L = face_size(state)
    pts = [a, a + e, fc.plane_vertices(a, e, lam)]
    _, _, segs = fs.regression_parabola(a, e, lam, radius=float(state.extent) * L)
    T, _, okT = fs.regression_curve(a, e, [lam])
    drawn = np.concatenate(segs) if segs else np.zeros((0, 3))
    piece = drawn[np.linalg.norm(drawn - T[0], axis=1) <= near * L] if bool(okT[0]) else drawn[:0]
    pts.append(piece if len(piece) else drawn)  # the vertex region, else whatever is drawn
    return fit_camera(default_camera(state), np.concatenate(pts))


def apply_camera(plotter, cam: dict) -> None:
    c = plotter.camera
    c.SetPosition(*cam["position"])
    c.SetFocalPoint(*cam["focal_point"])
    c.SetViewUp(*cam["view_up"])
    c.OrthogonalizeViewUp()
    plotter.renderer.camera_set = True
    plotter.renderer.ResetCameraClippingRange()


def camera_of(plotter) -> dict:
    c = plotter.camera
    return {"position": [float(x) for x in c.GetPosition()], "focal_point": [float(x) for x in c.GetFocalPoint()],
            "view_up": [float(x) for x in c.GetViewUp()]}


class LabScene:
    """The lab's actors in ``plotter`` (one per name of :data:`OBJECT_NAMES`); :meth:`update` copies
    the new datasets into the existing actors' meshes and hides the objects that are not shown."""

    def __init__(self, plotter):
        self.plotter = plotter
        self.data: dict[str, pv.PolyData] = {}
        self.actors: dict = {}
        self.styles: dict = {}
        self.shown: set[str] = set()
        self._labels = None
        self._src: dict = {}  # the dataset each actor's mesh was last copied from

    #: translucent surfaces drawn as wireframes while dragging (software OpenGL pays per covered pixel)
    HEAVY = ("torsal_planes", "focal_sheet_1", "focal_sheet_2", "trihedron_surface_1", "trihedron_surface_2",
             "trihedron_surface_3", "monge_cone")

    def _lod(self, name) -> bool:
        """Drawn as a wireframe while dragging: the heavy surfaces and every translucent object (on
        software OpenGL each translucent surface costs a full-screen compositing pass, ~20 ms)."""
        return name in self.HEAVY or float(self.styles.get(name, {}).get("opacity", 1.0)) < 1.0

    def set_interactive(self, on: bool) -> None:
        """While dragging: coarser sampling, the heavy or translucent surfaces as wireframes and no text
        labels (the level of detail of a drag); off: full detail (call :meth:`update` afterwards)."""
        self.interactive = bool(on)
        for name, actor in self.actors.items():
            if self._lod(name):
                self._set_lod(name, actor, on)

    def _set_lod(self, name, actor, on: bool) -> None:
        prop = actor.GetProperty()
        if on:  # opaque unlit wireframe: no translucent pass at all, and no lighting of its lines
            # (llvmpipe lights the edges of a surface without normals per fragment: the Monge cone's
            # wireframe alone cost ~20 ms of CPU per frame lit, ~2 ms unlit)
            prop.SetRepresentationToWireframe()
            prop.SetOpacity(1.0)
            prop.SetLighting(False)
        else:
            prop.SetRepresentationToSurface()
            prop.SetOpacity(float(self.styles.get(name, {}).get("opacity", 1.0)))
            prop.SetLighting(bool(self.styles.get(name, {}).get("lighting", True)))

    interactive = False

    def update(self, state: LabState, render: bool = False) -> dict:
        objs = lab_objects(state, coarse=self.interactive)
        for name, (ds, style) in objs.items():
            if self._src.get(name) is ds and self.styles.get(name) is style and name in self.actors:
                self.actors[name].SetVisibility(True)  # a cached λ-independent object: already drawn
                continue
            self._src[name] = ds
            smooth = bool(style.get("smooth_shading"))
            if (smooth and not (self.interactive and self._lod(name))  # (no normals for drag wireframes)
                    and ds.GetPointData().GetNormals() is None):
                # our own point normals: add_mesh's smooth shading would draw a copy of the mesh
                ds = ds.compute_normals(cell_normals=False, point_normals=True, split_vertices=False,
                                        consistent_normals=False, auto_orient_normals=False)
            if name in self.data and self.styles.get(name) == style:
                # share the new arrays (the datasets are built afresh or cached read-only: no deep copy)
                self.data[name].ShallowCopy(ds)
                self.actors[name].SetVisibility(True)
            else:
                if name in self.actors:
                    self.plotter.remove_actor(self.actors[name], render=False)
                mesh = ds.copy()
                kw = {k: v for k, v in style.items() if k != "smooth_shading"}
                self.actors[name] = self.plotter.add_mesh(mesh, name=PREFIX + name, reset_camera=False,
                                                          render=False, **kw)
                if smooth:
                    self.actors[name].GetProperty().SetInterpolationToGouraud()
                if self.interactive and self._lod(name):
                    self._set_lod(name, self.actors[name], True)
                self.data[name] = mesh
                self.styles[name] = style
        for name in set(self.actors) - set(objs):
            self.actors[name].SetVisibility(False)
        self.shown = set(objs)
        self._update_labels(state)
        if render:
            self.plotter.render()
        return objs

    def _update_labels(self, state: LabState) -> None:
        if self._labels is not None:
            self.plotter.remove_actor(self._labels, render=False)
            self._labels = None
        if self.interactive:
            return  # text labels are rebuilt when the drag ends (each rebuild rasterises the text)
        ann = lab_annotations(state)
        if ann:
            self._labels = self.plotter.add_point_labels(
                np.array([p for p, _ in ann]), [label_text(t) for _, t in ann], name=PREFIX + "labels",
                font_size=14, font_file=greek_font(), point_size=1, shape_opacity=0.6, always_visible=True,
                render=False, reset_camera=False)

    def visible_names(self) -> set[str]:
        return set(self.shown)


def render_state(state: LabState, out=None, size=(1200, 900), title: str | None = None) -> np.ndarray:
    """Render ``state`` off-screen (its camera, or :func:`default_camera`); write ``out`` (PNG,
    atomically) when given. Returns the ``H×W×3`` image."""
    pl = make_plotter(size)
    try:
        LabScene(pl).update(state)
        pl.add_axes()
        if title:
            pl.add_text(label_text(title), position="upper_left", font_size=12, color="black", name="title",
                        font_file=greek_font())
        apply_camera(pl, state.camera or default_camera(state))
        img = pl.screenshot(None, return_img=True)
    finally:
        pl.close()
    if out is not None:
        atomic_write(out, lambda tmp: write_png(tmp, img))
    return img


__all__ = ["COLORS", "LabScene", "OBJECT_NAMES", "apply_camera", "camera_of", "default_camera", "fit_camera",
           "lab_annotations", "lab_objects", "greek_font", "label_text", "parabola_camera", "parabola_lambda",
           "render_state", "trihedron_surfaces"]
