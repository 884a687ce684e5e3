"""PyVista scene of one :class:`~congviz.core.analysis.Analysis`: surface, overlays, colour maps.

The same code draws the app's viewport and the off-screen figures (:mod:`congviz.scene.render`):
:func:`build_scene` turns an analysis and a :class:`SceneOptions` into a dict
``name -> (dataset, style)`` where ``style`` holds keyword arguments for
``pyvista.Plotter.add_mesh``; :func:`add_scene` adds them to a plotter (named actors, so adding
again replaces). Datasets are built from numpy arrays only; nothing here touches Qt.

Sign convention (docs/conventions.md): outward normals and the paper's sign, so a sphere of radius ``R``
has ``H = −1/R`` and ``K = 1/R²``; the colour bar title says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import pyvista as pv

from congviz.core.curvature import ROUNDOFF, roundoff_threshold, without_roundoff  # noqa: F401 (re-exported)
from congviz.core.export import AT_CHOICES as _AT_CHOICES
from congviz.core.lines import default_spacing, trace_kind
from congviz.core.mesh import TriMesh
from congviz.core.result import QUANTITIES  # noqa: F401  (the face quantities, in menu order)
from congviz.scene.lines import polylines_to_pyvista
from congviz.scene.up import UP_AXES

#: Quantities with a meaningful sign: shown with a diverging map and a range symmetric about 0.
SIGNED = frozenset({"H", "K", "k1", "k2", "residual"})
DIVERGING_CMAPS = ("coolwarm", "RdBu_r", "seismic", "PuOr_r", "bwr")
SEQUENTIAL_CMAPS = ("viridis", "plasma", "inferno", "magma", "cividis", "turbo", "jet", "Greys")
CMAPS = DIVERGING_CMAPS + SEQUENTIAL_CMAPS
#: Names of the comparison estimators shown in titles.
METHOD_LABELS = {"congruence": "congruence", "jet": "jet fitting", "normal-cycles": "normal cycles"}

_TITLES = {
    "H": "H  (outward normals: sphere H = -1/R)",
    "K": "K  (sphere K = 1/R^2)",
    "k1": "k1 >= k2  (outward normals: sphere k1 = -1/R)",
    "k2": "k2 <= k1  (outward normals: sphere k2 = -1/R)",
    "beta": "beta  (deg, congruence line vs face normal)",
    "residual": "normality residual r (v{v})",
    "asymmetry": "shape operator asymmetry (v{v})",
}

SURFACE_NAME = "surface"


def quantity_title(name: str, version: int = 2, method: str = "congruence") -> str:
    """Colour bar title: the quantity and the sign convention, e.g. ``"H (outward normals: sphere H = -1/R)"``."""
    if name not in _TITLES:
        raise KeyError(f"unknown quantity {name!r} (choose {', '.join(QUANTITIES)})")
    title = _TITLES[name].format(v=version)
    if method != "congruence" and name in ("H", "K", "k1", "k2"):
        title += f"  [{METHOD_LABELS.get(method, method)}]"
    return title


def is_signed(name: str) -> bool:
    return name in SIGNED


def default_cmap(name: str) -> str:
    return "coolwarm" if is_signed(name) else "viridis"


CURVATURE_QUANTITIES = ("H", "K", "k1", "k2")
#: Where the colours are (:data:`congviz.core.export.AT_CHOICES`): one per face (flat, the paper's
#: Eq. 13) or one per vertex (the curvatures at the vertices, Remark 4.3; interpolated across the
#: faces: smooth colouring).
AT_CHOICES = _AT_CHOICES
#: Quantities that have vertex values (:attr:`Analysis.vertex`); the others stay per face at vertices.
VERTEX_QUANTITIES = ("H", "K", "k1", "k2", "asymmetry")


def shown_at(name: str, at: str) -> str:
    """Where ``name`` is drawn for the choice ``at``: ``"vertices"`` only for :data:`VERTEX_QUANTITIES`."""
    return "vertices" if at == "vertices" and name in VERTEX_QUANTITIES else "faces"


def shown_values(analysis, name: str, at: str = "faces") -> np.ndarray:
    """The values the colours of ``name`` come from: the vertex values where :func:`shown_at` says
    vertices, else the displayed face values (:func:`display_quantity`; the app's histogram)."""
    if shown_at(name, at) == "vertices":
        return display_vertex_quantity(analysis, name)
    return display_quantity(analysis, name)


def display_vertex_quantity(analysis, name: str) -> np.ndarray:
    """The vertex values of ``name`` (:attr:`Analysis.vertex`; round-off already 0 there)."""
    return np.asarray(analysis.vertex.quantity(name), dtype=np.float64)


def _memo(analysis, attr: str, key, build):
    """``build()`` memoised in the dict ``analysis.<attr>`` under ``key`` (results are frozen data:
    what is derived from them is computed once, in the worker when it can be)."""
    memo = getattr(analysis, attr, None)
    if not isinstance(memo, dict):
        memo = {}
        try:
            object.__setattr__(analysis, attr, memo)
        except (AttributeError, TypeError):
            return build()
    if key not in memo:
        memo[key] = build()
    return memo[key]


def display_curvatures(analysis):
    """The analysis' :class:`~congviz.core.curvature.FaceCurvatures` with round-off set to 0 (memoised).

    :func:`congviz.core.curvature.without_roundoff` (the rule the line tracer applies too). The
    stored analysis is not changed; this is what the scene shows, colours and traces.
    """
    return _memo(analysis, "_display_memo", "curvatures", lambda: without_roundoff(analysis.curvatures, analysis.mesh))


def display_quantity(analysis, name: str) -> np.ndarray:
    """``analysis.quantity(name)`` as shown: curvatures with round-off set to 0 (:func:`display_curvatures`)."""
    if name in CURVATURE_QUANTITIES:
        return getattr(display_curvatures(analysis), name)
    return analysis.quantity(name)


#: Widest colour range accepted (wider ones overflow the histogram's and the colour map's arithmetic).
MAX_RANGE = 1e300


def valid_range(lo, hi) -> bool:
    """A usable colour range: finite, ``lo < hi`` and ``hi − lo`` at most :data:`MAX_RANGE`."""
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        return False
    return bool(np.isfinite(lo) and np.isfinite(hi) and hi > lo and (hi - lo) <= MAX_RANGE)


def auto_range(values, *, symmetric: bool = False, percentile: float = 1.0) -> tuple[float, float]:
    """A robust colour range: the ``percentile``/``100 − percentile`` percentiles of the finite values.

    With ``symmetric`` the range is ``±max(|lo|, |hi|)`` (diverging maps: 0 in the middle). A
    constant field gets a small range around its value so the colour bar stays readable.
    """
    return _range_from(_percentile_range(values, percentile), symmetric)


def _percentile_range(values, percentile: float = 1.0) -> tuple[float, float] | None:
    """The ``percentile``/``100 − percentile`` percentiles of the finite values (min/max of at most
    20), or ``None`` when there are none: the costly half of :func:`auto_range`."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    lo, hi = np.percentile(x, [percentile, 100.0 - percentile]) if x.size > 20 else (x.min(), x.max())
    return float(lo), float(hi)


def _range_from(p: tuple[float, float] | None, symmetric: bool) -> tuple[float, float]:
    if p is None:
        return (-1.0, 1.0) if symmetric else (0.0, 1.0)
    lo, hi = p
    if symmetric:
        m = max(abs(lo), abs(hi))
        if m == 0.0:
            m = 1.0
        return -m, m
    if hi <= lo:
        pad = max(abs(lo) * 0.05, 1e-12)
        return lo - pad, hi + pad
    return lo, hi


def analysis_auto_range(analysis, name: str, symmetric: bool, at: str = "faces") -> tuple[float, float]:
    """:func:`auto_range` of the displayed quantity ``name`` (:func:`display_quantity`, or the vertex
    values with ``at="vertices"``), memoised on the analysis (the worker computes the face ones:
    :func:`precompute_display`)."""
    if shown_at(name, at) == "vertices":
        p = _memo(analysis, "_auto_ranges", (name, "vertices"),
                  lambda: _percentile_range(display_vertex_quantity(analysis, name)))
    else:
        p = _memo(analysis, "_auto_ranges", name, lambda: _percentile_range(display_quantity(analysis, name)))
    return _range_from(p, symmetric)


def analysis_summary(analysis) -> dict:
    """``analysis.summary()`` memoised on the analysis (25-35 ms at 225k faces; the worker computes
    it: :func:`precompute_display`)."""
    return _memo(analysis, "_summary_memo", None, analysis.summary)


def precompute_display(analysis) -> None:
    """Everything the GUI thread derives from a new result to show it, computed in advance (numpy
    only: safe in a worker thread): the displayed curvatures, the automatic colour range of every
    quantity and the summary."""
    display_curvatures(analysis)
    for q in QUANTITIES:
        analysis_auto_range(analysis, q, False)
    analysis_summary(analysis)


@dataclass(frozen=True)
class SceneOptions:
    """What to draw. ``clim=None`` means :func:`auto_range`; ``t`` is the offset distance of ``A^t``."""

    show: str = "H"
    cmap: str | None = None
    clim: tuple[float, float] | None = None
    symmetric: bool | None = None
    edges: bool = False
    normals: bool = False
    crosses: bool = False
    offset: bool = False
    t: float = 0.0
    colorbar: bool = True
    #: colour bar title; ``None``: the quantity and its sign convention (:func:`quantity_title`)
    colorbar_title: str | None = None
    lines_color: str = "black"
    max_glyphs: int = 20000
    extra: dict = field(default_factory=dict)
    #: colour per face or per vertex, interpolated (:data:`AT_CHOICES`, :func:`shown_at`)
    at: str = "faces"

    def resolved(self, analysis) -> SceneOptions:
        """A copy with ``cmap``, ``symmetric`` and ``clim`` filled in from the data."""
        sym = is_signed(self.show) if self.symmetric is None else self.symmetric
        cmap = self.cmap or default_cmap(self.show)
        clim = self.clim
        if clim is None:
            clim = analysis_auto_range(analysis, self.show, sym, self.at)
        return replace(self, cmap=cmap, symmetric=sym, clim=(float(clim[0]), float(clim[1])))


# ----------------------------------------------------------------------------- datasets
def mesh_polydata(mesh: TriMesh, scalars: dict | None = None, vertices=None) -> pv.PolyData:
    """Triangle ``PolyData`` of ``mesh`` (or of ``vertices`` with its faces), per-face ``scalars``."""
    v = np.asarray(mesh.vertices if vertices is None else vertices, dtype=np.float64)
    F = mesh.n_faces
    # offsets + connectivity straight from the F×3 array (0.2 ms at 225k faces; the legacy
    # "3 i j k" cell array took 16 ms on the GUI thread)
    poly = pv.PolyData.from_regular_faces(v, np.ascontiguousarray(mesh.faces, dtype=np.int64).reshape(F, 3))
    for name, arr in (scalars or {}).items():
        a = np.asarray(arr, dtype=np.float64)
        if a.shape[0] != F:
            raise ValueError(f"scalars {name!r}: expected {F} values, got {a.shape[0]}")
        poly.cell_data[name] = a
    return poly


#: A bare mesh with more faces than this is first drawn as a coarser preview (:func:`preview_polydata`).
PREVIEW_FACES = 60_000


def preview_polydata(mesh: TriMesh, max_faces: int = PREVIEW_FACES) -> pv.PolyData:
    """A coarser copy of ``mesh`` for its first, uncoloured frame (vertex clustering on a grid,
    vectorised): about ``max_faces`` faces, the same shape to a grid cell (~ √(2·area/max_faces)).
    A big scan's first frame then costs a fraction of a full one on a software renderer; the
    analysed surface is drawn in full. The whole ``mesh`` when it is small already."""
    if mesh.n_faces <= max_faces:
        return mesh_polydata(mesh)
    v = np.asarray(mesh.vertices, dtype=np.float64)
    h = float(np.sqrt(2.4 * float(mesh.face_areas.sum()) / max_faces))  # 2.4: measured on scans
    if not (np.isfinite(h) and h > 0):
        return mesh_polydata(mesh)
    cell = np.floor((v - v.min(axis=0)) / h).astype(np.int64)
    n = cell.max(axis=0) + 1
    key = (cell[:, 0] * n[1] + cell[:, 1]) * n[2] + cell[:, 2]  # < 2**63: n ~ sqrt(max_faces) per axis
    _, cluster, counts = np.unique(key, return_inverse=True, return_counts=True)
    cluster = cluster.ravel()
    pts = np.stack([np.bincount(cluster, weights=v[:, k], minlength=len(counts)) for k in range(3)], axis=1)
    pts /= counts[:, None]
    f = cluster[mesh.faces]
    f = f[(f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2])]
    cells = np.empty((len(f), 4), dtype=np.int64)
    cells[:, 0] = 3
    cells[:, 1:] = f
    return pv.PolyData(pts, cells.ravel())


def analysis_polydata(analysis) -> pv.PolyData:
    """The analysed surface with every quantity of :data:`QUANTITIES` as cell data.

    The estimated vertex normals are set as point normals, for smooth (Gouraud) lighting; the
    colours stay per face.
    """
    poly = mesh_polydata(analysis.mesh, {q: display_quantity(analysis, q) for q in QUANTITIES})
    n = np.asarray(analysis.normals_initial, dtype=np.float64)
    if n.shape == (analysis.mesh.n_vertices, 3) and np.isfinite(n).all():
        poly.point_data.active_normals = n
    return poly


def segments_polydata(starts, ends, cell_data: dict | None = None) -> pv.PolyData:
    """Line segments ``starts[i] → ends[i]`` as one ``PolyData`` (two points, one line cell each)."""
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 3)
    ends = np.asarray(ends, dtype=np.float64).reshape(-1, 3)
    n = len(starts)
    poly = pv.PolyData()
    if n == 0:
        return poly
    pts = np.empty((2 * n, 3))
    pts[0::2], pts[1::2] = starts, ends
    poly.points = pts
    lines = np.empty((n, 3), dtype=np.int64)
    lines[:, 0] = 2
    lines[:, 1] = np.arange(0, 2 * n, 2)
    lines[:, 2] = lines[:, 1] + 1
    poly.lines = lines.ravel()
    for name, arr in (cell_data or {}).items():
        poly.cell_data[name] = np.asarray(arr)
    return poly


def edges_polydata(mesh: TriMesh, vertices=None) -> pv.PolyData:
    """The unique edges of ``mesh`` as line segments."""
    v = np.asarray(mesh.vertices if vertices is None else vertices, dtype=np.float64)
    e = mesh.edges
    poly = pv.PolyData(v)
    lines = np.empty((len(e), 3), dtype=np.int64)
    lines[:, 0] = 2
    lines[:, 1:] = e
    poly.lines = lines.ravel()
    return poly


def _subsample(n: int, max_count: int) -> np.ndarray:
    if n <= max_count:
        return np.arange(n)
    return np.linspace(0, n - 1, max_count).round().astype(np.int64)


def normal_glyphs(mesh: TriMesh, normals, *, scale: float | None = None, max_count: int = 20000) -> pv.PolyData:
    """The congruence vectors ``e_i`` as segments ``a_i → a_i + s e_i`` (``s`` = mean edge length).

    At most ``max_count`` vertices (evenly subsampled) so big meshes stay responsive.
    """
    s = mesh.mean_edge_length if scale is None else float(scale)
    idx = _subsample(mesh.n_vertices, max_count)
    a = mesh.vertices[idx]
    return segments_polydata(a, a + s * np.asarray(normals, dtype=float)[idx], {"vertex": idx})


def principal_crosses(mesh: TriMesh, curvatures, *, scale: float | None = None,
                      max_count: int = 20000) -> pv.PolyData:
    """Principal direction crosses at the face barycenters: ``dir1`` (``which`` = 1) and ``dir2`` (2).

    Drawn black (``dir1``, of ``k1``) and brown (``dir2``), like the traced principal lines.

    Each arm has half-length ``0.35 ×`` the mean edge length (or ``scale``); faces with non-finite
    directions are skipped. Cell data ``"which"`` tells the two families apart (for colouring).
    """
    s = 0.35 * mesh.mean_edge_length if scale is None else float(scale)
    idx = _subsample(mesh.n_faces, max_count)
    c = mesh.face_barycenters[idx]
    d1 = np.asarray(curvatures.dir1, dtype=float)[idx]
    d2 = np.asarray(curvatures.dir2, dtype=float)[idx]
    ok = np.isfinite(d1).all(axis=1) & np.isfinite(d2).all(axis=1)
    c, d1, d2 = c[ok], d1[ok], d2[ok]
    starts = np.concatenate([c - s * d1, c - s * d2])
    ends = np.concatenate([c + s * d1, c + s * d2])
    which = np.concatenate([np.ones(len(c), np.int32), np.full(len(c), 2, np.int32)])
    return segments_polydata(starts, ends, {"which": which})


def offset_vertices(mesh: TriMesh, normals, t: float) -> np.ndarray:
    """Vertices of the offset mesh ``A^t``: ``a_i + t e_i`` (``t`` in the units of the mesh)."""
    return mesh.vertices + float(t) * np.asarray(normals, dtype=float)


def offset_polydata(mesh: TriMesh, normals, t: float) -> pv.PolyData:
    """The offset mesh ``A^t`` (Eq. 12: ``dA^t/dA^0 = 1 − 2tH + t²K``)."""
    return mesh_polydata(mesh, vertices=offset_vertices(mesh, normals, t))


def offset_range(mesh: TriMesh) -> float:
    """A sensible maximum ``|t|`` for the offset slider: a quarter of the bounding-box diagonal."""
    return 0.25 * max(mesh.bounding_box_diagonal, 1e-12)


# ----------------------------------------------------------------------------- lines (numpy only)
#: The line kinds the app's overlay and session files offer (a subset of congviz.core.lines.LINE_KINDS).
LINE_KINDS = ("principal", "asymptotic")


def default_line_spacing(mesh: TriMesh) -> float:
    """:func:`congviz.core.lines.default_spacing` (bounding-box diagonal / 30)."""
    return default_spacing(mesh)


def trace_overlay_lines(analysis, kind: str, spacing: float | None = None, cancel=None):
    """:func:`congviz.core.lines.trace_kind` on an analysis: principal (both families) or asymptotic lines.

    A thin wrapper (the app, ``render --lines`` and sessions call it): the lines are those of
    ``congviz lines`` for the same settings. Returns a :class:`congviz.core.lines.Polylines`. Safe
    to call off the GUI thread (no VTK).
    """
    if kind not in LINE_KINDS:
        raise ValueError(f"unknown line kind {kind!r} (choose {', '.join(LINE_KINDS)})")
    return trace_kind(analysis.mesh, display_curvatures(analysis), kind, spacing, cancel=cancel)


def lines_polydata(polylines, mesh: TriMesh | None = None, lift: float = 0.02) -> pv.PolyData:
    """PolyData of traced lines, lifted by ``lift`` mean edge lengths along the face normals.

    The lift keeps lines drawn on the surface from z-fighting with it.
    """
    poly = polylines_to_pyvista(polylines)
    if mesh is not None and poly.n_points and "face" in poly.point_data:
        f = np.asarray(poly.point_data["face"], dtype=np.int64)
        ok = (f >= 0) & (f < mesh.n_faces)
        pts = np.array(poly.points)
        pts[ok] += lift * mesh.mean_edge_length * mesh.face_normals[f[ok]]
        poly.points = pts
    if poly.n_cells and "kind_id" in poly.cell_data:
        # the two families of a kind have consecutive ids (0/1 principal, 2/3 asymptotic)
        poly.cell_data["family"] = (np.asarray(poly.cell_data["kind_id"]) % 2).astype(np.int32)
    return poly


# ----------------------------------------------------------------------------- the scene
def colorbar_args(title: str) -> dict:
    return {
        "title": title,
        "vertical": False,
        "position_x": 0.2,
        "position_y": 0.03,
        "width": 0.6,
        "height": 0.07,
        "n_labels": 5,
        "fmt": "%.3g",
        "title_font_size": 16,
        "label_font_size": 14,
        "color": "black",
        # pyvista renders after adding a scalar bar once the plotter is shown: the caller renders
        # once at the end instead (halves the cost of a quantity switch on a big mesh)
        "render": False,
    }


def build_scene(analysis, options: SceneOptions | None = None, lines=None, *,
                surface: pv.PolyData | None = None, cache: dict | None = None) -> dict:
    """``name -> (dataset, add_mesh keyword arguments)`` for an analysis.

    ``lines`` is a :class:`~congviz.core.lines.Polylines` (or ready ``PolyData``) to overlay;
    ``surface`` a prebuilt :func:`analysis_polydata` to reuse; ``cache`` a dict in which the datasets
    are memoised between calls (keyed by the analysis object and their parameters: the app passes
    one so toggling an overlay or switching quantity does not rebuild the others).
    Names: ``surface``, ``edges``, ``normals``, ``crosses``, ``lines``, ``offset``.
    """
    opt = (options or SceneOptions()).resolved(analysis)
    mesh = analysis.mesh

    def memo(name, owner, params, build):
        if cache is None:
            return build()
        hit = cache.get(name)
        if hit is not None and hit[0] is owner and hit[1] == params:
            return hit[2]
        data = build()
        cache[name] = (owner, params, data)
        return data

    surf = surface if surface is not None else memo(SURFACE_NAME, analysis, (), lambda: analysis_polydata(analysis))
    title = opt.colorbar_title or quantity_title(opt.show, analysis.settings.normality, analysis.settings.method)
    where = shown_at(opt.show, opt.at)
    if where == "vertices":
        if opt.show not in surf.point_data:  # the vertex values as point data of the same name
            surf.point_data[opt.show] = display_vertex_quantity(analysis, opt.show)
        if not opt.colorbar_title:
            title += "  at vertices"
    scene = {
        SURFACE_NAME: (surf, {
            "scalars": opt.show, "preference": "point" if where == "vertices" else "cell",
            "interpolate_before_map": True, "cmap": opt.cmap, "clim": list(opt.clim),
            "nan_color": "lightgray", "show_scalar_bar": opt.colorbar, "scalar_bar_args": colorbar_args(title),
            "smooth_shading": False, "show_edges": False, "copy_mesh": False, "reset_camera": False,
        }),
    }
    if opt.edges:
        scene["edges"] = (memo("edges", analysis, (), lambda: edges_polydata(mesh)),
                          {"color": "black", "line_width": 1, "opacity": 0.35, "reset_camera": False})
    if opt.normals:
        scene["normals"] = (memo("normals", analysis, opt.max_glyphs,
                                 lambda: normal_glyphs(mesh, analysis.normals, max_count=opt.max_glyphs)),
                            {"color": "darkgreen", "line_width": 2, "reset_camera": False})
    if opt.crosses:
        scene["crosses"] = (memo("crosses", analysis, opt.max_glyphs,
                                 lambda: principal_crosses(mesh, analysis.curvatures, max_count=opt.max_glyphs)),
                            {"scalars": "which", "cmap": ["black", "saddlebrown"], "clim": [1, 2],
                             "show_scalar_bar": False, "line_width": 2, "reset_camera": False})
    if lines is not None:
        lp = lines if isinstance(lines, pv.PolyData) else memo("lines", lines, (), lambda: lines_polydata(lines, mesh))
        if lp.n_points:
            style = {"line_width": 3, "reset_camera": False}
            if "family" in lp.cell_data:
                style.update(scalars="family", preference="cell", cmap=[opt.lines_color, "saddlebrown"],
                             clim=[0, 1], show_scalar_bar=False)
            else:
                style["color"] = opt.lines_color
            scene["lines"] = (lp, style)
    if opt.offset:
        scene["offset"] = (memo("offset", analysis, opt.t, lambda: offset_polydata(mesh, analysis.normals, opt.t)),
                           {"color": "wheat", "opacity": 0.4, "reset_camera": False})
    return scene


OVERLAY_NAMES = ("edges", "normals", "crosses", "lines", "offset")


def add_scene(plotter: pv.Plotter, scene: dict) -> dict:
    """Add every object of ``scene`` to ``plotter`` (named actors, so re-adding replaces).

    Returns ``name -> actor``.
    """
    actors = {}
    for name, (data, style) in scene.items():
        actors[name] = plotter.add_mesh(data, name=name, **style)
    return actors




def set_camera(plotter: pv.Plotter, camera=None, render: bool = True, up: str = "z") -> None:
    """``camera``: None or ``"iso"``, a view name (``"xy"``, ``"xz"``, ``"yz"``, ``"-xy"``...), a
    pyvista camera position (three 3-vectors) or a camera state dict (``position``,
    ``focal_point``, ``view_up`` and optionally ``view_angle``, ``parallel_projection``,
    ``parallel_scale``, as the app saves it). ``up`` (:data:`UP_AXES`) is the axis pointing up in
    the isometric view. Renders once at the end (``render=False``: not at all)."""
    if up not in UP_AXES:
        raise ValueError(f"unknown up axis {up!r} (choose {', '.join(UP_AXES)})")
    if isinstance(camera, dict):
        set_camera(plotter, [camera["position"], camera["focal_point"], camera["view_up"]], render=False)
        c = plotter.camera
        c.SetViewAngle(camera.get("view_angle", 30.0))
        c.SetParallelProjection(camera.get("parallel_projection", False))
        if "parallel_scale" in camera:
            c.SetParallelScale(camera["parallel_scale"])
        c.OrthogonalizeViewUp()
        plotter.renderer.ResetCameraClippingRange()
        if render:
            plotter.render()
        return
    if camera is None or camera == "iso":
        plotter.view_isometric(render=False)
        if up != "z":  # the same (1, 1, 1) direction, another axis up
            plotter.camera.up = UP_AXES[up]
            plotter.camera.OrthogonalizeViewUp()
    elif isinstance(camera, str):
        neg = camera.startswith("-")
        getattr(plotter, f"view_{camera.lstrip('-')}")(negative=neg, render=False)
    else:
        plotter.camera_position = camera
        plotter.reset_camera_clipping_range()
        if render:
            plotter.render()
        return
    plotter.renderer.reset_camera(render=False)  # Plotter.reset_camera renders whatever render= says
    if render:
        plotter.render()
