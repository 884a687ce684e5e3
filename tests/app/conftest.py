"""Fixtures for the GUI tests: a real MainWindow under Xvfb (pytest-xvfb), isolated QSettings,
QMessageBox.critical captured instead of blocking."""

from __future__ import annotations

import gc

import numpy as np
import pytest
from app_helpers import write_obj

pytest.importorskip("pytestqt")
pytest.importorskip("pyvistaqt")


@pytest.fixture
def dialogs(monkeypatch):
    """Every QMessageBox.critical/warning/information call, as (title, text), without blocking."""
    from qtpy.QtWidgets import QMessageBox

    seen: list[tuple[str, str]] = []

    def capture(parent, title, text, *args, **kwargs):
        seen.append((title, text))
        return QMessageBox.StandardButton.Ok

    for name in ("critical", "warning", "information"):
        monkeypatch.setattr(QMessageBox, name, staticmethod(capture))
    return seen


@pytest.fixture
def qsettings(tmp_path):
    from qtpy.QtCore import QSettings

    return QSettings(str(tmp_path / "congviz.ini"), QSettings.Format.IniFormat)


@pytest.fixture
def window(qtbot, qsettings, dialogs):
    from congviz.app.window import MainWindow

    win = MainWindow(qsettings=qsettings, persist=True)
    qtbot.addWidget(win)
    win.resize(1000, 700)
    win.show()
    qtbot.waitExposed(win)
    yield win
    if not win.viewport.closed:
        win.close()
    gc.collect()  # on the GUI thread, never in a worker


@pytest.fixture
def torus_obj(tmp_path):
    from congviz.core.surfaces import torus_mesh

    return write_obj(tmp_path / "torus.obj", torus_mesh(48, 24))


@pytest.fixture
def sphere_obj(tmp_path):
    from congviz.core.surfaces import icosphere_mesh

    return write_obj(tmp_path / "sphere.obj", icosphere_mesh(3, radius=2.0))


@pytest.fixture
def slow_obj(tmp_path):
    """A noisy torus: version 1 without regularisation takes many slow iterations on it."""
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import torus_mesh

    m = torus_mesh(200, 100)
    rng = np.random.default_rng(0)
    v = m.vertices + rng.normal(scale=0.3 * m.mean_edge_length, size=m.vertices.shape)
    return write_obj(tmp_path / "noisy.obj", TriMesh(v, m.faces))
