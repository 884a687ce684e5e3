"""Which axis points up when a mesh is first shown (the app and ``congviz render``).

Most meshes users open are +Y up: the convention of OBJ and glTF (where the specification fixes
it), of scanners (the Stanford bunny) and of the viewers congviz is used beside (PyVista/ParaView,
MeshLab, Polyscope). STL files mostly come from CAD and 3D printing, which work +Z up. A text mesh
file can declare its own axis in a header comment (``# up: z`` in OBJ and OFF, ``comment up: z`` in
PLY), as congviz's generated sample meshes do. No PyVista here: the rule serves the headless CLI too.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

#: The up axes of the isometric view and their directions.
UP_AXES = {"z": (0.0, 0.0, 1.0), "y": (0.0, 1.0, 0.0), "x": (1.0, 0.0, 0.0)}
#: The up axis of a file that neither declares one nor has a format listed in :data:`FORMAT_UP`.
DEFAULT_UP = "y"
#: Formats with another conventional up axis (suffix -> axis).
FORMAT_UP = {".stl": "z"}
#: Formats whose header comments may declare the up axis (read from the first :data:`HEADER_BYTES`).
DECLARING_FORMATS = (".obj", ".off", ".ply")
HEADER_BYTES = 4096
#: One line of the rule, for the UI and the CLI's help.
UP_RULE = ("+Y up for OBJ, PLY, OFF and glTF, +Z up for STL, unless the file declares its axis in a "
           "header comment ('# up: z')")

_DECLARATION = re.compile(rb"^\s*(?:#|comment\b)[^\n]*?\bup\s*[:=]\s*\+?([xyz])\b", re.MULTILINE | re.IGNORECASE)


def declared_up(path) -> str | None:
    """The up axis a text mesh file declares in its header comments (``# up: z``), else ``None``
    (also for a file that cannot be read: opening it reports that)."""
    p = Path(path)
    if p.suffix.lower() not in DECLARING_FORMATS:
        return None
    try:
        if not stat.S_ISREG(os.stat(p).st_mode):  # a pipe or a device would block the read (the loader says why)
            return None
        with open(p, "rb") as fh:
            head = fh.read(HEADER_BYTES)
    except (OSError, RuntimeError, ValueError):  # a symbolic-link loop, an unreadable or odd path
        return None
    if p.suffix.lower() == ".ply":
        head = head.split(b"end_header", 1)[0]
    m = _DECLARATION.search(head)
    return m.group(1).decode().lower() if m else None


def up_axis_for(path) -> tuple[str, str]:
    """``(axis, reason)``: the up axis to show the mesh file ``path`` with, and why (for the UI)."""
    declared = declared_up(path)
    if declared is not None:
        return declared, "declared in the file"
    suffix = Path(str(path)).suffix.lower()
    if suffix in FORMAT_UP:
        return FORMAT_UP[suffix], f"the {suffix[1:].upper()} convention"
    return DEFAULT_UP, f"the {suffix[1:].upper()} convention" if suffix else "the default"


#: The up axis of a mesh made in memory (no file, no convention): PyVista's own isometric view,
#: and the axis of congviz's generated surfaces (:mod:`congviz.core.surfaces`).
MEMORY_UP = "z"


def analysis_up(analysis) -> str:
    """The up axis of an analysis's mesh: its file's (:func:`up_axis_for` on ``analysis.source``),
    :data:`MEMORY_UP` for a mesh made in memory (the Python API's ``up=None``)."""
    source = str(getattr(analysis, "source", "") or "")
    return up_axis_for(source)[0] if Path(source).suffix else MEMORY_UP


__all__ = ["DEFAULT_UP", "FORMAT_UP", "MEMORY_UP", "UP_AXES", "UP_RULE", "analysis_up", "declared_up", "up_axis_for"]
