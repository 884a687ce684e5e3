"""Small PyVista dataset builders shared by the scene modules (the inspector's, the face lab's and
the focal-geometry objects): polylines, triangles, squares, spheres and grid surfaces.

:func:`polydata` builds straight through VTK, without pyvista's checking constructor: the face lab
rebuilds ~25 of these datasets per drag frame.
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from vtkmodules.util.numpy_support import numpy_to_vtkIdTypeArray
from vtkmodules.vtkCommonCore import vtkDoubleArray, vtkIdTypeArray, vtkPoints
from vtkmodules.vtkCommonDataModel import vtkCellArray


def _vtk_doubles(x):
    """A ``vtkDoubleArray`` sharing the rows of ``x`` (``n × k``, made contiguous float64), kept alive
    with it: what ``numpy_support.numpy_to_vtk`` does, without its general-purpose checks."""
    x = np.ascontiguousarray(x, dtype=float)
    arr = vtkDoubleArray()
    arr.SetNumberOfComponents(x.shape[1])
    arr.SetVoidArray(x, x.size, 1)
    arr._numpy_reference = x  # (numpy_to_vtk's name; VTK keeps it with the array)
    return arr


def _vtk_ids(cells):
    """A ``vtkIdTypeArray`` over ``cells`` (for ``vtkCellArray.ImportLegacyFormat``, which copies them)."""
    ids = vtkIdTypeArray()
    if ids.GetDataTypeSize() != 8:  # pragma: no cover - 32-bit vtkIdType builds
        return numpy_to_vtkIdTypeArray(np.ascontiguousarray(cells, dtype=np.int32), deep=True)
    c = np.ascontiguousarray(cells, dtype=np.int64)
    ids.SetVoidArray(c, c.size, 1)
    ids._numpy_reference = c
    return ids


def polydata(points, lines=None, faces=None, normals=None) -> pv.PolyData:
    """``pv.PolyData(points, lines=..., faces=...)`` (cells in VTK's legacy ``[n, i_1 .. i_n, ...]``
    layout) built straight through VTK: a third cheaper than pyvista's checking constructor, which
    matters for the lab's ~25 datasets per drag frame; ``normals``: point normals (``Normals``)."""
    out = pv.PolyData()
    pts = vtkPoints()
    pts.SetData(_vtk_doubles(np.asarray(points, dtype=float).reshape(-1, 3)))
    out.SetPoints(pts)
    for cells, setter in ((lines, out.SetLines), (faces, out.SetPolys)):
        if cells is not None:
            ca = vtkCellArray()
            ca.ImportLegacyFormat(_vtk_ids(cells))
            setter(ca)
    if normals is not None:
        arr = _vtk_doubles(np.asarray(normals, dtype=float).reshape(-1, 3))
        arr.SetName("Normals")
        out.GetPointData().SetNormals(arr)
    return out


def polylines(segments) -> pv.PolyData:
    """One ``PolyData`` of polylines, one per ``(k, 3)`` array of ``segments`` (those under 2 points dropped)."""
    segments = [np.asarray(s, dtype=float) for s in segments if len(s) >= 2]
    if not segments:
        return pv.PolyData()
    pts = np.concatenate(segments)
    n = np.array([len(s) for s in segments])
    # [n_1, 0 .. n_1 − 1, n_2, n_1 .. n_1 + n_2 − 1, ...]: each count, then its points' indices
    cells = np.arange(len(pts) + len(n)) - np.repeat(np.arange(1, len(n) + 1), n + 1)
    start = np.cumsum(n + 1) - (n + 1)
    cells[start] = n
    return polydata(pts, lines=cells)


def square(center, normal, size) -> pv.PolyData:
    """A ``size`` × ``size`` square at ``center`` with the given ``normal`` (one quad)."""
    return pv.Plane(center=center, direction=normal, i_size=size, j_size=size, i_resolution=1, j_resolution=1)


def triangles(tris) -> pv.PolyData:
    """Separate triangles ``tris`` (``(n, 3, 3)``: corners) as one ``PolyData``."""
    tris = np.asarray(tris, dtype=float).reshape(-1, 3, 3)
    pts = tris.reshape(-1, 3)
    faces = np.c_[np.full(len(tris), 3), np.arange(3 * len(tris)).reshape(-1, 3)].ravel()
    return polydata(pts, faces=faces)


def grid_surface(grid, keep_ball=None) -> pv.PolyData:
    """Quad mesh of an ``(n, m, 3)`` grid, quads with a vertex outside ``keep_ball = (center, radius)``
    (or not finite) dropped; unused points are kept (no VTK clean filter: this runs on every drag frame)."""
    grid = np.asarray(grid, dtype=float)
    n, m, _ = grid.shape
    pts = grid.reshape(-1, 3)
    ok = np.all(np.isfinite(pts), axis=1)
    if keep_ball is not None:
        c, r = keep_ball
        ok &= np.linalg.norm(np.nan_to_num(pts) - c, axis=1) <= r
    ii, jj = np.meshgrid(np.arange(n - 1), np.arange(m - 1), indexing="ij")
    q = np.stack([ii * m + jj, (ii + 1) * m + jj, (ii + 1) * m + jj + 1, ii * m + jj + 1], -1).reshape(-1, 4)
    q = q[np.all(ok[q], axis=1)]
    if len(q) == 0:
        return pv.PolyData()
    used = np.unique(q)
    remap = np.zeros(len(pts), dtype=np.int64)
    remap[used] = np.arange(len(used))
    return polydata(np.nan_to_num(pts[used]), faces=np.c_[np.full(len(q), 4), remap[q]].ravel())


def spheres(points, radius) -> pv.PolyData:
    """Spheres of ``radius`` at ``points``, merged into one ``PolyData``."""
    out = None
    for p in points:
        s = pv.Sphere(radius=radius, center=p, theta_resolution=16, phi_resolution=12)
        out = s if out is None else out.merge(s)
    return out if out is not None else pv.PolyData()


__all__ = ["grid_surface", "polydata", "polylines", "spheres", "square", "triangles"]
