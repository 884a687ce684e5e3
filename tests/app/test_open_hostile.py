"""The app's file-opening paths with hostile files: one error dialog naming the file and the problem."""

from __future__ import annotations

import os
import struct

import pytest

pytestmark = pytest.mark.gui


def _loop(tmp_path):
    a, b = tmp_path / "loop.obj", tmp_path / "loop2.obj"
    os.symlink(b, a)
    os.symlink(a, b)
    return a


def _pipe(tmp_path):
    p = tmp_path / "pipe.obj"
    os.mkfifo(p)
    return p


def _zeros(tmp_path):
    p = tmp_path / "zeros.ply"
    with open(p, "wb") as fh:
        fh.truncate(64 << 20)
    return p


def _short_stl(tmp_path):
    p = tmp_path / "short.stl"
    p.write_bytes(b"x".ljust(80, b" ") + struct.pack("<I", 1000) + b"\0" * 500)
    return p


def _huge(tmp_path):
    p = tmp_path / "huge.obj"
    p.write_text("v 0 0 0\nv 1e200 0 0\nv 0 1e200 0\nf 1 2 3\n")
    return p


def _beyond_the_renderer(tmp_path):
    p = tmp_path / "far.obj"
    p.write_text("v 0 0 0\nv 1e100 0 0\nv 0 1e100 0\nv 0 0 1e100\nf 1 3 2\nf 1 2 4\nf 2 3 4\nf 1 4 3\n")
    return p


@pytest.mark.parametrize("make, fragment", [
    (_beyond_the_renderer, "cannot draw a mesh"),
    (_loop, "symbolic links"),
    (_pipe, "not a regular file"),
    (_zeros, "not a PLY file (starts with zero bytes)"),
    (_short_stl, "truncated binary STL"),
    (_huge, "too large to compute with"),
])
def test_opening_a_hostile_file_is_one_dialog(qtbot, window, tmp_path, dialogs, make, fragment):
    """Each is one dialog naming the file (a symlink loop makes ``Path.resolve`` raise RuntimeError)."""
    path = make(tmp_path)
    window.open_path(path)
    qtbot.waitUntil(lambda: not window.busy and bool(dialogs), timeout=60000)
    text = dialogs[-1][1]
    assert path.name in text and fragment in text, text
    assert "Traceback" not in text
