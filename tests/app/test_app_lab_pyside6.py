"""The face lab's Qt code goes through qtpy: it also runs on PySide6 (in a subprocess, since one
process holds one Qt binding)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = r"""
import time, numpy as np
import qtpy
from qtpy.QtWidgets import QApplication
assert qtpy.API_NAME == "PySide6", qtpy.API_NAME
app = QApplication.instance() or QApplication(["t"])
from congviz.app.lab import LabWindow
from congviz.core.lab import LabState
w = LabWindow(LabState.from_preset("generic")); w.resize(1000, 700); w.show()
for _ in range(10): app.processEvents(); time.sleep(0.01)
w.move_handle(0, w.state.a[0] + w.state.e[0] + np.array([0.2, 0, 0]))
while w._pending: app.processEvents()
w.set_dragging(True)  # a drag frame: compute, then the render (and the numbers' repaint) next turn
w.move_handle(1, w.state.a[1] + w.state.e[1] + np.array([0.05, 0, 0]))
while w.busy: app.processEvents()
w.set_dragging(False)
while w.busy: app.processEvents()
assert w.numbers_panel.rows == w.rows and not w.numbers_panel.grab().isNull()
w.numbers_panel.actions()[0].trigger()
assert QApplication.clipboard().text() == w.numbers_panel.text()
w.make_normal(2)
t = time.time()
while w.animating and time.time() - t < 20: app.processEvents(); time.sleep(0.01)
assert abs(w.numbers["residuals"]["v2"]) < 1e-12 and w.numbers["trihedron_cos"] < 1e-9
w.tour_go(4)
assert (w.screenshot() < 250).mean() > 0.01
w.close()
print("ok")
"""


@pytest.mark.slow
def test_lab_on_pyside6():
    pytest.importorskip("PySide6.QtWidgets")
    if not os.environ.get("DISPLAY"):
        pytest.skip("needs a display (pytest-xvfb provides one)")
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "QT_API": "pyside6", "PYTHONPATH": str(root)}
    p = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and "ok" in p.stdout, p.stderr[-2000:]
