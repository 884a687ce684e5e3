"""Scene builders and the off-screen renderer (pyvista.OFF_SCREEN, no X needed)."""

from __future__ import annotations

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
pv.OFF_SCREEN = True

from congviz.core.analysis import analyze  # noqa: E402
from congviz.core.surfaces import icosphere_mesh, saddle_mesh, torus_mesh  # noqa: E402
from congviz.scene import mesh as sm  # noqa: E402
from congviz.scene.render import render_analysis  # noqa: E402


@pytest.fixture(scope="module")
def torus():
    return analyze(torus_mesh(48, 24))


@pytest.fixture(scope="module")
def sphere():
    return analyze(icosphere_mesh(3, radius=2.0))


def test_polydata_has_face_scalars(torus):
    poly = sm.analysis_polydata(torus)
    assert poly.n_cells == torus.mesh.n_faces and poly.n_points == torus.mesh.n_vertices
    for q in sm.QUANTITIES:
        np.testing.assert_array_equal(poly.cell_data[q], torus.quantity(q))
    assert poly.point_data.active_normals is not None
    np.testing.assert_array_equal(poly.faces.reshape(-1, 4)[:, 1:], torus.mesh.faces)


def test_edges_glyphs_crosses_offset(torus):
    m = torus.mesh
    e = sm.edges_polydata(m)
    assert e.n_lines == m.n_edges
    g = sm.normal_glyphs(m, torus.normals)
    assert g.n_lines == m.n_vertices
    seg = g.points.reshape(-1, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1), m.mean_edge_length, rtol=1e-9)
    assert sm.normal_glyphs(m, torus.normals, max_count=100).n_lines == 100
    c = sm.principal_crosses(m, torus.curvatures)
    assert c.n_lines == 2 * m.n_faces and set(np.unique(c.cell_data["which"])) == {1, 2}
    o = sm.offset_polydata(m, torus.normals, 0.1)
    np.testing.assert_allclose(o.points, m.vertices + 0.1 * torus.normals)


def test_titles_say_the_sign_convention():
    assert sm.quantity_title("H") == "H  (outward normals: sphere H = -1/R)"
    assert "1/R^2" in sm.quantity_title("K")
    assert "v3" in sm.quantity_title("residual", 3)
    assert "jet" in sm.quantity_title("H", 2, "jet")
    with pytest.raises(KeyError):
        sm.quantity_title("nope")


def test_auto_range_symmetric_and_robust():
    x = np.r_[np.linspace(-1, 2, 1000), 1e6, np.nan]
    lo, hi = sm.auto_range(x, symmetric=True)
    assert lo == -hi and 1.9 < hi < 2.1  # the outlier does not stretch the range
    lo, hi = sm.auto_range(x)
    assert -1.0 <= lo < -0.9 and 1.9 < hi <= 2.0
    assert sm.auto_range(np.full(10, 3.0))[0] < 3.0 < sm.auto_range(np.full(10, 3.0))[1]
    assert sm.auto_range([]) == (0.0, 1.0)


def test_scene_options_resolve(sphere):
    opt = sm.SceneOptions(show="H").resolved(sphere)
    assert opt.cmap == "coolwarm" and opt.symmetric
    assert opt.clim[0] == -opt.clim[1] and opt.clim[1] == pytest.approx(0.5, rel=0.02)  # R = 2: H = -1/2
    opt = sm.SceneOptions(show="beta").resolved(sphere)
    assert opt.cmap == "viridis" and not opt.symmetric
    assert sm.SceneOptions(show="K", clim=(0, 1)).resolved(sphere).clim == (0.0, 1.0)


def test_build_scene_names_and_cache(torus):
    cache = {}
    opt = sm.SceneOptions(show="K", edges=True, normals=True, crosses=True, offset=True, t=0.05)
    scene = sm.build_scene(torus, opt, cache=cache)
    assert set(scene) == {"surface", "edges", "normals", "crosses", "offset"}
    assert scene["surface"][1]["scalar_bar_args"]["title"].startswith("K")
    again = sm.build_scene(torus, sm.SceneOptions(show="H", edges=True), cache=cache)
    assert again["surface"][0] is scene["surface"][0] and again["edges"][0] is scene["edges"][0]
    moved = sm.build_scene(torus, sm.SceneOptions(offset=True, t=0.1), cache=cache)
    assert moved["offset"][0] is not scene["offset"][0]


def test_lines_overlay():
    a = analyze(saddle_mesh(30))
    pl = sm.trace_overlay_lines(a, "asymptotic")
    assert pl.n_lines > 0
    poly = sm.lines_polydata(pl, a.mesh)
    assert poly.n_points and set(np.unique(poly.cell_data["family"])) <= {0, 1}
    scene = sm.build_scene(a, sm.SceneOptions(show="K"), pl)
    assert "lines" in scene
    with pytest.raises(ValueError):
        sm.trace_overlay_lines(a, "torsal")


def _n_colors(img):
    return len(np.unique(img[..., :3].reshape(-1, 3), axis=0))


def test_render_analysis_png(torus, tmp_path):
    out = tmp_path / "torus_H.png"
    img = render_analysis(torus, show="H", out=out, size=(400, 300), lines="principal")
    assert img.shape[:2] == (300, 400) and out.stat().st_size > 5000
    assert _n_colors(img) > 100
    # the surface is drawn in colour (not only white background and black text)
    rgb = img[..., :3].astype(int)
    assert np.count_nonzero(np.ptp(rgb, axis=2) > 40) > 0.05 * rgb.shape[0] * rgb.shape[1]
    img2 = render_analysis(torus, show="K", size=(200, 150), clim=(-1, 1), camera="xy", transparent=True,
                           options=sm.SceneOptions(edges=True, crosses=True))
    assert img2.shape == (150, 200, 4) and img2[0, 0, 3] == 0  # transparent corner


def test_render_uses_user_range(sphere):
    # K = 1/4 everywhere: with range (0, 0.5) the sphere is mid-map (light grey), with (0.25, 1) deep blue
    mid = render_analysis(sphere, "K", size=(200, 200), clim=(0.0, 0.5), axes=False)[100, 100, :3].astype(int)
    low = render_analysis(sphere, "K", size=(200, 200), clim=(0.25, 1.0), axes=False)[100, 100, :3].astype(int)
    assert low[2] > low[0] + 60  # blue end of coolwarm
    assert abs(int(mid[0]) - int(mid[2])) < 60


@pytest.mark.parametrize("up", ["z", "y", "x"])
def test_isometric_view_with_another_up_axis(up):
    pl = pv.Plotter(off_screen=True, window_size=(200, 150))
    try:
        pl.add_mesh(pv.Sphere())
        sm.set_camera(pl, "iso", render=False, up=up)
        cam = pl.camera
        view_dir = np.array(cam.focal_point) - np.array(cam.position)
        view_dir /= np.linalg.norm(view_dir)
        assert np.allclose(view_dir, -np.ones(3) / np.sqrt(3), atol=1e-6)  # still the (1,1,1) direction
        axis = np.array(sm.UP_AXES[up])
        vu = np.array(cam.up)
        vu = vu - (vu @ view_dir) * view_dir  # the up direction on screen
        vu /= np.linalg.norm(vu)
        assert vu @ axis == pytest.approx(max(vu @ np.eye(3)[k] for k in range(3)))  # the chosen axis is up
        assert vu @ axis > 0.8
    finally:
        pl.close()
    pl = pv.Plotter(off_screen=True, window_size=(200, 150))
    try:
        with pytest.raises(ValueError, match="up axis"):
            sm.set_camera(pl, "iso", up="w")
    finally:
        pl.close()


def test_preview_of_a_big_mesh_is_coarser_and_the_same_shape():
    """The first frame of a big mesh is a vertex-clustered copy (congviz.scene.mesh.preview_polydata):
    about max_faces faces, every point within a grid cell of the surface, the bounds kept."""
    from scipy.spatial import cKDTree

    from congviz.core.surfaces import torus_mesh
    from congviz.scene.mesh import preview_polydata

    mesh = torus_mesh(200, 100)  # 40 000 faces
    small = preview_polydata(mesh, max_faces=mesh.n_faces)
    assert small.n_cells == mesh.n_faces
    prev = preview_polydata(mesh, max_faces=8000)
    assert 4000 < prev.n_cells < 12000
    h = np.sqrt(2.4 * mesh.face_areas.sum() / 8000)
    d, _ = cKDTree(mesh.vertices).query(np.asarray(prev.points))
    assert d.max() < h  # a cluster's mean lies within its grid cell's reach of the surface
    assert np.allclose(prev.bounds, small.bounds, atol=h)
    faces = np.asarray(prev.faces).reshape(-1, 4)[:, 1:]
    assert (faces[:, 0] != faces[:, 1]).all() and (faces[:, 1] != faces[:, 2]).all()


def test_precomputed_display_matches_the_gui_thread_computation(torus):
    """A result's automatic ranges and summary, computed once in the worker (precompute_display) and
    memoised on the result, are the ones auto_range / summary() give; the polydata's cells are the
    mesh's faces in order (built from the F×3 array)."""
    from dataclasses import replace

    a = replace(torus)  # a fresh result object: no memo yet
    for attr in ("_auto_ranges", "_summary_memo"):
        assert attr not in vars(a)
    sm.precompute_display(a)
    assert set(vars(a)["_auto_ranges"]) == set(sm.QUANTITIES)
    for q in sm.QUANTITIES:
        for symmetric in (False, True):
            assert sm.analysis_auto_range(a, q, symmetric) == sm.auto_range(sm.display_quantity(a, q),
                                                                            symmetric=symmetric)
    assert sm.analysis_summary(a) is sm.analysis_summary(a)  # memoised
    assert sm.analysis_summary(a) == a.summary()
    # the edge cases of the split auto_range: no finite value, a constant field, few values
    assert sm.auto_range([np.nan, np.inf]) == (0.0, 1.0)
    assert sm.auto_range([np.nan], symmetric=True) == (-1.0, 1.0)
    assert sm.auto_range([2.0, 2.0, 2.0]) == pytest.approx((1.9, 2.1))
    assert sm.auto_range([0.0, 0.0], symmetric=True) == (-1.0, 1.0)
    assert sm.auto_range([-1.0, 3.0], symmetric=True) == (-3.0, 3.0)
    poly = sm.analysis_polydata(a)
    assert np.array_equal(poly.regular_faces, a.mesh.faces)
    assert np.array_equal(poly.cell_data["K"], sm.display_quantity(a, "K"))
