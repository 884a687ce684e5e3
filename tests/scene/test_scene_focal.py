"""PyVista builders for one face's focal geometry (off-screen, no window)."""

from __future__ import annotations

import numpy as np
import pyvista as pv

from congviz.core import focal as fc
from congviz.scene.focal import add_scene, default_extent, face_geometry_scene, orthogonal_mesh_polydata

pv.OFF_SCREEN = True
ONE = np.array([[0, 1, 2]])


def _normal_face(seed=0):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(3, 3))
    n = np.cross(a[1] - a[0], a[2] - a[0])
    e = n / np.linalg.norm(n) + 0.3 * rng.normal(size=(3, 3))
    G = np.stack([a[2] - a[1], a[0] - a[2], a[1] - a[0]])
    return a, e - (np.sum(G * e) / np.sum(G * G)) * G


def test_scene_objects_non_empty():
    a, e = _normal_face()
    fg = fc.face_geometry(a, ONE, e, 0)
    scene = face_geometry_scene(fg)
    expected = {
        "face", "planes_P", "normal_line", "barycenter_line", "focal_points", "principal_dir1", "principal_dir2",
        "torsal_planes", "trihedron", "apex_line", "apex_points", "normals_conic", "normal_lines", "monge_cone",
        "focal_surface", "regression_curve", "regression_parabola",
    }  # fmt: skip
    assert expected <= set(scene)
    for name, (ds, style) in scene.items():
        assert isinstance(ds, pv.DataSet), name
        assert ds.n_points > 0 and ds.n_cells > 0, name
        assert np.all(np.isfinite(ds.points)), name
        assert "color" in style
    assert scene["monge_cone"][0].n_cells > 100 and scene["focal_surface"][0].n_cells > 50
    # sized relative to the face: everything within a ball of a few extents
    h = default_extent(fg)
    c = a.mean(axis=0)
    for name, (ds, _) in scene.items():
        assert np.linalg.norm(ds.points - c, axis=1).max() <= 4 * h, name


def test_scene_include_and_degenerate_faces():
    a, e = _normal_face(1)
    fg = fc.face_geometry(a, ONE, e, 0)
    scene = face_geometry_scene(fg, include=["face", "monge_cone"])
    assert set(scene) == {"face", "monge_cone"}
    # sphere face: no Monge cone / focal surface (the planes P_λ are parallel), the rest is drawn
    R = 2.0
    V = np.array([[R, 0, 0], [0, R, 0], [0, 0, R]]) / np.sqrt(1.0)
    V = V / np.linalg.norm(V, axis=1, keepdims=True) * R
    fg = fc.face_geometry(V, ONE, V / R, 0)
    scene = face_geometry_scene(fg)
    assert "monge_cone" not in scene
    assert {"face", "focal_points", "normal_line", "trihedron"} <= set(scene)


def test_add_scene_and_orthogonal_mesh():
    a, e = _normal_face(2)
    fg = fc.face_geometry(a, ONE, e, 0)
    scene = face_geometry_scene(fg, include=["face", "normal_line", "focal_points", "monge_cone"])
    pl = pv.Plotter(off_screen=True)
    actors = add_scene(pl, scene)
    assert len(actors) == len(scene)
    pl.close()
    om = fc.orthogonal_mesh(a, ONE, e)
    poly = orthogonal_mesh_polydata(om, ONE)
    assert poly.n_cells == 1 and "beta" in poly.cell_data and "lambda" in poly.point_data
