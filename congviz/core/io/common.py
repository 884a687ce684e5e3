"""What the mesh readers, the repair and the writers share: :class:`MeshError`, tolerances, formats."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: File extensions :func:`congviz.core.io.load_mesh` reads (lower case).
SUPPORTED_EXTENSIONS = (".obj", ".off", ".ply", ".stl", ".glb", ".gltf")
#: Vertices closer than this times the bounding-box diagonal are merged.
MERGE_TOLERANCE = 1e-10
#: A face is degenerate when ``|cross| <= DEGENERATE_TOLERANCE * (longest edge)²``.
DEGENERATE_TOLERANCE = 1e-12


class Flat(NamedTuple):
    """Polygons as one flat index array and the corner count of each polygon (the readers' form)."""

    indices: np.ndarray
    sizes: np.ndarray


class MeshError(Exception):
    """A mesh file (or in-memory mesh) that cannot be used; ``str(err)`` is ``"path: message"``."""

    def __init__(self, path, message: str):
        self.path = str(path)
        self.message = " ".join(str(message).split())  # always one line
        super().__init__(f"{self.path}: {self.message}")

    def __str__(self) -> str:
        return f"{self.path}: {self.message}"


def fmt_point(p) -> str:
    """``(x, y, z)`` with 6 significant digits, for messages."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in p) + ")"
