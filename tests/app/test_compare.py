"""Compare mode: linked views (one camera), one shared colour range, picking selects in all."""

from __future__ import annotations

import numpy as np
import pytest
from app_helpers import wait_analysis

pytestmark = pytest.mark.gui


def _drag(qtbot, widget, start, end, steps=8):
    """A real left-button drag (press, moves, release) on a VTK widget."""
    from qtpy.QtCore import QEvent, QPoint, QPointF, Qt
    from qtpy.QtGui import QMouseEvent
    from qtpy.QtWidgets import QApplication

    qtbot.mousePress(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, QPoint(*start))
    for i in range(1, steps + 1):
        p = QPointF(start[0] + (end[0] - start[0]) * i / steps, start[1] + (end[1] - start[1]) * i / steps)
        g = QPointF(widget.mapToGlobal(p.toPoint()))  # with the global position: Qt 6 deprecates the form without
        QApplication.sendEvent(widget, QMouseEvent(QEvent.Type.MouseMove, p, g, Qt.MouseButton.NoButton,
                                                   Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier))
    qtbot.mouseRelease(widget, Qt.MouseButton.LeftButton, Qt.KeyboardModifier.NoModifier, QPoint(*end))


def _settle(qtbot, views, rounds=60):
    """Wait until no view changes size (widget and render window) for two checks in a row."""
    last = None
    for _ in range(rounds):
        qtbot.wait(50)
        for v in views:
            v.plotter.render()
        sizes = [(v.widget.width(), v.widget.height(), *v.plotter.render_window.GetSize()) for v in views]
        if sizes == last and all(s[0] == s[2] and s[1] == s[3] for s in sizes):
            return
        last = sizes


@pytest.mark.slow
def test_compare_linked_views(qtbot, window, torus_obj):
    from test_inspector import _click, front_face

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.set_quantity("K")
    shown = []
    window.compareShown.connect(shown.append)
    window.act_compare.trigger()
    assert window.compare_mode
    qtbot.waitUntil(lambda: bool(shown) and not window.busy, timeout=60000)
    page = window.compare_page
    cv = page.view
    views = cv.active_views()
    assert len(views) == 4 and [a.settings.method for a in shown[-1].analyses] == \
        ["congruence", "congruence", "jet", "normal-cycles"]
    assert [a.settings.normality for a in shown[-1].analyses[:2]] == [1, 2]
    assert [t.text() for t in cv.titles] == ["version 1 (Eq. 7)", "version 2 (Eq. 7*)", "jet fitting",
                                             "normal cycles"]
    # one shared range over the four estimators (Fig. 9), symmetric for K
    ranges = {tuple(np.round(vp.plotter.actors["surface"].mapper.scalar_range, 12)) for vp in views}
    assert len(ranges) == 1
    lo, hi = ranges.pop()
    assert lo == pytest.approx(-hi)
    allK = np.concatenate([a.K for a in shown[-1].analyses])
    assert hi >= np.percentile(np.abs(allK), 95)

    # rotate view 0 with the mouse: every other view follows (and is redrawn)
    before_cam = views[1].camera_state()
    before_img = views[2].screenshot()
    renders = []
    views[2].plotter.render_window.AddObserver("EndEvent", lambda *a: renders.append(1))
    w = views[0].widget
    cx, cy = w.width() // 2, w.height() // 2
    _drag(qtbot, w, (cx, cy), (cx + 120, cy + 40))
    assert len(renders) >= 8  # redrawn while the drag goes on, not only at its end
    after = views[0].camera_state()
    assert not np.allclose(after["position"], before_cam["position"])
    for vp in views[1:]:
        assert np.allclose(vp.camera_state()["position"], after["position"])
        assert np.allclose(vp.camera_state()["view_up"], after["view_up"])
    after_img = views[2].screenshot()
    assert np.mean(np.any(after_img != before_img, axis=-1)) > 0.005
    assert window.selected_face is None  # a drag does not pick

    # a click in view 3 selects the face in all views (once the layout has settled: the views can
    # still be resized after the drag, and a click aimed at a stale frame hits another face)
    vp = views[3]
    _settle(qtbot, views)
    f = front_face(vp, shown[-1].analyses[3].mesh)
    _click(qtbot, vp, shown[-1].analyses[3].mesh.face_barycenters[f])
    qtbot.waitUntil(lambda: window.selected_face == f, timeout=60000)
    for v in views:
        assert "inspect:highlight" in v.extra_names()
    assert len(window.compare_reports) == 4
    # each view shows its own estimator's numbers at that face
    assert window.compare_reports[2].method == "jet"
    assert window.compare_reports[0].values["K"] == pytest.approx(float(shown[-1].analyses[0].K[f]))

    # two views only: the others are hidden, the comparison is recomputed for two variants
    page.chooser.boxes["jet"].setChecked(False)
    page.chooser.boxes["normal-cycles"].setChecked(False)
    qtbot.waitUntil(lambda: len(shown[-1].analyses) == 2 and not window.busy, timeout=30000)
    assert len(cv.active_views()) == 2 and not cv.cells[2].isVisible()
    assert not page.chooser.boxes["v1"].isEnabled()  # at least two views

    # back to the single view, with the compare camera
    cam = window.camera.state()
    window.set_compare_mode(False)
    assert not window.compare_mode
    assert np.allclose(window.viewport.camera_state()["position"], cam["position"])


def test_compare_views_draw_lines(qtbot, window, torus_obj):
    """Traced lines appear in every compare view (each from its own estimator's field) and go away."""
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    shown, lines_shown = [], []
    window.compareShown.connect(shown.append)
    window.compareLinesShown.connect(lines_shown.append)
    window.set_compare_variants(("v2", "jet"))
    window.act_compare.trigger()
    qtbot.waitUntil(lambda: bool(shown) and not window.busy, timeout=60000)
    views = window.compare_page.view.active_views()
    assert len(views) == 2 and not any(vp.visible("lines") for vp in views)
    window.overlay_panel.set_lines_kind("principal")
    qtbot.waitUntil(lambda: bool(lines_shown) and not window.busy, timeout=120000)
    per_view = lines_shown[-1]
    assert len(per_view) == 2 and all(pl.n_lines > 5 for pl in per_view)
    assert all(vp.visible("lines") for vp in views)
    # each view draws its own lines (v2 and jet fields differ)
    pts = [vp.plotter.actors["lines"].mapper.dataset.n_points for vp in views]
    assert pts == [pl.points.shape[0] for pl in per_view] and pts[0] != pts[1]
    window.overlay_panel.set_lines_kind("")
    qtbot.waitUntil(lambda: not window.busy, timeout=30000)
    assert not any(vp.visible("lines") for vp in views)


@pytest.mark.slow
def test_compare_session_renders_tiled(qtbot, window, torus_obj, tmp_path):
    """A session saved in compare mode re-renders headless as the tiled compare views."""
    import matplotlib.image as mpimg

    from congviz.scene.session import read_session, render_session

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.set_quantity("H")
    shown = []
    window.compareShown.connect(shown.append)
    window.set_compare_variants(("v1", "v2", "jet"))
    window.act_compare.trigger()
    qtbot.waitUntil(lambda: bool(shown) and not window.busy, timeout=60000)
    path = tmp_path / "cmp.congviz.json"
    assert window.files.save_session(path)
    assert read_session(path)["compare"] == {"enabled": True, "variants": ["v1", "v2", "jet"]}
    out = tmp_path / "cmp.png"
    assert render_session(path, out, size=(900, 300)) == []
    img = mpimg.imread(out)[..., :3]
    assert img.shape == (300, 900, 3)
    tiles = [img[:, i * 300:(i + 1) * 300] for i in range(3)]
    for t in tiles:  # each tile shows a coloured surface, not a blank view
        assert (np.abs(t - 1.0).sum(axis=2) > 0.1).mean() > 0.05
    assert np.abs(tiles[0] - tiles[2]).mean() > 1e-3  # v1 and jet differ
