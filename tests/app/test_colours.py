"""The window's public view state and error handler one colour-range rule
for the single and compare views, line caches keyed by (source, settings, kind, spacing), errors to
a handler given to the constructor, and the session mapping using public state only."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest
from app_helpers import wait_analysis

APP = Path(__file__).resolve().parents[2] / "congviz" / "app"


def test_one_rule_locked_else_user_else_automatic():
    from congviz.app.colours import ColourState

    c = ColourState()
    asked = []

    def auto(symmetric):
        asked.append(symmetric)
        return (-3.0, 3.0)

    assert c.clim("H", auto) == (-3.0, 3.0) and asked == [True]  # H is signed: symmetric by default
    assert c.clim("K", lambda sym: None) is None
    c.set_user("H", -1, 2)
    assert c.clim("H", auto) == (-1.0, 2.0)
    c.lock("H", (-0.5, 0.5))
    assert c.clim("H", auto) == (-0.5, 0.5)
    c.set_user("H", -0.25, 0.25)  # a locked range moves with the user's edit
    assert c.clim("H", auto) == (-0.25, 0.25) == c.locked["H"]
    c.new_result()  # user ranges last one result, locked ones stay
    assert c.clim("H", auto) == (-0.25, 0.25)
    c.set_automatic("H")
    assert c.clim("H", auto) == (-3.0, 3.0)
    c.set_symmetric("H", False)
    c.clim("H", auto)
    assert asked[-1] is False
    c.set_cmap("H", "viridis")
    assert c.cmap("H") == "viridis"
    c.set_cmap("H", "")
    assert c.cmap("H") != "viridis"
    snap = c.snapshot()
    c.set_user("K", 0, 1)
    c.restore(snap)
    assert "K" not in c.user
    s = c.to_session()
    d = ColourState()
    d.apply_session(s)
    d.add_user_ranges(s["user_ranges"])
    assert d.snapshot() == c.snapshot()


@pytest.mark.slow
def test_single_and_compare_views_share_the_rule(qtbot, window, torus_obj):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.set_compare_variants(("v2", "jet"))
    window.set_compare_mode(True)
    qtbot.waitUntil(lambda: window.compare_result is not None and not window.busy, timeout=120000)
    auto_single, auto_compare = window.clim_for("H"), window.compare_clim()
    assert auto_single != auto_compare  # automatic: one analysis vs. all variants
    window.set_user_range(-0.5, 0.75)
    assert window.clim_for("H") == window.compare_clim() == (-0.5, 0.75)
    assert window.compare.clim_shown == (-0.5, 0.75)
    window.set_lock(True)
    window.auto_range()
    assert window.clim_for("H") == auto_single and window.compare_clim() == auto_compare
    window.set_compare_mode(False)


def test_line_cache_is_keyed_by_source_settings_kind_spacing(qtbot, window, torus_obj):
    from dataclasses import replace

    window.overlay_panel.set_lines_kind("principal")
    window.open_path(torus_obj)
    qtbot.waitUntil(lambda: window.lines is not None and not window.busy, timeout=120000)
    first = window.lines
    key = window.state.result_key()
    spacing = round(window.line_overlay.spacing(), 12)
    assert key == (window.source.key, window.analysis.settings)
    assert window.line_jobs.cached((*key, "principal", spacing)) is first
    s = window.current_settings()
    window.settings_panel.set_settings(replace(s, max_iterations=s.max_iterations + 1))
    window.run()
    qtbot.waitUntil(lambda: window.lines is not None and window.lines is not first and not window.busy,
                    timeout=120000)
    window.settings_panel.set_settings(s)
    window.run()  # back to the first settings: the same analysis and the same lines, from the caches
    qtbot.waitUntil(lambda: window.lines is first and not window.busy, timeout=60000)
    assert np.array_equal(window.lines.points, first.points)


def test_errors_go_to_the_handler_given_to_the_window(qtbot, qsettings, dialogs):
    from congviz.app.window import MainWindow

    errors, warnings = [], []
    win = MainWindow(qsettings=qsettings, persist=False, error_handler=errors.append,
                     warning_handler=warnings.append)
    qtbot.addWidget(win)
    win.files.export_lines("x.vtp")  # nothing to export
    win.report_warning("mesh changed")
    assert errors == ["no lines to export"] and win.errors == errors
    assert warnings == ["mesh changed"] and dialogs == []  # no message box
    win.set_error_handler(None)
    win.files.save_results("x.npz")
    assert dialogs and "nothing to save" in dialogs[-1][1]
    win.close()


def _private_uses(path: Path, names=("win",)) -> list[str]:
    tree = ast.parse(path.read_text())
    return [f"{path.name}:{n.lineno} {n.value.id}.{n.attr}" for n in ast.walk(tree)
            if isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id in names
            and n.attr.startswith("_")]


def test_session_mapping_and_main_use_public_window_state_only():
    """app/session.py and app/main.py neither read nor write the window's private attributes
    (no ``win._cmap/_locked/_pending_session``, no monkeypatched ``win._error``)."""
    assert _private_uses(APP / "session.py") == []
    assert _private_uses(APP / "main.py") == []


def test_reading_the_camera_does_not_move_it(qtbot, window, torus_obj):
    """Copy camera, Save session and compare mode read the camera; that used to reset an unmarked
    pyvista camera to the bounds of everything drawn (the inspector's long lines: a zoomed-out view)."""
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    assert window.select_face(10)
    cam = window.viewport.plotter.renderer.GetActiveCamera()
    before = cam.GetPosition()
    state = window.camera.state()
    assert cam.GetPosition() == before and np.allclose(state["position"], before)
    window.set_compare_variants(("v2", "jet"))
    window.set_compare_mode(True)
    qtbot.waitUntil(lambda: window.compare_result is not None and not window.busy, timeout=120000)
    assert np.allclose(window.camera.state()["position"], before)  # the compare views look from the same place
    window.set_compare_mode(False)
    assert np.allclose(window.viewport.camera_state()["position"], before)
