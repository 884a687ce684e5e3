"""The size of a mesh: which scales congviz computes at, and the exact power-of-two rescaling.

Curvature scales as 1/length (``K`` as 1/length²), so a mesh has the same answer at any size; the
numerical core works at unit mean edge length (residuals, tolerances and default weights are stated
there) but some kernels form cubes and fourth powers of coordinates (triple products, the jet fit's
moment matrices), which overflow at 1e80 and underflow at 1e-80. :func:`unit_scale` picks a power
of two ``s`` near the mean edge length; dividing by it is exact (no digit of a coordinate changes),
so the analysis of ``mesh / s`` scaled back (:func:`in_file_units`) is the analysis of the mesh.

Representable meshes: every coordinate within ``±MAX_COORDINATE``
and the mean edge length at least ``MIN_EDGE_LENGTH``, so that squared lengths and areas in file
units, ``1/length`` and ``1/length²`` are all normal floating-point numbers; anything else is
rejected with one line (:func:`size_problem`, raised by the loader's repair and by
``analyze`` for an in-memory mesh).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

#: The largest coordinate magnitude accepted (≈ 3.3e150): its square is still a normal float.
MAX_COORDINATE = 2.0 ** 500
#: The smallest mean edge length accepted (≈ 3.1e-151): ``K ~ 1/length²`` is still a normal float.
MIN_EDGE_LENGTH = 2.0 ** -500
#: Meshes whose mean edge length lies within ``2**±ORDINARY_EXPONENT`` are analysed as they are
#: (every kernel is exact enough there, and their results stay bit for bit what they always were).
ORDINARY_EXPONENT = 30


def power_of_two(x: float) -> float:
    """The power of two nearest ``x > 0`` (in the log sense); exact to divide by."""
    m, e = math.frexp(float(x))  # x = m · 2**e, 0.5 <= m < 1
    return math.ldexp(1.0, e - 1 if m < math.sqrt(0.5) else e)


def coordinate_scale(vertices: np.ndarray) -> float:
    """A power of two near the largest ``|coordinate|`` (1 for an all-zero array), so that
    ``vertices / s`` has its largest magnitude in ``[0.7, 1.4)``: quadratic and cubic quantities
    of the scaled coordinates (cross products, volumes) neither overflow nor underflow."""
    top = float(np.max(np.abs(vertices))) if np.size(vertices) else 0.0
    return power_of_two(top) if top > 0 and math.isfinite(top) else 1.0


def size_problem(vertices: np.ndarray, mean_edge_length: float | None = None) -> str | None:
    """Why a mesh is not representable (one line), or ``None``: a coordinate beyond
    ``±MAX_COORDINATE``, or a mean edge length below ``MIN_EDGE_LENGTH`` (its ``K`` would overflow)."""
    top = float(np.max(np.abs(vertices))) if np.size(vertices) else 0.0
    if top > MAX_COORDINATE:
        return (f"coordinates up to {top:.3g} are too large to compute with (congviz accepts |x| <= "
                f"{MAX_COORDINATE:.3g}, where squared lengths stay finite); rescale the mesh")
    if mean_edge_length is not None and 0 < mean_edge_length < MIN_EDGE_LENGTH:
        return (f"the mesh is too small to compute with (mean edge length {mean_edge_length:.3g}; congviz "
                f"accepts >= {MIN_EDGE_LENGTH:.3g}, where K ~ 1/length² stays finite); rescale the mesh")
    return None


def mean_edge_length(mesh) -> float:
    """The mesh's mean edge length computed without overflow or underflow (``TriMesh.mean_edge_length``
    squares the file's coordinates: 0 below ~1e-160, inf above ~1e154)."""
    V = np.asarray(mesh.vertices)
    e = mesh.edges
    if len(e) == 0:
        return 0.0
    c = coordinate_scale(V)
    return float(np.linalg.norm((V[e[:, 1]] - V[e[:, 0]]) / c, axis=1).mean()) * c


def unit_scale(mesh) -> float:
    """``1.0`` for a mesh of ordinary size, else the power of two nearest its mean edge length
    (the factor :func:`congviz.core.analysis.analyze` divides the vertices by before it starts)."""
    h = mean_edge_length(mesh)
    if not (h > 0 and math.isfinite(h)):
        return 1.0
    if abs(math.log2(h)) <= ORDINARY_EXPONENT:
        return 1.0
    return power_of_two(h)


def in_file_units(result, mesh, s: float):
    """The :class:`~congviz.core.analysis.Analysis` of ``mesh / s`` as the analysis of ``mesh``.

    Lengths (vertices, the normality residual per face, Eq. 7/7*/11) scale by ``s``; ``H``, ``k1``,
    ``k2``, the shape operator and its asymmetry by ``1/s``; ``K`` by ``1/s²`` (Eq. 13). Angles, unit
    vectors, and what is stated at unit mean edge length (``c``, ``n``, μ, the noise estimate) stay.
    """
    c = result.curvatures
    curv = replace(c, H=c.H / s, K=c.K / (s * s), k1=c.k1 / s, k2=c.k2 / s,
                   shape_operator=c.shape_operator / s, asymmetry=c.asymmetry / s, residual=c.residual * s)
    moved = result.vertices_initial is not None
    out_mesh = mesh.with_vertices(np.asarray(result.mesh.vertices) * s) if moved else mesh
    return replace(result, mesh=out_mesh, curvatures=curv,
                   vertices_initial=None if not moved else np.asarray(result.vertices_initial) * s)


#: Mean edge lengths the renderer draws (VTK/OpenGL work in single precision: a mesh at 1e-30 or
#: 1e100 is drawn as an empty picture). The analysis itself has no such limit (:func:`unit_scale`).
DRAWABLE_EDGE_LENGTH = (2.0 ** -64, 2.0 ** 100)


def drawing_problem(mesh) -> str | None:
    """Why the renderer cannot draw ``mesh`` at its size (one line), or ``None``."""
    h = mean_edge_length(mesh)
    lo, hi = DRAWABLE_EDGE_LENGTH
    if h > 0 and not lo <= h <= hi:
        return (f"cannot draw a mesh of mean edge length {h:.3g} (the renderer works in single precision: "
                f"{lo:.2g} to {hi:.2g}); its analysis is fine (congviz analyze), rescale the mesh to draw it")
    return None
