"""The face lab driven for real (pytest-qt under Xvfb): handles, numbers, make-it-normal, presets,
states, the tour, Tools ▸ Face lab and the inspector's "Open in lab"."""

from __future__ import annotations

import gc

import numpy as np
import pytest
from app_helpers import wait_analysis

from congviz.core import lab as core_lab
from congviz.core.lab import LabState

pytest.importorskip("pyvistaqt")


@pytest.fixture
def lab(qtbot, dialogs):
    from congviz.app.lab import LabWindow

    win = LabWindow(LabState.from_preset("generic"))
    qtbot.addWidget(win)
    win.resize(1100, 800)
    win.show()
    qtbot.waitExposed(win)
    yield win
    win.close()
    gc.collect()


def _mesh_points(win, name):
    return np.asarray(win.scene.data[name].points).copy()


def test_dragging_a_tip_updates_numbers_and_objects(lab, qtbot):
    r0 = lab.numbers["residuals"]["v2"]
    bary0 = _mesh_points(lab, "barycenter_line")
    planes0 = _mesh_points(lab, "planes_P")
    b = lab.state.a[1] + lab.state.e[1] + np.array([0.25, 0.1, -0.05])
    lab.move_handle(1, b)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert np.allclose(lab.state.a[1] + lab.state.e[1], b)
    assert np.allclose(lab.tip_widgets[1].GetCenter(), b)
    expect = core_lab.residuals(lab.state.a, lab.state.e)["v2"]
    assert lab.numbers["residuals"]["v2"] == pytest.approx(expect, rel=1e-12)
    assert abs(lab.numbers["residuals"]["v2"] - r0) > 1e-3
    assert lab.text("Eq. 6* residual (v2)") == f"{expect:.3e}"
    assert not np.allclose(_mesh_points(lab, "barycenter_line"), bary0)
    assert not np.allclose(_mesh_points(lab, "planes_P"), planes0)
    # a handle on a_i moves the corner and keeps the tip
    lab.move_bases.setChecked(True)
    tip = lab.state.a[0] + lab.state.e[0]
    lab.move_handle(0, lab.state.a[0] + np.array([-0.1, 0.05, 0.0]), base=True)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert np.allclose(lab.state.a[0] + lab.state.e[0], tip)
    assert np.allclose(_mesh_points(lab, "face")[0], lab.state.a[0])


@pytest.mark.parametrize("version", [1, 2, 3])
def test_make_it_normal(lab, qtbot, version):
    lab.make_normal(version)
    assert lab.animating
    qtbot.waitUntil(lambda: not lab.animating, timeout=10000)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    r = lab.numbers["residuals"]
    key = {1: "v1", 2: "v2", 3: "v3"}[version]
    assert abs(r[key]) < 1e-12 and r["unit"] < 1e-12
    assert np.allclose(np.linalg.norm(lab.state.e, axis=1), 1.0, atol=1e-13)
    if version == 1:  # normal in the barycenter: its torsal planes are orthogonal (Prop. 3.1)
        assert lab.numbers["barycenter_torsal_cos"] < 1e-9
    else:  # v3 implies v2: principal trihedra exist for every λ (Prop. 3.2)
        assert lab.numbers["trihedron_cos"] < 1e-9
        for lam in (-1.0, 0.3, 2.0):
            lab.set_lam(lam)
            qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
            assert lab.numbers["trihedron_cos"] < 1e-9
    assert np.allclose(lab.tip_widgets[2].GetCenter(), lab.state.a[2] + lab.state.e[2])


@pytest.mark.slow
def test_every_preset_renders(lab, qtbot, tmp_path):
    lab.set_visible(core_lab.OBJECT_KEYS)
    for name in core_lab.PRESET_NAMES:
        lab.load_preset(name)
        qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
        img = lab.screenshot()
        assert img.ndim == 3 and img.shape[0] > 100
        # something besides the white background is drawn
        assert (np.abs(img[..., :3].astype(int) - 255).sum(axis=2) > 30).mean() > 0.02
        assert "face" in lab.scene.shown and "planes_P" in lab.scene.shown
    lab.load_preset("parabolic")
    lab.line.setCurrentIndex(1)  # the normal line N_λ
    lab.set_lam(0.0)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert any(fp["at_infinity"] for fp in lab.numbers["focal_points"])
    assert any("at infinity" in t for k, t in lab.rows if k.startswith("focal point"))


def test_saved_state_rerenders_identically(lab, qtbot, tmp_path):
    from congviz.scene.lab import render_state

    lab.load_preset("v2-normal")
    lab.set_visible(("vectors", "planes_P", "trihedron", "apex_line", "monge_cone", "focal_points"))
    lab.set_lam(0.8)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    path = tmp_path / "state.json"
    lab.save_state(path)
    st = core_lab.load_state(path)
    assert st.camera is not None and st.lam == pytest.approx(0.8, abs=0.01)
    img1 = render_state(st, tmp_path / "a.png", size=(400, 300))
    img2 = render_state(core_lab.load_state(path), tmp_path / "b.png", size=(400, 300))
    assert np.array_equal(img1, img2)
    # the window re-opens the state to the same numbers
    lab.set_state(st)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert lab.numbers["residuals"]["v2"] == pytest.approx(core_lab.residuals(st.a, st.e)["v2"], abs=1e-15)


def test_tour_sets_objects(lab, qtbot):
    assert lab.tour_step == -1 and not lab.tour_prev.isEnabled()  # the introduction
    lab.tour_next.click()
    assert lab.tour_step == 0
    for step in range(len(core_lab.TOUR)):
        lab.tour_go(step)
        qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
        assert set(lab.state.visible) == set(core_lab.TOUR[step][2])
        assert core_lab.TOUR[step][0] in lab.tour_text.toHtml()
        # each step sets the view: its camera, at the distance the step asks for
        from congviz.app.lab import tour_camera
        from congviz.scene.lab import camera_of

        want = tour_camera(lab.state, core_lab.TOUR[step][4])
        assert np.allclose(camera_of(lab.plotter)["position"], want["position"], atol=1e-9)
    assert not lab.tour_next.isEnabled()


def test_tools_menu_and_open_in_lab(window, qtbot, sphere_obj):
    window.open_path(sphere_obj)
    an = wait_analysis(qtbot, window)
    win = window.open_lab()  # no face selected: the generic preset
    qtbot.addWidget(win)
    assert win.state.preset == "generic"
    win.close()
    window.select_face(5)
    assert window.inspector_panel.lab_button.isEnabled()
    window.inspector_panel.lab_button.click()
    lab = window.lab_windows[-1]
    qtbot.addWidget(lab)
    f = an.mesh.faces[5]
    a = an.mesh.vertices[f]
    L = np.mean(np.linalg.norm(a - np.roll(a, 1, axis=0), axis=1))
    assert np.allclose(lab.state.e, an.normals[f])
    assert np.allclose(lab.state.a * L + a.mean(axis=0), a)
    # the lab's curvatures are the face's own (Eq. 13 on this face alone, not the analysis' Steiner-patch
    # mean), in units of its edge length
    from congviz.core.curvature import face_curvatures

    own = face_curvatures(an.mesh.vertices, an.mesh.faces, an.normals, 2)
    assert lab.numbers["H"] == pytest.approx(float(own.H[5]) * L, rel=1e-9)
    lab.close()


def test_drag_level_of_detail(lab, qtbot):
    lab.set_visible(("vectors", "planes_P", "focal_surface", "torsal_planes", "monge_cone"))
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    full = lab.scene.data["focal_sheet_1"].n_points
    lab.set_dragging(True)
    b = lab.state.a[2] + lab.state.e[2] + np.array([0.1, -0.2, 0.0])
    lab.move_handle(2, b)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    # still updated while dragging, coarser, heavy surfaces as wireframes
    assert lab.numbers["residuals"]["v2"] == pytest.approx(core_lab.residuals(lab.state.a, lab.state.e)["v2"])
    assert lab.scene.data["focal_sheet_1"].n_points < full
    assert lab.scene.actors["torsal_planes"].GetProperty().GetRepresentation() == 1  # VTK_WIREFRAME
    assert lab.scene.actors["planes_P"].GetProperty().GetOpacity() == 1.0  # opaque wireframe
    assert not lab.scene.actors["monge_cone"].GetProperty().GetLighting()  # unlit while dragging
    from congviz.app.lab import HANDLE_DRAG_RESOLUTION, HANDLE_RESOLUTION

    assert HANDLE_DRAG_RESOLUTION < HANDLE_RESOLUTION
    assert all(w.GetThetaResolution() == HANDLE_DRAG_RESOLUTION for w in lab.tip_widgets)  # coarser handles
    lab.set_dragging(False)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert all(w.GetThetaResolution() == w.GetPhiResolution() == HANDLE_RESOLUTION for w in lab.tip_widgets)
    assert lab.scene.actors["torsal_planes"].GetProperty().GetRepresentation() == 2  # VTK_SURFACE
    assert lab.scene.actors["planes_P"].GetProperty().GetOpacity() == pytest.approx(0.45)
    assert lab.scene.actors["monge_cone"].GetProperty().GetLighting()
    assert lab.scene.data["focal_sheet_1"].n_points > 0


def test_every_drawn_object_follows_a_drag(lab, qtbot):
    """What VTK draws is the current geometry for every object (no actor keeps a stale copy)."""
    from congviz.scene.lab import lab_objects

    lab.set_visible(core_lab.OBJECT_KEYS)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    for drag in (True, False):
        lab.set_dragging(drag)
        lab.move_handle(0, lab.state.a[0] + lab.state.e[0] + np.array([0.05, 0.12, 0.0]))
        qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
        want = lab_objects(lab.state, coarse=lab.scene.interactive)
        assert set(want) <= set(lab.scene.shown)
        for name, (ds, _) in want.items():
            drawn = lab.scene.actors[name].GetMapper().GetInput()
            assert drawn.GetNumberOfPoints() == ds.n_points, name
            pts = np.asarray(pv_points(drawn))
            assert np.allclose(pts, np.asarray(ds.points)), name
    lab.set_dragging(False)


def pv_points(vtk_poly):
    import pyvista as pv

    return pv.wrap(vtk_poly).points


STEPS = 5


def test_mouse_drag_through_vtk_events(lab, qtbot):
    """A drag as the interactor sees it: press on a tip's sphere widget, move, release (VTK picks and
    moves the widget itself; the lab follows, in the drag level of detail until the release).

    vtkSphereWidget::OnMouseMove maps the previous and the current mouse position to world points at
    the display depth of the camera's focal point and translates the sphere by their difference: a
    plane parallel to the view plane through the focal point, on which display → world is affine, so
    the whole drag moves the tip by exactly ``world(x + 40, y + 25) − world(x, y)``. (An earlier
    version of this test found 1.2× that: it computed the prediction after the drag, when the
    window had grown to its docks' minimum height, 778 → 938 viewport pixels = 1.206; the prediction
    is now taken on the viewport and camera of the drag, which the test checks stay fixed.)"""
    pl = lab.plotter
    lab.resize(1400, 900)  # a viewport wide enough for the default view's tips
    sizes = []

    def settled():  # the window has reached its final size (the docks' minimum height) and VTK knows it
        sizes.append((lab.size().width(), lab.size().height(), *pl.ren_win.GetSize()))
        return len(sizes) > 3 and len(set(sizes[-3:])) == 1 and sizes[-1][2:] == (pl.width(), pl.height())

    qtbot.waitUntil(settled, timeout=5000)
    pl.render()
    iren = pl.iren.interactor
    ren = pl.renderer
    tips0 = lab.state.a + lab.state.e

    def display(p):
        ren.SetWorldPoint(*p, 1.0)
        ren.WorldToDisplay()
        return np.array(ren.GetDisplayPoint())

    W, H = ren.GetSize()
    xy = np.array([display(p)[:2] for p in tips0])
    # the tip farthest (on screen) from the other two, inside the viewport with room for the drag
    inside = [30 < xy[i][0] < W - 60 and 30 < xy[i][1] < H - 40 for i in range(3)]
    assert any(inside)
    sep = [min(np.linalg.norm(xy[i] - xy[j]) for j in range(3) if j != i) if inside[i] else -1 for i in range(3)]
    i = int(np.argmax(sep))
    x, y = (int(round(c)) for c in xy[i])
    z = display(np.array(pl.camera.GetFocalPoint()))[2]

    def world(px, py):
        ren.SetDisplayPoint(px, py, z)
        ren.DisplayToWorld()
        w = np.array(ren.GetWorldPoint())
        return w[:3] / w[3]

    want = world(x + 40, y + 25) - world(x, y)  # on the viewport and camera of the drag
    view = (ren.GetSize(), pl.camera.GetPosition(), pl.camera.GetFocalPoint(), pl.camera.GetViewUp())
    seen = []
    lab.stateChanged.connect(lambda: seen.append(lab.dragging))
    iren.SetEventInformation(x, y, 0, 0, "\0", 0, None)
    iren.InvokeEvent("LeftButtonPressEvent")
    assert lab.dragging
    for k in range(1, STEPS + 1):
        iren.SetEventInformation(x + 40 * k // STEPS, y + 25 * k // STEPS, 0, 0, "\0", 0, None)
        iren.InvokeEvent("MouseMoveEvent")
        # run the coalesced update here rather than spinning the event loop: under Xvfb the real
        # pointer would send its own mouse moves into the drag
        assert lab._pending
        lab._timer.stop()
        lab._do_update()
        assert (ren.GetSize(), pl.camera.GetPosition(), pl.camera.GetFocalPoint(), pl.camera.GetViewUp()) == view
    iren.InvokeEvent("LeftButtonReleaseEvent")
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert not lab.dragging
    tips = lab.state.a + lab.state.e
    moved = np.linalg.norm(tips - tips0, axis=1)
    assert moved[i] > 1e-3 and np.all(np.delete(moved, i) == 0)  # that tip followed the mouse, only it
    assert np.allclose(lab.tip_widgets[i].GetCenter(), tips[i])
    # exactly the mouse's (40, 25) pixels on the focal plane (vtkSphereWidget's rule), to round-off
    assert np.linalg.norm(tips[i] - tips0[i] - want) <= 1e-9 * np.linalg.norm(want)
    assert True in seen and seen[-1] is False  # updates while dragging, then the full-detail one
    assert lab.numbers["residuals"]["v2"] == pytest.approx(core_lab.residuals(lab.state.a, lab.state.e)["v2"])


def test_numbers_panel_follows_without_relayout(lab, qtbot):
    """The numbers are painted by one widget: a drag changes its rows, not its size (no dock relayout)."""
    from qtpy.QtWidgets import QApplication

    panel = lab.numbers_panel
    assert panel.rows == lab.rows and "Eq. 6* residual (v2)" in panel.text()
    size = panel.size()
    for k in range(3):
        lab.move_handle(0, lab.state.a[0] + lab.state.e[0] + np.array([0.03, 0.02 * k, 0.0]))
        qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
        assert panel.rows == lab.rows
        assert f"Eq. 6* residual (v2): {lab.text('Eq. 6* residual (v2)')}" in panel.text()
    QApplication.processEvents()
    assert panel.size() == size
    panel.actions()[0].trigger()  # Copy the numbers
    assert QApplication.clipboard().text() == panel.text()
    img = panel.grab().toImage()
    assert img.width() > 100 and img.height() >= len(lab.rows) * 10


def test_drag_renders_in_the_next_event_loop_turn(lab, qtbot):
    """While dragging, an update computes the objects, its render runs in the next turn of the event
    loop and the numbers in the turn after that (input in between is taken in); outside a drag it
    all happens at once."""
    lab.set_dragging(True)
    n = len(lab.update_split)
    before = lab.numbers["residuals"]["v2"]
    lab.move_handle(1, lab.state.a[1] + lab.state.e[1] + np.array([0.02, 0.01, 0.0]))
    expect = core_lab.residuals(lab.state.a, lab.state.e)["v2"]
    assert abs(expect - before) > 1e-6
    assert lab._pending
    lab._timer.stop()
    lab._do_update()
    assert lab._render_pending and lab.busy and len(lab.update_split) == n  # computed, not yet drawn
    assert lab.numbers["residuals"]["v2"] == before  # the numbers come after the picture
    lab._render_timer.stop()
    lab._do_render()
    assert len(lab.update_split) == n + 1 and lab._numbers_pending and lab.busy
    assert lab.numbers["residuals"]["v2"] == before
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert lab.numbers["residuals"]["v2"] == pytest.approx(expect)
    assert lab.numbers_panel.rows == lab.rows
    lab.set_dragging(False)
    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    assert len(lab.update_split) == n + 2 and not lab._render_pending


BOTH_VIEWPORTS = r"""
import time, numpy as np
from qtpy.QtWidgets import QApplication
app = QApplication.instance() or QApplication(["t"])
from pyvistaqt import QtInteractor
from congviz.app.lab import LabWindow
from congviz.core.lab import LabState
wins = [LabWindow(LabState.from_preset("generic"), native=n) for n in (True, False)]
assert type(wins[0].plotter).__name__ == "NativeViewport" and isinstance(wins[1].plotter, QtInteractor)
for w in wins:
    w.resize(1100, 800); w.show()
for _ in range(30): app.processEvents(); time.sleep(0.01)
for w in wins:
    w.set_dragging(True)
    w.move_handle(0, w.state.a[0] + w.state.e[0] + np.array([0.1, 0.05, 0.0]))
    while w.busy: app.processEvents()
    w.set_dragging(False)
    while w.busy: app.processEvents()
assert np.allclose(wins[0].state.e, wins[1].state.e)
a, b = (w.screenshot().astype(float) for w in wins)
assert a.shape == b.shape and (a < 250).mean() > 0.01, (a.shape, b.shape)
assert np.mean(np.abs(a - b)) < 2.0, np.mean(np.abs(a - b))
for w in wins: w.close()
print("ok")
"""


@pytest.mark.slow
def test_native_viewport_on_x11_and_the_pyvistaqt_fallback(lab, monkeypatch):
    """Under Xvfb (Qt's xcb platform) the lab draws into a native VTK child window; with
    ``native=False`` (or CONGVIZ_LAB_VIEWPORT=qt) into pyvistaqt's QOpenGLWidget. Both show the same
    picture after the same drag (in a subprocess: the two kinds of lab window side by side in one
    process left the later app tests' GL state broken, which no user session does)."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    from pyvistaqt import QtInteractor
    from qtpy.QtCore import Qt

    from congviz.app.native_view import native_supported

    assert native_supported() and type(lab.plotter).__name__ == "NativeViewport"
    assert not isinstance(lab.plotter, QtInteractor) and lab.plotter.testAttribute(Qt.WA_PaintOnScreen)
    monkeypatch.setenv("CONGVIZ_LAB_VIEWPORT", "qt")
    assert not native_supported()
    monkeypatch.delenv("CONGVIZ_LAB_VIEWPORT")
    root = Path(__file__).resolve().parents[2]
    p = subprocess.run([sys.executable, "-c", BOTH_VIEWPORTS], env={**os.environ, "PYTHONPATH": str(root)},
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]


def test_grab_window_includes_the_3d_view(lab, qtbot):
    """A native child window is not in ``QWidget.grab()``; :meth:`grab_window` paints it in."""
    from qtpy.QtCore import QPoint

    qtbot.waitUntil(lambda: not lab.busy, timeout=5000)
    img = lab.grab_window()
    shot = lab.screenshot()
    at = lab.plotter.mapTo(lab, QPoint(0, 0))
    h, w = shot.shape[:2]
    got = np.array([[img.pixelColor(at.x() + x, at.y() + y).getRgb()[:3] for x in range(0, w, 37)]
                    for y in range(0, h, 41)], dtype=float)
    assert np.mean(np.abs(got - shot[::41, ::37, :3]) > 8) < 0.01  # the same picture (a re-render)
    assert (got < 250).mean() > 0.005  # not blank: something of the scene is in there


def test_native_viewport_uses_qtpys_binding_when_another_is_loaded(qtbot):
    """VTK's Qt widget picks its binding from ``sys.modules`` when first imported (PySide6 first):
    with PySide6 merely imported into a PyQt5 process, the lab must still get a widget of qtpy's
    binding (this failed in the full suite, after a test's ``importorskip("PySide6...")``)."""
    import importlib

    import qtpy
    import vtkmodules.qt

    if qtpy.API_NAME == "PySide6":
        pytest.skip("the process already runs PySide6")
    pytest.importorskip("PySide6.QtCore")
    vtkmodules.qt.PyQtImpl = "PySide6"  # as if VTK's module had been imported with PySide6 loaded
    mod = importlib.reload(importlib.import_module("vtkmodules.qt.QVTKRenderWindowInteractor"))
    assert mod.PyQtImpl == "PySide6"
    from congviz.app.lab import LabWindow

    win = LabWindow(LabState.from_preset("generic"))
    qtbot.addWidget(win)
    try:
        assert type(win.plotter).__name__ == "NativeViewport"
        win.show()
        qtbot.waitExposed(win)
        assert (win.screenshot() < 250).mean() > 0.005
    finally:
        win.close()
    assert importlib.import_module("vtkmodules.qt.QVTKRenderWindowInteractor").PyQtImpl == qtpy.API_NAME

