"""Small batched 3-vector helpers shared by the face geometry (:mod:`congviz.core.focal`), the face
curvatures (:mod:`congviz.core.curvature`) and the drawings (:mod:`congviz.scene.focal_samplers`,
:mod:`congviz.scene.lab`).

Every function works over the last axis and broadcasts over leading ones, so one call serves one
face and all faces. They compute what numpy's ``np.cross`` / ``np.linalg.norm`` compute (the same
products and sums, so bit-identical numbers) without numpy's per-call argument handling, which
dominates the few-vector calls of the face lab's drag frames.
"""

from __future__ import annotations

import numpy as np

from congviz.core.linalg import tangent_components

#: Lengths at or below this count as zero (the guard of :func:`unit` and :func:`plane_basis`).
TINY = 1e-300


def dot(x, y):
    """``<x, y>`` over the last axis (broadcast)."""
    return np.einsum("...i,...i->...", x, y)


def cross(x, y):
    """``x × y`` over the last axis (3-vectors, broadcast): the same products and differences as
    ``np.cross`` (bit-identical results), without its axis moves and copies: ~3 µs instead of ~15 µs
    for a single pair, about half the time on the face arrays of Eq. 13."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim == 1 and y.ndim == 1:
        x0, x1, x2 = x.tolist()
        y0, y1, y2 = y.tolist()
        return np.array([x1 * y2 - x2 * y1, x2 * y0 - x0 * y2, x0 * y1 - x1 * y0])
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    y0, y1, y2 = y[..., 0], y[..., 1], y[..., 2]
    out = np.empty(np.broadcast_shapes(x.shape, y.shape))
    np.subtract(x1 * y2, x2 * y1, out=out[..., 0])
    np.subtract(x2 * y0, x0 * y2, out=out[..., 1])
    np.subtract(x0 * y1, x1 * y0, out=out[..., 2])
    return out


def det3(x, y, z):
    """``[x, y, z]`` (triple product), broadcast."""
    return dot(x, cross(y, z))


def norm(x):
    """``|x|`` over the last axis: what ``np.linalg.norm(x, axis=-1)`` computes for real ``x`` (the
    same sum of squares, so the same numbers), without its per-call checks."""
    x = np.asarray(x, dtype=float)
    return np.sqrt(np.add.reduce(x * x, axis=-1))


def unit(x):
    """``x / |x|`` over the last axis; zero vectors stay zero (no NaN)."""
    n = norm(x)[..., None]
    return x / np.maximum(n, TINY)


def plane_basis(n):
    """Orthonormal ``t1, t2`` with ``t1 × t2 = n̂`` for (batched) nonzero ``n``:
    :func:`congviz.core.linalg.tangent_bases` over any leading axes (a zero ``n``: any basis)."""
    n = np.asarray(n, dtype=float)
    flat = n.reshape(-1, 3)
    zero = ~(norm(flat) > TINY)
    if zero.any():  # a degenerate plane: any basis (not NaN)
        flat = np.where(zero[:, None], np.array([0.0, 0.0, 1.0]), flat)
    # tangent_bases' own per-coordinate construction (the same numbers), without its V×2×3 array
    # (the normal line is computed several times per lab drag frame)
    t = tangent_components(flat[:, 0], flat[:, 1], flat[:, 2])
    shape = n.shape[:-1] + (3,)
    return np.stack(t[:3], axis=-1).reshape(shape), np.stack(t[3:], axis=-1).reshape(shape)


__all__ = ["TINY", "cross", "det3", "dot", "norm", "plane_basis", "unit"]
