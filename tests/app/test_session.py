"""Session files: save, reopen pixel for pixel, a changed mesh warns, data only; camera as text;
lines exported as .vtp; the headless re-render."""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from app_helpers import wait_analysis

pytestmark = pytest.mark.gui


def _new_window(qtbot, qsettings):
    from congviz.app.window import MainWindow

    win = MainWindow(qsettings=qsettings, persist=False)
    qtbot.addWidget(win)
    win.resize(1000, 700)
    win.show()
    qtbot.waitExposed(win)
    return win


def _prepare(qtbot, window, mesh):
    window.open_path(mesh)
    wait_analysis(qtbot, window)
    window.set_quantity("K")
    window.set_user_range(-1.5, 2.0)
    window.overlay_panel.edges.setChecked(True)
    assert window.select_face(321, zoom=True)
    window.inspector_panel.checks["torsal_planes"].setChecked(True)
    window.inspector_panel.lam_slider.setValue(350)
    cam = window.viewport.camera_state()
    cam["position"] = list(np.asarray(cam["position"]) * 1.1)
    window.viewport.set_camera_state(cam)
    return cam


def _diff(a, b) -> float:
    """Share of pixels differing by more than 24 (of 255) in some channel."""
    assert a.shape == b.shape
    return float(np.mean(np.any(np.abs(a.astype(int) - b.astype(int)) > 24, axis=-1)))


@pytest.mark.slow
def test_session_roundtrip_pixel_for_pixel(qtbot, window, qsettings, torus_obj, tmp_path):
    from congviz.scene.session import read_session, render_session

    cam = _prepare(qtbot, window, torus_obj)
    path = tmp_path / "fig.congviz.json"
    assert window.files.save_session(path)
    img1 = window.viewport.screenshot()
    lam = window.inspector_panel.lam()

    raw = json.loads(path.read_text())  # plain JSON, data only
    assert raw["format"] == "congviz-session" and raw["mesh"]["relative"] == "torus.obj"
    assert raw["mesh"]["sha256"] == hashlib.sha256(open(torus_obj, "rb").read()).hexdigest()
    assert raw["quantity"] == "K" and raw["user_ranges"]["K"] == [-1.5, 2.0]
    assert raw["inspector"]["face"] == 321 and "torsal_planes" in raw["inspector"]["diagnostics"]
    assert raw["settings"]["normality"] == 2 and raw["overlays"]["edges"] is True
    assert np.allclose(raw["camera"]["position"], cam["position"])

    # headless re-render of the session == the window's own off-screen export
    out = tmp_path / "headless.png"
    assert render_session(path, out, size=(500, 400)) == []
    exported = tmp_path / "export.png"
    assert window.files.export_screenshot(exported, size=(500, 400))
    import matplotlib.image as mpimg

    h = (mpimg.imread(out)[..., :3] * 255).round().astype(np.uint8)
    e = (mpimg.imread(exported)[..., :3] * 255).round().astype(np.uint8)
    assert h.shape == (400, 500, 3) and _diff(h, e) < 0.002
    window.close()

    win2 = _new_window(qtbot, qsettings)
    assert win2.files.open_session(path)
    qtbot.waitUntil(lambda: win2.analysis is not None and not win2.busy, timeout=60000)
    assert win2.quantity() == "K" and win2.shown_clim == (-1.5, 2.0)
    assert win2.selected_face == 321 and win2.inspector_panel.lam() == pytest.approx(lam, rel=1e-2)
    assert win2.overlay_panel.edges.isChecked()
    assert np.allclose(win2.viewport.camera_state()["position"], cam["position"])
    img2 = win2.viewport.screenshot()
    assert img1.shape == img2.shape
    assert _diff(img1, img2) < 0.002, _diff(img1, img2)
    assert read_session(path)["inspector"]["face"] == 321
    win2.close()


@pytest.mark.slow
def test_changed_mesh_opens_with_warning(qtbot, window, qsettings, torus_obj, tmp_path, dialogs):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    path = tmp_path / "s.json"
    assert window.files.save_session(path)
    window.close()
    with open(torus_obj, "a") as fh:
        fh.write("# edited\n")
    win2 = _new_window(qtbot, qsettings)
    assert win2.files.open_session(path)
    qtbot.waitUntil(lambda: win2.analysis is not None and not win2.busy, timeout=60000)
    assert any("changed" in text and "sha256" in text for _, text in dialogs)
    assert win2.warnings and win2.source.label == "torus.obj"
    win2.close()
    os.remove(torus_obj)
    win3 = _new_window(qtbot, qsettings)
    assert not win3.files.open_session(path)
    assert "no such file" in dialogs[-1][1]
    win3.close()


@pytest.mark.parametrize("text, words", [
    ("{not json", "not a JSON file"),
    ('{"format": "pickle"}', "not a congviz session"),
    ('{"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, "quantity": "__import__(\'os\')"}',
     "quantity: unknown"),
    ('{"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, "settings": {"normality": "2"}}',
     "settings.normality"),
    ('{"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, "camera": {"position": [0, 0]}}',
     "camera.position"),
    ('{"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, '
     '"user_ranges": {"K": [2, 1]}}', "high must be above low"),
    ('{"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, "settings": {"regularization": -1}}',
     "settings.regularization: -1 is out of range (expected 0 ≤ x)"),  # a bound on one side only
])
def test_bad_session_files(tmp_path, text, words):
    from congviz.scene.session import SessionError, read_session

    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(SessionError, match="bad.json") as err:
        read_session(p)
    assert words in str(err.value)


@pytest.mark.parametrize("where, patch, key", [
    ("session", {"colour_map": {}}, "colour_map"),
    ("mesh", {"mesh": {"path": "x.obj", "pth": "y.obj"}}, "pth"),
    ("settings", {"settings": {"normalty": 2}}, "normalty"),
    ("overlays", {"overlays": {"edgs": True}}, "edgs"),
    ("inspector", {"inspector": {"lamda": 0.5}}, "lamda"),
    ("compare", {"compare": {"enable": True}}, "enable"),
    ("camera", {"camera": {"position": [1, 0, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 1], "zoom": 2}},
     "zoom"),
])
def test_unknown_session_keys_are_rejected(tmp_path, where, patch, key):
    """A misspelt key is an error naming it (one line), not silently dropped."""
    from congviz.scene.session import SessionError, read_session

    p = tmp_path / "typo.json"
    p.write_text(json.dumps({"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj"}, **patch}))
    with pytest.raises(SessionError) as err:
        read_session(p)
    msg = str(err.value)
    assert msg.startswith(f"{p}: {where}: unknown key {key!r}") and "\n" not in msg


def test_old_valid_sessions_still_load(tmp_path):
    """Older valid session files (a version-1 file with only some sections, settings without
    patch/exact_normality) still load, with the defaults filled in."""
    from congviz.core.analysis import AnalysisSettings
    from congviz.scene.session import read_session

    old = {"format": "congviz-session", "version": 1, "mesh": {"path": "x.obj", "relative": "x.obj", "sha256": None},
           "settings": {"normality": 1, "normals": "area", "regularization": 0.001, "free_boundary": False,
                        "method": "congruence", "max_iterations": 30, "move_vertices": False, "weights": {}},
           "quantity": "K", "cmaps": {"K": "viridis"}, "symmetric": {}, "user_ranges": {"K": [-1, 1]},
           "locked_ranges": {}, "overlays": {"edges": True, "normals": False, "crosses": False, "offset": False,
                                             "t_slider": 100, "lines": "principal", "density": 30},
           "inspector": {"face": 3, "lambda": 0.1, "diagnostics": None, "extent": 4.0, "see_through": False},
           "compare": {"enabled": False, "variants": ["v1", "v2"]}, "camera": None,
           "viewport_size": [800, 600], "window_size": None}
    p = tmp_path / "old.json"
    p.write_text(json.dumps(old))
    d = read_session(p)
    assert d["settings"] == AnalysisSettings(normality=1, normals="area", regularization=0.001)
    assert d["quantity"] == "K" and d["user_ranges"] == {"K": (-1.0, 1.0)} and d["inspector"]["face"] == 3
    minimal = tmp_path / "minimal.json"
    minimal.write_text(json.dumps({"format": "congviz-session", "version": 1, "mesh": {"sample": "torus"}}))
    assert read_session(minimal)["settings"] == AnalysisSettings()


def test_camera_copy_paste_and_export_lines(qtbot, window, torus_obj, tmp_path, dialogs):
    from congviz.scene.session import camera_from_text

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    text = window.camera.copy()
    from qtpy.QtWidgets import QApplication

    assert QApplication.clipboard().text() == text
    before = window.viewport.camera_state()
    assert np.allclose(camera_from_text(text)["position"], before["position"])
    window.viewport.view("xy")
    assert not np.allclose(window.viewport.camera_state()["position"], before["position"])
    assert window.camera.paste()
    assert np.allclose(window.viewport.camera_state()["position"], before["position"])
    assert not window.camera.paste("print('hello')")
    assert "camera" in dialogs[-1][1]

    window.overlay_panel.set_lines_kind("principal")
    qtbot.waitUntil(lambda: window.lines is not None and not window.busy, timeout=60000)
    assert window.files.export_lines(tmp_path / "lines.vtp")
    import pyvista as pv

    back = pv.read(tmp_path / "lines.vtp")
    assert back.n_lines == window.lines.n_lines or back.n_cells > 0


@pytest.mark.slow
def test_view_session_cli(tmp_path, qtbot, window, torus_obj):
    if not os.environ.get("DISPLAY"):
        pytest.skip("no DISPLAY (pytest-xvfb not active)")
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    assert window.select_face(5)
    path = tmp_path / "s.json"
    assert window.files.save_session(path)
    out = tmp_path / "s.png"
    r = subprocess.run([sys.executable, "-m", "congviz", "view", "--session", str(path), "--screenshot", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert out.stat().st_size > 10000
    bad = tmp_path / "bad.json"
    bad.write_text("[]")
    r = subprocess.run([sys.executable, "-m", "congviz", "view", "--session", str(bad), "--screenshot", str(out)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "bad.json" in r.stderr and "Traceback" not in r.stderr
