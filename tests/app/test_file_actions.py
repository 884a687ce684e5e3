"""File ▸ Export data: the analysis on screen as .vtp (ParaView) and .csv, errors as dialogs."""

import numpy as np
import pytest
from app_helpers import wait_analysis

pytestmark = pytest.mark.gui


def test_export_data_vtp_and_csv(qtbot, window, torus_obj, tmp_path, monkeypatch):
    import pyvista as pv
    from PyQt5.QtWidgets import QFileDialog

    from congviz.core.export import read_csv

    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    vtp = tmp_path / "t.vtp"
    assert window.files.export_data(vtp)
    back = pv.read(vtp)
    np.testing.assert_array_equal(back.cell_data["H"], a.H)
    np.testing.assert_array_equal(back.point_data["normals"], a.normals)
    # through the menu: the file dialog returns a name without suffix and the CSV filter
    csv_filter = [f for f in window.files.DATA_FILTERS if f.startswith("CSV")][0]
    monkeypatch.setattr(QFileDialog, "getSaveFileName", staticmethod(lambda *a, **k: (str(tmp_path / "t"), csv_filter)))
    window.act_export_data.trigger()
    d = read_csv(tmp_path / "t.csv")
    np.testing.assert_array_equal(d["K"], a.K)
    assert len(d["face"]) == a.mesh.n_faces
    # the File menu lists it (look at the screenshot: tests write it next to the others)
    menu = window.act_export_data.parent()
    menu.popup(window.mapToGlobal(window.rect().topLeft()))
    qtbot.waitExposed(menu)
    shot = tmp_path / "file_menu.png"
    assert menu.grab().save(str(shot), "PNG")
    assert "data" in window.act_export_data.text() and menu.isVisible()
    menu.hide()


def test_export_data_errors_are_dialogs(qtbot, window, torus_obj, tmp_path, dialogs):
    assert not window.files.export_data(tmp_path / "early.vtp")  # no analysis yet
    assert "no analysis" in dialogs[-1][1]
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    assert not window.files.export_data(tmp_path / "missing" / "t.vtp")
    title, text = dialogs[-1]
    assert "t.vtp" in text and "does not exist" in text and "\n" not in text
    assert not window.files.export_data(tmp_path / "t.xlsx")
    assert "unknown output format" in dialogs[-1][1]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_failed_screenshot_and_lines_exports_name_the_file_once(qtbot, window, torus_obj, tmp_path, dialogs):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    target = tmp_path / "missing" / "shot.png"
    assert not window.files.export_screenshot(target, size=(200, 150))
    text = dialogs[-1][1]
    assert text.count("shot.png") == 1 and "does not exist" in text
