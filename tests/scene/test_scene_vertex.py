"""Smooth colouring by the curvatures at the vertices (``SceneOptions(at="vertices")``)."""

import numpy as np

from congviz import analyze
from congviz.core import surfaces as S
from congviz.scene.mesh import SURFACE_NAME, SceneOptions, auto_range, build_scene, shown_at
from congviz.scene.render import render_analysis


def test_vertex_colouring_uses_point_data_and_the_vertex_range():
    r = analyze(S.irregular_torus_mesh(600))
    surf, style = build_scene(r, SceneOptions(show="K", at="vertices"))[SURFACE_NAME]
    assert style["preference"] == "point" and style["scalars"] == "K"
    np.testing.assert_array_equal(surf.point_data["K"], r.vertex.K)
    np.testing.assert_array_equal(surf.cell_data["K"], r.K)  # the face values stay for the other views
    assert tuple(style["clim"]) == auto_range(r.vertex.K, symmetric=True)
    assert "at vertices" in style["scalar_bar_args"]["title"]
    # quantities without vertex values stay per face
    _, style = build_scene(r, SceneOptions(show="beta", at="vertices"))[SURFACE_NAME]
    assert style["preference"] == "cell" and shown_at("beta", "vertices") == "faces"


def test_vertex_colouring_is_smooth_where_face_colouring_is_flat():
    r = analyze(S.irregular_torus_mesh(600))
    imgs = [render_analysis(r, show="K", size=(240, 180), options=SceneOptions(at=at, colorbar=False), axes=False)
            for at in ("faces", "vertices")]
    # interpolated colours: fewer abrupt jumps between neighbouring pixels on the surface
    jumps = []
    for img in imgs:
        x = img[..., :3].astype(float)
        d = np.abs(np.diff(x, axis=1)).sum(axis=2)
        on = (x[:, 1:].sum(axis=2) < 740) & (x[:, :-1].sum(axis=2) < 740)  # not the white background
        jumps.append(np.mean(d[on] > 40))
    assert jumps[1] < 0.85 * jumps[0], jumps


def test_the_vtk_mapper_interpolates_point_scalars():
    import pyvista as pv

    from congviz.scene.mesh import add_scene

    r = analyze(S.icosphere_mesh(2))
    plotter = pv.Plotter(off_screen=True, window_size=[100, 100])
    try:
        for at, mode in (("faces", "UseCellData"), ("vertices", "UsePointData")):
            actor = add_scene(plotter, build_scene(r, SceneOptions(show="H", at=at)))[SURFACE_NAME]
            assert actor.GetMapper().GetScalarModeAsString() == mode
    finally:
        plotter.close()
