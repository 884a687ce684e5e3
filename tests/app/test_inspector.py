"""The face inspector through a real window: a real click picks a face, the panel shows the core's
numbers for it, the λ slider moves the trihedron along the apex line, ``--inspect-face``."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from app_helpers import wait_analysis

pytestmark = pytest.mark.gui


def _click(qtbot, viewport, point):
    """A real left click (press + release) on the viewport at the pixel showing the world ``point``."""
    from qtpy.QtCore import QPoint, Qt

    w = viewport.widget
    ratio = w.devicePixelRatioF() if hasattr(w, "devicePixelRatioF") else 1.0
    x, y = viewport.display_position(point)
    height = viewport.plotter.render_window.GetSize()[1]
    pos = QPoint(int(round(x / ratio)), int(round((height - 1 - y) / ratio)))
    qtbot.mouseClick(w, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, pos)


def front_face(viewport, mesh):
    """A face near the middle of the view that faces the camera (its barycenter is on screen)."""
    view = viewport.view_direction()
    bc = mesh.face_barycenters
    facing = mesh.face_normals @ view > 0.85
    w, h = viewport.plotter.render_window.GetSize()
    best, best_d = None, np.inf
    for f in np.flatnonzero(facing):
        x, y = viewport.display_position(bc[f])
        d = (x - w / 2) ** 2 + (y - h / 2) ** 2
        if d < best_d:
            best, best_d = int(f), d
    return best


def test_click_selects_face_with_core_numbers(qtbot, window, torus_obj):
    from congviz.core.curvature import face_curvatures
    from congviz.core.focal import face_geometry

    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    window.viewport.view("xy")  # top view: the torus' upper faces look at the camera
    f = front_face(window.viewport, a.mesh)
    assert f is not None
    seen = []
    window.faceSelected.connect(seen.append)
    _click(qtbot, window.viewport, a.mesh.face_barycenters[f])
    qtbot.waitUntil(lambda: bool(seen), timeout=60000)
    assert window.selected_face == f

    fg = face_geometry(a.mesh.vertices, a.mesh.faces, a.normals, f, version=2)
    own = face_curvatures(a.mesh.vertices, a.mesh.faces, a.normals, 2)  # the face alone (Eq. 13)
    ip = window.inspector_panel
    assert a.patch == "curved"  # the default: the panel's numbers are Steiner-patch means
    for q in ("H", "K", "k1", "k2", "beta", "residual"):
        assert getattr(fg, q) == pytest.approx(float(getattr(own, q)[f]), rel=1e-12, abs=1e-15)
        assert ip.values[q] == pytest.approx(float(a.quantity(q)[f]), rel=1e-12, abs=1e-15)
    assert ip.text("this face alone (Eq. 13)").startswith(f"H {fg.H:.4g}, K {fg.K:.4g}")
    assert ip.values["asymmetry"] == pytest.approx(float(a.curvatures.asymmetry[f]))
    assert ip.text("face") == str(f)
    assert ip.text("H") == f"{a.H[f]:.6g}" and ip.text("K") == f"{a.K[f]:.6g}"
    # Prop. 4.2: the focal λ next to 1/k_i (and the distance from the face plane)
    for i, k in enumerate((fg.k1, fg.k2)):
        row = ip.text(f"focal λ {i + 1}")
        assert f"{fg.focal_distances['measured'][i]:.6g}" in row and f"1/k{i + 1} = {1 / k:.6g}" in row
    assert ip.text("flags") == "none"  # a torus face is neither umbilic nor parabolic
    assert ip.text("dir1 (k1)").startswith("(")

    names = window.viewport.extra_names()
    for n in ("inspect:highlight", "inspect:outline", "inspect:vertex_lines", "inspect:focal_points",
              "inspect:trihedron", "inspect:apex_line"):
        assert n in names
    # the objects are sized relative to the face: the highlight is the face itself, lifted a little
    hl = window.viewport.plotter.actors["inspect:highlight"].mapper.dataset
    assert np.allclose(np.asarray(hl.points).mean(axis=0), a.mesh.face_barycenters[f], atol=0.05 * fg.size)
    # each diagnostic toggles
    ip.checks["focal_points"].setChecked(False)
    assert "inspect:focal_points" not in window.viewport.extra_names()
    ip.checks["monge_cone"].setChecked(True)
    assert "inspect:monge_cone" in window.viewport.extra_names()
    ip.checks["focal_points"].setChecked(True)
    assert "inspect:focal_points" in window.viewport.extra_names()

    # a drag is a rotation, not a pick; Clear removes the selection
    ip.clear_button.click()
    assert window.selected_face is None and not window.viewport.extra_names()
    assert seen[-1] == -1


def test_lambda_slider_moves_trihedron_along_apex_line(qtbot, window, torus_obj):
    from congviz.core.focal import apex

    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    assert window.select_face(123, zoom=True)
    rep = window.report
    fg = rep.fg
    p0, d = (np.asarray(x) for x in fg.apex_line)
    ip = window.inspector_panel
    apexes = []
    for value in (-600, 0, 300, 900):
        ip.lam_slider.setValue(value)
        lam = ip.lam()
        assert lam == pytest.approx(value / ip.SLIDER * ip.lam_max)
        assert ip.lam_label.text().startswith("λ = ")
        want, ok = apex(fg.corners, fg.vectors, lam)
        assert ok

        def drawn():
            return np.asarray(window.viewport.plotter.actors["inspect:trihedron_apex"].mapper.dataset.center)

        # the drawing follows the slider (allow queued events to be processed under load)
        qtbot.waitUntil(lambda w=want: np.linalg.norm(drawn() - w) < 1e-3 * fg.size, timeout=10000)
        c = drawn()
        # on the apex line (Prop. 3.3)
        r = c - p0
        assert np.linalg.norm(r - (r @ d) * d) < 1e-2 * fg.size
        apexes.append(c)
    steps = np.diff(np.asarray(apexes) @ d)
    assert np.all(steps > 0.1 * fg.size)  # it moves, monotonically along the line
    # the camera was zoomed to the face: it looks at the face from its front side
    cam = window.viewport.camera_state()
    assert (np.asarray(cam["position"]) - np.asarray(cam["focal_point"])) @ fg.normal > 0
    assert np.linalg.norm(np.asarray(cam["focal_point"]) - a.mesh.face_barycenters[123]) < 40 * fg.size


@pytest.mark.slow
def test_inspect_face_cli(tmp_path):
    import os

    from app_helpers import write_obj
    from qtpy.QtGui import QImage

    from congviz.core.surfaces import torus_mesh

    if not os.environ.get("DISPLAY"):
        pytest.skip("no DISPLAY (pytest-xvfb not active)")
    mesh = write_obj(tmp_path / "torus.obj", torus_mesh(48, 24))
    out = tmp_path / "face.png"
    r = subprocess.run([sys.executable, "-m", "congviz", "view", mesh, "--inspect-face", "40", "--screenshot",
                        str(out), "--size", "900x600"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    img = QImage(str(out))
    assert (img.width(), img.height()) == (900, 600)
    r = subprocess.run([sys.executable, "-m", "congviz", "view", mesh, "--inspect-face", "99999", "--screenshot",
                        str(tmp_path / "x.png")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "out of range" in r.stderr and "Traceback" not in r.stderr
