"""The app on both Qt bindings qtpy supports here: PyQt5 (the default install) and PySide6 (Qt 6,
``congviz[pyside6]``, ``QT_API=pyside6``). PyQt5 and PySide6 cannot share one process, so each smoke run
is a subprocess (tests/app/qt_smoke.py: open a mesh, analyse, inspect a face, screenshot) under the X
server pytest-xvfb started. PySide6 comes with the test extra: these tests never skip."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.gui

ROOT = Path(__file__).resolve().parents[2]
MESH = ROOT / "assets" / "icosphere.obj"
FACE = 5
BINDINGS = {"pyqt5": "PyQt5", "pyside6": "PySide6"}


def _env(api: str) -> dict:
    assert os.environ.get("DISPLAY"), "the Qt smoke tests need an X server (pytest-xvfb starts one)"
    assert importlib.util.find_spec(BINDINGS[api]), f"{BINDINGS[api]} is not installed (pip install -e '.[test]')"
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_QT_API"}
    env["QT_API"] = api
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def _png(path) -> np.ndarray:
    from matplotlib.image import imread

    img = imread(str(path))
    return np.round(img[..., :3] * 255).astype(np.uint8)


def _colours(img: np.ndarray) -> int:
    return len(np.unique(img.reshape(-1, 3), axis=0))


@pytest.fixture(scope="module")
def expected():
    """The same analysis through the headless API (no Qt at all)."""
    from congviz import analyze

    return analyze(str(MESH))


@pytest.mark.slow
@pytest.mark.parametrize("api", ["pyqt5", "pyside6"])
def test_smoke_open_analyse_inspect_screenshot(api, tmp_path, expected):
    out = tmp_path / f"smoke-{api}.png"
    r = subprocess.run([sys.executable, str(Path(__file__).with_name("qt_smoke.py")), str(MESH), str(FACE), str(out)],
                       capture_output=True, text=True, timeout=300, env=_env(api), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Traceback" not in r.stderr, r.stderr[-3000:]
    rep = json.loads(r.stdout.strip().splitlines()[-1])
    # the binding asked for, and only that one (qtpy falls back silently to another binding otherwise)
    assert rep["api"] == BINDINGS[api] and rep["bindings_loaded"] == [BINDINGS[api]]
    assert rep["qt"].split(".")[0] == ("6" if api == "pyside6" else "5")
    assert rep["errors"] == [] and rep["analysed"] and rep["inspected"] and rep["screenshot"]
    # the window's numbers are the API's numbers
    assert rep["n_faces"] == expected.mesh.n_faces == 5120
    np.testing.assert_allclose(rep["H"], expected.H, rtol=1e-9, atol=1e-12)
    assert rep["selected_face"] == FACE
    assert rep["report_H"] == pytest.approx(float(expected.H[FACE]), rel=1e-9)
    assert rep["inspector_H"] and float(rep["inspector_H"]) == pytest.approx(float(expected.H[FACE]), rel=1e-5)
    img = _png(out)
    assert img.shape[:2] == (rep["window_size"][1], rep["window_size"][0])
    assert _colours(img) > 200  # a coloured surface, panels and text, not a blank or black window


@pytest.mark.slow
def test_view_command_on_pyside6(tmp_path):
    """``congviz view MESH --inspect-face N --screenshot`` (the CLI entry point, app.exec) on PySide6."""
    out = tmp_path / "view.png"
    code = ("import sys; from congviz.cli import main; rc = main(sys.argv[1:]); import qtpy; "
            "print('binding', qtpy.API_NAME, *sorted(m for m in ('PyQt5', 'PySide6') if m in sys.modules)); "
            "sys.exit(rc)")
    r = subprocess.run([sys.executable, "-c", code, "view", str(MESH), "--inspect-face", str(FACE),
                        "--screenshot", str(out), "--size", "900x600"],
                       capture_output=True, text=True, timeout=300, env=_env("pyside6"), cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Traceback" not in r.stderr and "error" not in r.stderr.lower(), r.stderr[-3000:]
    assert r.stdout.strip().splitlines()[-1] == "binding PySide6 PySide6"
    img = _png(out)
    assert img.shape[:2] == (600, 900)
    assert _colours(img) > 200
