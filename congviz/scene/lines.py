"""PyVista conversion of traced lines (:mod:`congviz.core.lines`): polylines and torsal strips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv
from vtkmodules.vtkFiltersCore import vtkAppendPolyData
from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter

from congviz.core.atomic import atomic_write_encoded
from congviz.core.lines import STOP_CODES, Polylines, TorsalLines

#: Integer codes of the line kinds written as cell data ``"kind_id"`` (for colouring).
KIND_IDS = {
    "principal-max": 0,
    "principal-min": 1,
    "asymptotic-1": 2,
    "asymptotic-2": 3,
    "torsal-1": 4,
    "torsal-2": 5,
    "torsal-1-B": 6,
    "torsal-2-B": 7,
}


def polylines_to_pyvista(polylines: Polylines, *, min_points: int = 2) -> pv.PolyData:
    """A ``PolyData`` with one VTK poly-line cell per line of at least ``min_points`` points.

    Cell data: ``"kind"`` (string), ``"kind_id"`` (int, :data:`KIND_IDS`, −1 if unknown),
    ``"stop_start"``, ``"stop_end"`` (int codes, :data:`congviz.core.lines.STOP_CODES`),
    ``"line_id"`` (index in ``polylines``), ``"length"``. Point data: ``"face"``.
    """
    sel = np.flatnonzero(polylines.counts >= min_points)
    pl = polylines.select(sel)
    poly = pv.PolyData()
    if pl.n_lines == 0:
        return poly
    poly.points = np.asarray(pl.points, dtype=np.float64)
    cnt = pl.counts
    conn = np.arange(pl.n_points, dtype=np.int64)
    cells = np.insert(conn, pl.offsets[:-1], cnt)
    poly.lines = cells
    poly.cell_data["kind"] = np.asarray(pl.kind, dtype=str)
    poly.cell_data["kind_id"] = np.asarray([KIND_IDS.get(str(k), -1) for k in pl.kind], dtype=np.int32)
    poly.cell_data["stop_start"] = np.asarray([STOP_CODES.get(str(s), -1) for s in pl.stop_start], dtype=np.int32)
    poly.cell_data["stop_end"] = np.asarray([STOP_CODES.get(str(s), -1) for s in pl.stop_end], dtype=np.int32)
    poly.cell_data["line_id"] = sel.astype(np.int64)
    poly.cell_data["length"] = pl.lengths()
    poly.point_data["face"] = pl.faces.astype(np.int64)
    return poly


def strips_to_pyvista(torsal: TorsalLines) -> pv.PolyData:
    """The developable strips of Fig. 3 as a triangle ``PolyData`` (cell data ``"line_id"``)."""
    if len(torsal.strip_faces) == 0:
        return pv.PolyData()
    faces = np.hstack([np.full((len(torsal.strip_faces), 1), 3), torsal.strip_faces]).ravel()
    poly = pv.PolyData(np.asarray(torsal.strip_vertices, dtype=np.float64), faces)
    poly.cell_data["line_id"] = np.asarray(torsal.strip_line, dtype=np.int64)
    return poly


def vtp_bytes(poly: pv.PolyData) -> bytes:
    """``poly`` as a VTK XML ``.vtp`` file in memory (binary, zlib-compressed, base64 inline).

    VTK writes to a string, never to the disk: a full disk is then a Python ``OSError`` in
    :func:`congviz.core.atomic.atomic_write_bytes` rather than a crash inside the C++ writer, and
    the writer's own result is checked.
    """
    poly = pv.wrap(poly)
    w = vtkXMLPolyDataWriter()
    w.SetInputData(poly)
    w.SetWriteToOutputString(True)
    w.SetDataModeToBinary()
    w.SetCompressorTypeToZLib()
    if w.Write() != 1:
        raise OSError("the VTK writer failed")
    text = w.GetOutputString()
    if not text:
        raise OSError("the VTK writer produced no data")
    return text.encode("utf-8") if isinstance(text, str) else bytes(text)


def write_vtp(poly: pv.PolyData, path) -> Path:
    """Write a ``PolyData`` as ``.vtp`` atomically (:func:`congviz.core.atomic.atomic_write_bytes`)."""
    return atomic_write_encoded(path, lambda: vtp_bytes(poly))


def save_vtp(polylines: Polylines, path) -> Path:
    """Write the polylines as a VTK XML ``.vtp`` file (atomically)."""
    return write_vtp(polylines_to_pyvista(polylines), path)


#: Cell data ``"part"`` of a torsal ``.vtp``: the torsal lines on A and B, and the strips' triangles.
TORSAL_PARTS = {"line": 0, "strip": 1}


def torsal_to_pyvista(torsal: TorsalLines) -> pv.PolyData:
    """The torsal lines on A and B (poly-line cells) and their developable strips (triangles) in
    one ``PolyData``: cell data ``"part"`` (:data:`TORSAL_PARTS`) tells them apart, ``"line_id"``
    links a strip to its line; the strips' other line arrays are −1 / NaN (``"kind"`` = ``"strip"``)."""
    lines = polylines_to_pyvista(Polylines.concatenate([torsal.on_a, torsal.on_b]))
    strips = strips_to_pyvista(torsal)
    parts = []
    if lines.n_cells:
        lines.cell_data["part"] = np.full(lines.n_cells, TORSAL_PARTS["line"], dtype=np.int32)
        parts.append(lines)
    if strips.n_cells:
        n = strips.n_cells
        strips.cell_data["kind"] = np.full(n, "strip")
        for name in ("kind_id", "stop_start", "stop_end"):
            strips.cell_data[name] = np.full(n, -1, dtype=np.int32)
        strips.cell_data["length"] = np.full(n, np.nan)
        strips.cell_data["part"] = np.full(n, TORSAL_PARTS["strip"], dtype=np.int32)
        strips.point_data["face"] = np.full(strips.n_points, -1, dtype=np.int64)
        parts.append(strips)
    if len(parts) < 2:
        return parts[0] if parts else pv.PolyData()
    app = vtkAppendPolyData()
    for part in parts:
        app.AddInputData(part)
    app.Update()
    return pv.wrap(app.GetOutput())


def save_torsal_vtp(torsal: TorsalLines, path) -> list[Path]:
    """Write the torsal lines and their strips as one ``.vtp`` (:func:`torsal_to_pyvista`), in one
    atomic write: the file is replaced whole or not at all. Returns ``[path]``."""
    return [write_vtp(torsal_to_pyvista(torsal), Path(path))]
