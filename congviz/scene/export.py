"""An :class:`~congviz.core.analysis.Analysis` as a ``pyvista.PolyData`` and as a ParaView ``.vtp``.

:func:`analysis_to_pyvista` is what :meth:`Analysis.to_pyvista` returns: the triangles with the
face quantities as cell data (``H, K, k1, k2, beta, residual`` scalars; ``dir1, dir2`` principal
directions, unit 3-vectors, ``k1 ≥ k2``) and the optimised congruence vectors ``e_i`` as point data
``normals`` (the active normals), besides the estimated ones as ``normals_initial``; the curvatures
at the vertices (:attr:`Analysis.vertex`, Remark 4.3) are point data of the same names
(:data:`POINT_ARRAYS`: ``H, K, k1, k2, dir1, dir2``), for smooth shading and point-based filters.
Signs are the paper's (outward normals: a sphere has ``H = −1/R``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyvista as pv

from congviz.core.export import FACE_SCALARS
from congviz.scene.lines import write_vtp as write_polydata  # VTK writes to memory, then an atomic write
from congviz.scene.mesh import mesh_polydata

#: Cell arrays of :func:`analysis_to_pyvista`.
CELL_ARRAYS = (*FACE_SCALARS, "dir1", "dir2")
#: Point arrays of :func:`analysis_to_pyvista` from :attr:`Analysis.vertex` (besides the normals).
POINT_ARRAYS = ("H", "K", "k1", "k2", "dir1", "dir2")


def analysis_to_pyvista(analysis) -> pv.PolyData:
    """The analysed surface: cell data :data:`CELL_ARRAYS`, point normals ``e_i`` (see module doc)."""
    poly = mesh_polydata(analysis.mesh, {q: getattr(analysis, q) for q in FACE_SCALARS})
    for d in ("dir1", "dir2"):
        poly.cell_data[d] = np.asarray(getattr(analysis, d), dtype=np.float64)
    e = np.asarray(analysis.normals, dtype=np.float64)
    poly.point_data["normals_initial"] = np.asarray(analysis.normals_initial, dtype=np.float64)
    poly.point_data["normals"] = e
    vq = analysis.vertex
    for name in POINT_ARRAYS:
        poly.point_data[name] = np.asarray(getattr(vq, name), dtype=np.float64)
    poly.point_data.active_normals_name = "normals"
    poly.field_data["congviz_settings"] = [json.dumps(analysis.settings.to_dict())]
    return poly


def write_vtp(analysis, path) -> Path:
    """Write :func:`analysis_to_pyvista` as VTK XML poly data (binary), atomically."""
    return write_polydata(analysis_to_pyvista(analysis), path)


def minimal_to_pyvista(result) -> pv.PolyData:
    """A :class:`congviz.core.minimal.MinimalAnalysis` as ``PolyData``: cell data ``H``, ``h_H``,
    ``relative_residual``, ``failing``; point data ``normals`` (the congruence found, active),
    ``normals_initial``, ``normal_turn``."""
    rep = result.report
    poly = mesh_polydata(result.mesh, {"H": rep.H, "h_H": rep.h_H, "relative_residual": rep.relative_residual,
                                       "failing": rep.faces_failing.astype(np.float64)})
    poly.point_data["normals_initial"] = np.asarray(rep.normals_initial, dtype=np.float64)
    poly.point_data["normal_turn"] = np.asarray(rep.normal_turn, dtype=np.float64)
    poly.point_data["normals"] = np.asarray(rep.normals, dtype=np.float64)
    poly.point_data.active_normals_name = "normals"
    return poly


def write_minimal_vtp(result, path) -> Path:
    """Write :func:`minimal_to_pyvista` as VTK XML poly data, atomically."""
    return write_polydata(minimal_to_pyvista(result), path)
