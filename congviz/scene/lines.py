"""PyVista conversion of traced lines (:mod:`congviz.core.lines`): polylines and torsal strips."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyvista as pv

from congviz.core.lines import STOP_REASONS, Polylines, TorsalLines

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
    ``"stop_start"``, ``"stop_end"`` (int codes into :data:`congviz.core.lines.STOP_REASONS`),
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
    code = {name: i for i, name in enumerate(STOP_REASONS)}
    poly.cell_data["kind"] = np.asarray(pl.kind, dtype=str)
    poly.cell_data["kind_id"] = np.asarray([KIND_IDS.get(str(k), -1) for k in pl.kind], dtype=np.int32)
    poly.cell_data["stop_start"] = np.asarray([code.get(str(s), -1) for s in pl.stop_start], dtype=np.int32)
    poly.cell_data["stop_end"] = np.asarray([code.get(str(s), -1) for s in pl.stop_end], dtype=np.int32)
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


def save_vtp(polylines: Polylines, path) -> Path:
    """Write the polylines as a VTK XML ``.vtp`` file (atomically)."""
    from congviz.core.atomic import atomic_write

    poly = polylines_to_pyvista(polylines)
    return atomic_write(path, lambda tmp: poly.save(tmp))


def save_torsal_vtp(torsal: TorsalLines, path) -> list[Path]:
    """Write ``stem.vtp`` (lines on A and B) and ``stem_strips.vtp`` (developable strips)."""
    path = Path(path)
    lines = Polylines.concatenate([torsal.on_a, torsal.on_b])
    strips = path.with_name(path.stem + "_strips" + path.suffix)
    from congviz.core.atomic import atomic_write

    save_vtp(lines, path)
    strips_poly = strips_to_pyvista(torsal)
    atomic_write(strips, lambda tmp: strips_poly.save(tmp))
    return [path, strips]
