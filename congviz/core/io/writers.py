"""Mesh output: OBJ files, written atomically (:mod:`congviz.core.atomic`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from congviz.core.atomic import atomic_write_text


def write_obj(path, vertices, faces, normals=None, comment: str = "") -> Path:
    """Write an OBJ with ``v`` lines, optional ``vn`` lines (one per vertex) and ``f v//vn`` faces.

    Coordinates with 17 significant digits (they read back bit for bit); ``comment`` lines first
    (``# ...``). Atomic; raises :class:`congviz.core.atomic.OutputError` naming the file.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64) + 1
    lines = []
    if comment:
        lines.extend(f"# {c}" for c in comment.splitlines())
    lines.extend(f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in v)
    if normals is not None:
        lines.extend(f"vn {x:.17g} {y:.17g} {z:.17g}" for x, y, z in np.asarray(normals, dtype=np.float64))
        lines.extend(f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in f)
    else:
        lines.extend(f"f {a} {b} {c}" for a, b, c in f)
    return atomic_write_text(Path(path), "\n".join(lines) + "\n")
