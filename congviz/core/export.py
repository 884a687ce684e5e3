"""Result files other tools read: one-row-per-face CSV, and the dispatch over every output format.

``write_result(analysis, path)`` picks the format from the suffix:

* ``.npz`` — every array (:meth:`Analysis.save`), read back by :meth:`Analysis.load`;
* ``.ply`` — mesh, optimised normals, per-face H, K, k1, k2, β, residual (:meth:`Analysis.save`);
* ``.vtp`` — VTK XML poly data for ParaView / ``pyvista.read``: cell data H, K, k1, k2, beta,
  residual, dir1, dir2 and the optimised normals ``e_i`` as point normals
  (:func:`congviz.scene.export.write_vtp`; VTK is imported only for this format);
* ``.csv`` — one row per face: ``face, bx, by, bz`` (barycenter), ``H, K, k1, k2, beta, residual``.

Every file is written through :func:`congviz.core.atomic.atomic_write` (complete or not at all).
This module is numpy only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from congviz.core.atomic import atomic_write

#: Suffixes :func:`write_result` understands.
OUTPUT_SUFFIXES = (".npz", ".ply", ".vtp", ".csv")
#: Per-face quantities written to ``.csv`` and ``.vtp`` (scalars).
FACE_SCALARS = ("H", "K", "k1", "k2", "beta", "residual")
#: Columns of the ``.csv``: face index, barycenter, then :data:`FACE_SCALARS`.
CSV_COLUMNS = ("face", "bx", "by", "bz", *FACE_SCALARS)


def face_table(analysis) -> dict[str, np.ndarray]:
    """The ``.csv`` columns (:data:`CSV_COLUMNS`) as arrays of length F."""
    b = analysis.mesh.face_barycenters
    cols = {"face": np.arange(analysis.mesh.n_faces), "bx": b[:, 0], "by": b[:, 1], "bz": b[:, 2]}
    for q in FACE_SCALARS:
        cols[q] = np.asarray(getattr(analysis, q), dtype=np.float64)
    return cols


def write_csv(analysis, path) -> Path:
    """One row per face (:data:`CSV_COLUMNS`), full double precision (``%.17g``; NaN as ``nan``)."""
    cols = face_table(analysis)
    data = np.column_stack([cols[c] for c in CSV_COLUMNS[1:]])

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="ascii", newline="") as fh:
            fh.write(",".join(CSV_COLUMNS) + "\n")
            if len(data):
                # the face index as an integer column, the rest at round-trip precision
                np.savetxt(fh, np.column_stack([cols["face"], data]), delimiter=",",
                           fmt=["%d"] + ["%.17g"] * data.shape[1])

    return atomic_write(path, write)


def read_csv(path) -> dict[str, np.ndarray]:
    """Read a :func:`write_csv` file back: ``column -> array`` (``face`` as integers)."""
    path = Path(path)
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip().split(",")
    a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    out = {name: a[:, k] for k, name in enumerate(header)}
    if "face" in out:
        out["face"] = out["face"].astype(np.int64)
    return out


def write_result(analysis, path) -> Path:
    """Write ``analysis`` to ``path`` in the format of its suffix (:data:`OUTPUT_SUFFIXES`)."""
    from congviz.core.analysis import AnalysisError

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in (".npz", ".ply"):
        return analysis.save(path)
    if suffix == ".csv":
        return write_csv(analysis, path)
    if suffix == ".vtp":
        from congviz.scene.export import write_vtp  # VTK only for this format (core stays VTK-free)

        return write_vtp(analysis, path)
    raise AnalysisError(f"{path}: unknown output format (use {', '.join(OUTPUT_SUFFIXES)})")
