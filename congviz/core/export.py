"""Result files other tools read: one-row-per-face CSV, and the dispatch over every output format.

``write_result(analysis, path)`` picks the format from the suffix:

* ``.npz`` — every array (:meth:`Analysis.save`), read back by :meth:`Analysis.load`;
* ``.ply`` — mesh, optimised normals, per-face H, K, k1, k2, β, residual (:meth:`Analysis.save`),
  and the vertex curvatures ``H, K, k1, k2`` (:attr:`Analysis.vertex`) as vertex properties (:func:`ply_bytes`);
* ``.vtp`` — VTK XML poly data for ParaView / ``pyvista.read``: cell data H, K, k1, k2, beta,
  residual, dir1, dir2 and the optimised normals ``e_i`` as point normals
  (:func:`congviz.scene.export.write_vtp`; VTK is imported only for this format), and the vertex
  curvatures as point data of the same names;
* ``.csv`` — one row per face: ``face, bx, by, bz`` (barycenter), ``H, K, k1, k2, beta, residual``;
  with ``at="vertices"`` one row per vertex (:data:`VERTEX_CSV_COLUMNS`, :attr:`Analysis.vertex`).

Every file is written through :func:`congviz.core.atomic.atomic_write` (complete or not at all).
This module is numpy only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from congviz.core.atomic import atomic_write, atomic_write_encoded, npz_bytes

# The CLI's command modules read this module's constants when they load, before they know the
# command: what needs the mesh modules (and SciPy behind them) is imported inside the functions.

#: Suffixes :func:`write_result` understands.
OUTPUT_SUFFIXES = (".npz", ".ply", ".vtp", ".csv")
#: Per-face quantities written to ``.csv`` and ``.vtp`` (scalars).
FACE_SCALARS = ("H", "K", "k1", "k2", "beta", "residual")
#: Columns of the ``.csv``: face index, barycenter, then :data:`FACE_SCALARS`.
CSV_COLUMNS = ("face", "bx", "by", "bz", *FACE_SCALARS)
#: Where quantities are written / shown: per face (the paper's Eq. 13) or per vertex (Remark 4.3).
AT_CHOICES = ("faces", "vertices")
#: Columns of the per-vertex ``.csv``: vertex index, position, the vertex scalars, principal directions.
VERTEX_CSV_COLUMNS = ("vertex", "x", "y", "z", "H", "K", "k1", "k2", "gauss_defect", "asymmetry",
                      "dir1_x", "dir1_y", "dir1_z", "dir2_x", "dir2_y", "dir2_z")
#: Vertex properties :func:`ply_bytes` adds to the ``.ply`` (after the position and the normal).
PLY_VERTEX_SCALARS = ("H", "K", "k1", "k2")


def face_table(analysis) -> dict[str, np.ndarray]:
    """The ``.csv`` columns (:data:`CSV_COLUMNS`) as arrays of length F."""
    b = analysis.mesh.face_barycenters
    cols = {"face": np.arange(analysis.mesh.n_faces), "bx": b[:, 0], "by": b[:, 1], "bz": b[:, 2]}
    for q in FACE_SCALARS:
        cols[q] = np.asarray(getattr(analysis, q), dtype=np.float64)
    return cols


def vertex_table(analysis) -> dict[str, np.ndarray]:
    """The per-vertex ``.csv`` columns (:data:`VERTEX_CSV_COLUMNS`) as arrays of length V."""
    from congviz.core.vertex_curvature import vertex_table as vertex_columns

    return vertex_columns(analysis.vertex, analysis.mesh.vertices)


def _write_table(path, columns, cols) -> Path:
    index = columns[0]
    data = np.column_stack([cols[c] for c in columns[1:]]) if len(cols[index]) else np.zeros((0, len(columns) - 1))

    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="ascii", newline="") as fh:
            fh.write(",".join(columns) + "\n")
            if len(data):
                # the index as an integer column, the rest at round-trip precision
                np.savetxt(fh, np.column_stack([cols[index], data]), delimiter=",",
                           fmt=["%d"] + ["%.17g"] * data.shape[1])

    return atomic_write(path, write)


def write_csv(analysis, path, at: str = "faces") -> Path:
    """One row per face (:data:`CSV_COLUMNS`) or, ``at="vertices"``, per vertex
    (:data:`VERTEX_CSV_COLUMNS`), full double precision (``%.17g``; NaN as ``nan``)."""
    if at == "vertices":
        return _write_table(path, VERTEX_CSV_COLUMNS, vertex_table(analysis))
    return _write_table(path, CSV_COLUMNS, face_table(analysis))


def ply_bytes(analysis) -> bytes:
    """:meth:`Analysis.to_ply_bytes` with the vertex curvatures :data:`PLY_VERTEX_SCALARS` appended
    to every vertex record (``property double H`` ... after ``nz``): MeshLab, Open3D and trimesh read
    them as per-vertex scalars."""
    raw = analysis.to_ply_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    lines = raw[:end].decode("ascii").split("\n")
    V = analysis.mesh.n_vertices
    first = lines.index(f"element vertex {V}") + 1
    last = first
    while lines[last].startswith("property double "):  # the vertex record: doubles only
        last += 1
    n_old = last - first
    old = np.frombuffer(raw, dtype="<f8", count=V * n_old, offset=end).reshape(V, n_old)
    vq = analysis.vertex
    new = np.column_stack([old] + [np.asarray(getattr(vq, q), dtype="<f8") for q in PLY_VERTEX_SCALARS])
    lines[last:last] = [f"property double {q}" for q in PLY_VERTEX_SCALARS]
    body = np.ascontiguousarray(new, dtype="<f8").tobytes()
    return "\n".join(lines).encode("ascii") + body + raw[end + 8 * n_old * V:]


def read_csv(path) -> dict[str, np.ndarray]:
    """Read a :func:`write_csv` file back: ``column -> array`` (``face`` / ``vertex`` as integers)."""
    path = Path(path)
    with open(path, encoding="ascii") as fh:
        header = fh.readline().strip().split(",")
    a = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    out = {name: a[:, k] for k, name in enumerate(header)}
    for index in ("face", "vertex"):
        if index in out:
            out[index] = out[index].astype(np.int64)
    return out


def write_result(analysis, path, at: str = "faces") -> Path:
    """Write ``analysis`` to ``path`` in the format of its suffix (:data:`OUTPUT_SUFFIXES`);
    ``at`` (:data:`AT_CHOICES`) picks the rows of a ``.csv`` (the other formats carry both)."""
    from congviz.core.settings import AnalysisError

    if at not in AT_CHOICES:
        raise AnalysisError(f"at must be one of {', '.join(AT_CHOICES)}, got {at!r}")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return analysis.save(path)
    if suffix == ".ply":
        return atomic_write_encoded(path, lambda: ply_bytes(analysis))
    if suffix == ".csv":
        return write_csv(analysis, path, at)
    if suffix == ".vtp":
        from congviz.scene.export import write_vtp  # VTK only for this format (core stays VTK-free)

        return write_vtp(analysis, path)
    raise AnalysisError(f"{path}: unknown output format (use {', '.join(OUTPUT_SUFFIXES)})")


#: Columns of the ``.csv`` of ``congviz minimal`` (one row per face).
MINIMAL_CSV_COLUMNS = ("face", "bx", "by", "bz", "H", "h_H", "relative_residual", "failing")
#: Suffixes :func:`write_minimal` understands.
MINIMAL_SUFFIXES = (".npz", ".csv", ".vtp")


def write_minimal(result, path) -> Path:
    """Write a :class:`congviz.core.minimal.MinimalAnalysis`: ``.npz`` (every array), ``.csv`` (one
    row per face, :data:`MINIMAL_CSV_COLUMNS`) or ``.vtp`` (cell and point data for ParaView)."""
    from congviz.core.settings import AnalysisError

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix == ".npz":
        return atomic_write_encoded(path, lambda: npz_bytes(result.to_arrays()))
    if suffix == ".csv":
        return _write_table(path, MINIMAL_CSV_COLUMNS, result.face_table())
    if suffix == ".vtp":
        from congviz.scene.export import write_minimal_vtp  # VTK only for this format

        return write_minimal_vtp(result, path)
    raise AnalysisError(f"{path}: unknown output format (use {', '.join(MINIMAL_SUFFIXES)})")
