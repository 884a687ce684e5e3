"""`congviz view ... --screenshot` as a subprocess (uses the DISPLAY of pytest-xvfb)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from app_helpers import write_obj

pytestmark = pytest.mark.gui


def _run(args, timeout=120, cwd=None):
    return subprocess.run([sys.executable, "-m", "congviz", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


@pytest.fixture
def display():
    if not os.environ.get("DISPLAY"):
        pytest.skip("no DISPLAY (pytest-xvfb not active)")
    return os.environ["DISPLAY"]


@pytest.mark.slow
def test_view_screenshot(display, tmp_path):
    from qtpy.QtGui import QImage

    from congviz.core.surfaces import torus_mesh

    mesh = write_obj(tmp_path / "torus.obj", torus_mesh(48, 24))
    out = tmp_path / "out.png"
    r = _run(["view", mesh, "--screenshot", str(out), "--show", "K", "--size", "700x500", "--lines", "principal"])
    assert r.returncode == 0, r.stderr
    img = QImage(str(out)).convertToFormat(QImage.Format.Format_RGB32)
    assert (img.width(), img.height()) == (700, 500)
    ptr = img.constBits()
    if hasattr(ptr, "setsize"):  # PyQt5: a sip.voidptr; PySide6: already a memoryview
        ptr.setsize(img.sizeInBytes())
    arr = np.frombuffer(bytes(ptr), np.uint8).reshape(500, -1, 4)[:, :700, :3]
    assert len(np.unique(arr.reshape(-1, 3), axis=0)) > 200


@pytest.mark.slow  # one app process per case
@pytest.mark.parametrize("args, words", [
    (["view", "missing.obj", "--screenshot", "x.png"], "missing.obj: no such file"),
    (["view", "BAD", "--screenshot", "x.png"], "no such file"),
    (["view", "--show", "Q", "--screenshot", "x.png"], "--show"),
    (["view", "--size", "big", "--screenshot", "x.png"], "--size"),
    (["view", "--screenshot", "x.jpg"], "PNG"),
    (["view", "--screenshot", "nofolder/x.png"], "does not exist"),
])
def test_view_bad_input_exit_2(display, tmp_path, args, words):
    r = _run(args, timeout=60, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0] and "Traceback" not in r.stderr


@pytest.mark.slow
def test_view_unreadable_mesh_exit_2(display, tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nf 1 2 3\n")
    r = _run(["view", str(bad), "--screenshot", str(tmp_path / "x.png")], timeout=60)
    assert r.returncode == 2, r.stderr
    err = [line for line in r.stderr.strip().splitlines() if not line.startswith(("QStandardPaths", "warning"))]
    assert len(err) == 1 and "bad.obj" in err[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "x.png").exists()


def test_view_without_display_exit_2(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "QT_QPA_PLATFORM")}
    r = subprocess.run([sys.executable, "-m", "congviz", "view", "--screenshot", str(tmp_path / "x.png")],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2 and "display" in r.stderr.lower() and "Traceback" not in r.stderr
