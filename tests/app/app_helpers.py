"""Helpers shared by the GUI tests (imported by name: pytest puts this folder on sys.path)."""

from __future__ import annotations


def wait_analysis(qtbot, win, timeout=60000):
    """Wait until the window is idle with an analysis on screen."""
    qtbot.waitUntil(lambda: win.analysis is not None and not win.busy, timeout=timeout)
    return win.analysis


def write_obj(path, mesh, up: str | None = "z") -> str:
    """``mesh`` as an OBJ file; ``up``: the axis its header declares (the generated surfaces are built
    around +Z, as the bundled samples declare; ``None``: no declaration, the OBJ convention applies)."""
    with open(path, "w") as fh:
        if up:
            fh.write(f"# up: {up}\n")
        for v in mesh.vertices:
            fh.write(f"v {v[0]:.17g} {v[1]:.17g} {v[2]:.17g}\n")
        for f in mesh.faces + 1:
            fh.write(f"f {f[0]} {f[1]} {f[2]}\n")
    return str(path)
