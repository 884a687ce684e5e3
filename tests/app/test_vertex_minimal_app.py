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
    window.display_panel.at_vertices.setChecked(True)
    qtbot.wait(50)
    actor = window.viewport.plotter.actors[SURFACE_NAME]
    assert actor.GetMapper().GetScalarModeAsString() == "UsePointData"
    a = window.analysis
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
