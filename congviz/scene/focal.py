"""PyVista objects for the focal geometry of one face (:mod:`congviz.core.focal`).

:func:`face_geometry_scene` turns a :class:`~congviz.core.focal.FaceGeometry` into a dict
``name -> (dataset, style)``; ``style`` holds keyword arguments for ``pyvista.Plotter.add_mesh``
(colour, opacity, line width, ...). Everything is sized relative to the face (its mean edge
length ``L``), so the same call serves the app's inspector and off-screen figures::

    scene = face_geometry_scene(fg)
    add_scene(plotter, scene)

Objects (present only when defined for the face): ``face``, ``planes_P`` (the triangles
``a_i + λ e_i`` spanning ``P_λ``, Fig. 2a), ``normal_line`` (Prop. 3.2), ``barycenter_line``,
``focal_points`` (spheres), ``principal_directions``, ``torsal_planes`` (translucent squares),
``trihedron`` (the three planes of ``P_0``'s trihedron), ``apex_line`` and ``apex_points``
(Prop. 3.3), ``normals_conic`` and ``normal_lines`` (Eq. 9, Fig. 7a), ``monge_cone`` (Fig. 6),
``focal_surface`` and ``regression_curve`` (Fig. 2b), ``regression_parabola`` (Fig. 2a).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pyvista as pv

from congviz.core import focal as fc
from congviz.scene import builders
from congviz.scene import focal_samplers as fs

COLORS = {
    "face": "white",
    "planes_P": "lightsteelblue",
    "normal_line": "green",
    "barycenter_line": "royalblue",
    "focal_points": "red",
    "dir1": "crimson",
    "dir2": "dodgerblue",
    "torsal_planes": "orange",
    "trihedron": "gold",
    "apex_line": "blue",
    "apex_points": "yellow",
    "normals_conic": "red",
    "normal_lines": "limegreen",
    "monge_cone": "khaki",
    "focal_surface": "salmon",
    "regression_curve": "black",
    "regression_parabola": "purple",
}


def _segment(p, d, half):
    d = np.asarray(d, dtype=float)
    d = d / max(float(np.linalg.norm(d)), 1e-300)
    return pv.Line(np.asarray(p) - half * d, np.asarray(p) + half * d)


def plane_normal_lines(a, e, lam_sets) -> list:
    """``[(n_λ, N_λ)]`` (:func:`~congviz.core.focal.plane_normal`, :func:`~congviz.core.focal.normal_line`,
    Prop. 3.2) for each array of ``lam_sets`` (flattened), from one batched call over all of them:
    row by row the same numbers as a call per array, without the per-call overhead that dominates a
    lab drag frame (several samplers each need the lines ``N_λ`` at their own λ)."""
    sizes = [int(np.size(x)) for x in lam_sets]
    lams = np.concatenate([np.ravel(np.asarray(x, dtype=float)) for x in lam_sets])
    n = fc.plane_normal(a, e, lams)
    nl = fc.normal_line(a, e, n)
    fields = [f.name for f in dataclasses.fields(nl)]
    out, at = [], 0
    for k in sizes:
        sl = slice(at, at + k)
        at += k
        out.append((n[sl], type(nl)(**{f: getattr(nl, f)[sl] for f in fields})))
    return out


def normal_line_segments(a, e, lams, bary, h, normal=None) -> list[np.ndarray]:
    """Segments from the foot on the face to the point at ``λ`` of the normal lines ``N_λ`` (Prop. 3.2)
    for the given ``lams``, kept where the foot is within ``h`` and the tip within ``2h`` of ``bary``
    (vectorised over λ); ``normal``: ``(n_λ, N_λ)`` at ``lams`` when the caller has them already."""
    lams = np.asarray(lams, dtype=float)
    nl = fc.normal_line(a, e, fc.plane_normal(a, e, lams)) if normal is None else normal[1]
    foot = np.asarray(nl.foot, dtype=float).reshape(-1, 3)
    tip = fc.congruence_point(a, e, nl.u, nl.v, lams)
    keep = (np.asarray(nl.valid) & (np.linalg.norm(foot - bary, axis=1) <= h)
            & (np.linalg.norm(tip - bary, axis=1) <= 2 * h))
    return [np.array([foot[k], tip[k]]) for k in np.flatnonzero(keep)]


def default_extent(fg: fc.FaceGeometry) -> float:
    """Half size of the drawn objects: 1.2 × the farthest finite focal point, within ``[3L, 40L]``."""
    L = fg.size
    d = [float(np.linalg.norm(p - fg.corners.mean(axis=0))) for _, p in fg.focal_points if p is not None]
    far = 1.2 * max(d) if d else 3.0 * L
    return float(min(max(far, 3.0 * L), 40.0 * L))


def face_geometry_scene(fg: fc.FaceGeometry, *, extent=None, lams=None, include=None) -> dict:
    """Build the PyVista objects of one face's congruence geometry.

    ``extent``: half size of lines / cones / surfaces (default :func:`default_extent`); ``lams``:
    the λ values of the drawn planes ``P_λ`` / trihedra (default ``±0.5 S``, ``S`` = λ moving one
    face size); ``include``: optional iterable of names to build. Returns ``{name: (dataset,
    style)}`` with non-empty datasets only.
    """
    a, e = fg.corners, fg.vectors
    L = fg.size
    p = fc.face_parametrization(a, e)
    S = float(p.lam_scale)
    h = default_extent(fg) if extent is None else float(extent)
    lams = S * np.array([-0.5, 0.5]) if lams is None else np.asarray(lams, dtype=float)
    bary = a.mean(axis=0)
    want = None if include is None else set(include)
    out: dict = {}

    def put(name, ds, **style):
        if (want is None or name in want) and ds is not None and ds.n_points > 0:
            style.setdefault("color", COLORS.get(name, "gray"))
            out[name] = (ds, style)

    def wanted(name):
        return want is None or name in want

    put("face", builders.triangles(a[None]), opacity=1.0, show_edges=True, line_width=2)
    if wanted("planes_P"):
        put("planes_P", builders.triangles(fc.plane_vertices(a, e, lams)), opacity=0.35, show_edges=True)
    if fg.normal_line_valid and wanted("normal_line"):
        put("normal_line", _segment(fg.normal_line_point, fg.normal_line_direction, h), line_width=3)
    if wanted("barycenter_line"):
        eb = fc.line_direction(a, e, 1 / 3, 1 / 3)
        put("barycenter_line", _segment(bary, eb, h), line_width=2)
    pts = [q for _, q in fg.focal_points if q is not None]
    if pts and wanted("focal_points"):
        put("focal_points", builders.spheres(pts, 0.08 * L), smooth_shading=True)
    if wanted("principal_directions"):
        for name, d in (("dir1", fg.dir1), ("dir2", fg.dir2)):
            if np.all(np.isfinite(d)):
                put(f"principal_{name}", _segment(bary, d, 0.6 * L), line_width=4, color=COLORS[name])
    if wanted("torsal_planes") and fg.normal_line_valid:
        td = fc.torsal_directions(a, e, *fg.normal_line_uv)
        c = fg.normal_line_point + 0.5 * h * _u(fg.normal_line_direction)
        sq = [builders.square(c, n, h) for n in td.plane_normals if np.all(np.isfinite(n))]
        if sq:
            put("torsal_planes", sq[0].merge(sq[1]) if len(sq) > 1 else sq[0], opacity=0.25)
    tri = fg.trihedron
    if tri is not None and tri.valid and wanted("trihedron"):
        sq = [builders.square(tri.apex, n, 1.5 * L) for n in tri.plane_normals]
        put("trihedron", sq[0].merge(sq[1:]), opacity=0.4, show_edges=True)
    if fg.apex_line is not None and wanted("apex_line"):
        put("apex_line", _segment(fg.apex_line.point, fg.apex_line.direction, h), line_width=3)
    if wanted("apex_points"):
        c, ok = fc.apex(a, e, lams)
        if ok.any():
            put("apex_points", builders.spheres(c[ok], 0.05 * L), smooth_shading=True)
    if wanted("normals_conic"):
        _, _, _, segs = fs.normals_conic(a, e, radius=h)
        put("normals_conic", builders.polylines(segs), line_width=3)
    if wanted("normal_lines"):
        put("normal_lines", builders.polylines(normal_line_segments(a, e, S * np.linspace(-1.0, 1.0, 9), bary, h)),
            line_width=2)
    if wanted("monge_cone"):
        mc = fs.monge_cone(a, e)
        if not mc.degenerate:
            at = tri.apex if (tri is not None and tri.valid) else bary
            put("monge_cone", builders.grid_surface(mc.surface(at, h)), opacity=0.45, smooth_shading=True)
    ball = (bary, 1.5 * h)
    lam_span = max(h / max(float(p.e_scale), 1e-300), 2 * S)
    if wanted("focal_surface"):
        grid, _ = fs.focal_surface(a, e, lams=np.linspace(-lam_span, lam_span, 80), n_s=15, extent=h)
        put("focal_surface", builders.grid_surface(grid, ball), opacity=0.5, smooth_shading=True)
    if wanted("regression_curve"):
        r, _, ok = fs.regression_curve(a, e, np.linspace(-lam_span, lam_span, 200))
        put("regression_curve", builders.polylines(fs.segments(np.nan_to_num(r), ok, *ball)), line_width=3)
    if wanted("regression_parabola"):
        _, _, segs = fs.regression_parabola(a, e, float(lams[-1]), radius=h)
        put("regression_parabola", builders.polylines(segs), line_width=3)
    return out


def _u(x):
    x = np.asarray(x, dtype=float)
    return x / max(float(np.linalg.norm(x)), 1e-300)


def add_scene(plotter, scene: dict, prefix: str = "focal:") -> list:
    """Add every object of ``scene`` to ``plotter`` (actor names ``prefix + name``); returns the actors."""
    actors = []
    for name, (ds, style) in scene.items():
        actors.append(plotter.add_mesh(ds, name=prefix + name, **style))
    return actors


def orthogonal_mesh_polydata(om: fc.OrthogonalMesh, faces) -> pv.PolyData:
    """The orthogonal mesh ``a*`` of Fig. 5 with cell data ``beta`` (degrees) and point data ``lambda``."""
    faces = np.asarray(faces, dtype=np.int64)
    poly = pv.PolyData(np.asarray(om.vertices, dtype=float), faces=np.c_[np.full(len(faces), 3), faces].ravel())
    poly.cell_data["beta"] = np.asarray(om.beta, dtype=float)
    poly.point_data["lambda"] = np.asarray(om.lam, dtype=float)
    return poly


__all__ = ["COLORS", "add_scene", "default_extent", "face_geometry_scene", "orthogonal_mesh_polydata"]
