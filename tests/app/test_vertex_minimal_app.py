"""The app's smooth vertex colouring and its H = 0 congruence search (real window under Xvfb)."""

import pytest
from app_helpers import wait_analysis

pytestmark = pytest.mark.gui


def test_colour_at_vertices_switches_the_surface_to_point_data(qtbot, window, torus_obj, tmp_path):
    from congviz.scene.mesh import SURFACE_NAME, analysis_auto_range

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.set_quantity("K")
    actor = window.viewport.plotter.actors[SURFACE_NAME]
    assert actor.GetMapper().GetScalarModeAsString() == "UseCellData"
    assert "vertex" not in vars(window.analysis)
    messages = []
    window.statusBar().messageChanged.connect(messages.append)
    window.display_panel.at_vertices.setChecked(True)
    # the vertex values are computed in a worker, not on the GUI thread: until they are there the
    # view stays coloured per face and the status bar says why
    actor = window.viewport.plotter.actors[SURFACE_NAME]
    assert actor.GetMapper().GetScalarModeAsString() == "UseCellData"
    assert any("vertices" in m for m in messages)

    def point_data():
        return window.viewport.plotter.actors[SURFACE_NAME].GetMapper().GetScalarModeAsString() == "UsePointData"

    qtbot.waitUntil(point_data, timeout=30000)
    a = window.analysis
    assert "vertex" in vars(a)
    # the automatic range and the histogram come from the vertex values now
    assert window.shown_clim == pytest.approx(analysis_auto_range(a, "K", True, "vertices"))
    assert window.shown_clim != pytest.approx(analysis_auto_range(a, "K", True, "faces"))
    assert len(window.display_panel.histogram._source) == a.mesh.n_vertices
    window.grab().save(str(tmp_path / "vertex_colouring.png"))  # looked at: smooth K on the torus
    window.display_panel.at_vertices.setChecked(False)
    qtbot.wait(50)
    actor = window.viewport.plotter.actors[SURFACE_NAME]
    assert actor.GetMapper().GetScalarModeAsString() == "UseCellData"


def test_minimal_search_runs_in_a_worker_and_reports(qtbot, window, tmp_path, dialogs):
    from congviz.app.minimal import minimal_search_for
    from congviz.core.io.writers import write_obj
    from congviz.core.minimal import minimal_sample

    s = minimal_sample("catenoid", 12)
    path = write_obj(tmp_path / "catenoid.obj", s.mesh.vertices, s.mesh.faces, s.normals)
    window.open_path(str(path))
    wait_analysis(qtbot, window)
    window.act_minimal.trigger()
    search = minimal_search_for(window)
    qtbot.waitUntil(lambda: search.result is not None, timeout=60000)
    assert search.result.summary()["found"] and search.result.normals_source == "file"
    assert "H = 0 normal congruence: found" in search.text
    assert "H = 0 normal congruence: found" in window.statusBar().currentMessage() or \
        "residual c" in window.statusBar().currentMessage()
    qtbot.waitUntil(lambda: search.dialog is not None and search.dialog.isVisible(), timeout=5000)
    search.dialog.grab().save(str(tmp_path / "minimal_dialog.png"))
    search.dialog.close()


def test_minimal_search_without_a_mesh_is_an_error(qtbot):
    from qtpy.QtWidgets import QMainWindow

    from congviz.app.minimal import MinimalSearch

    class Bare(QMainWindow):
        analysis = None

        def __init__(self):
            super().__init__()
            self.errors = []

        def report_error(self, message):
            self.errors.append(message)

    win = Bare()
    qtbot.addWidget(win)
    search = MinimalSearch(win)
    assert search.run() is False and not search.busy
    assert win.errors == ["open a mesh first: the search runs on the analysed mesh"]


def test_colour_at_vertices_is_kept_in_a_session(qtbot, window, qsettings, torus_obj, tmp_path):
    import json

    from congviz.app.window import MainWindow
    from congviz.scene.mesh import SURFACE_NAME
    from congviz.scene.session import read_session, scene_options

    def point_data(win):
        return win.viewport.plotter.actors[SURFACE_NAME].GetMapper().GetScalarModeAsString() == "UsePointData"

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.display_panel.at_vertices.setChecked(True)
    qtbot.waitUntil(lambda: point_data(window), timeout=30000)
    path = tmp_path / "v.congviz.json"
    assert window.files.save_session(path)
    assert json.loads(path.read_text())["at"] == "vertices"
    assert scene_options(read_session(path), window.analysis).at == "vertices"  # the headless render's too
    window.close()
    win2 = MainWindow(qsettings=qsettings, persist=False)
    qtbot.addWidget(win2)
    win2.show()
    qtbot.waitExposed(win2)
    assert win2.files.open_session(path)
    qtbot.waitUntil(lambda: win2.analysis is not None and not win2.busy and point_data(win2), timeout=60000)
    assert win2.display_panel.at_vertices.isChecked()
    win2.close()
