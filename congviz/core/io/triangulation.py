"""Polygons split into triangles: ear clipping in each polygon's best-fit (Newell) plane, batched
over polygons with the same number of corners."""

from __future__ import annotations

import numpy as np

_EAR_BATCH_MAX = 64  # polygons with more sides are ear-clipped one at a time


def triangulate(V: np.ndarray, idx: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, int]:
    """Triangles ``T×3`` from flat polygons (in polygon order) and the number of polygons split."""
    starts = np.r_[0, np.cumsum(sizes)[:-1]].astype(np.int64)
    is_tri = sizes == 3
    if is_tri.all():
        return idx.reshape(-1, 3).copy(), 0
    out_f = []
    out_t = []
    tf = np.flatnonzero(is_tri)
    if tf.size:
        out_f.append(tf)
        out_t.append(idx[starts[tf, None] + np.arange(3)])
    n_poly = 0
    for n in np.unique(sizes[sizes > 3]):
        n = int(n)
        fs = np.flatnonzero(sizes == n)
        n_poly += fs.size
        loc = idx[starts[fs, None] + np.arange(n)]  # B×n vertex indices
        if n <= _EAR_BATCH_MAX:
            chunk = max(1, 4_000_000 // (n * n))
            for s in range(0, len(fs), chunk):
                L = loc[s : s + chunk]
                x, y = _project_polygons(V[L])
                ears = _ear_clip_batch(x, y)  # B×(n-2)×3 local corner indices
                B = len(L)
                out_t.append(np.take_along_axis(L[:, None, :], ears.reshape(B, 1, -1), axis=2).reshape(-1, 3))
                out_f.append(np.repeat(fs[s : s + chunk], n - 2))
        else:
            for i, f in enumerate(fs):
                x, y = _project_polygons(V[loc[i]][None])
                ears = _ear_clip_single(x[0], y[0])
                out_t.append(loc[i][ears])
                out_f.append(np.full(len(ears), f))
    if not out_f:  # only polygons with fewer than 3 corners
        return np.zeros((0, 3), dtype=np.int64), 0
    fsrc = np.concatenate(out_f)
    tris = np.concatenate(out_t).astype(np.int64)
    return tris[np.argsort(fsrc, kind="stable")], n_poly


def _project_polygons(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """2-D coordinates (``B×n`` each) of polygons ``B×n×3`` in their best-fit (Newell) planes.

    The basis is right-handed with the Newell normal, so the polygons come out counter-clockwise.
    """
    c = P - P.mean(axis=1, keepdims=True)
    nrm = np.cross(c, np.roll(c, -1, axis=1)).sum(axis=1)
    ln = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(ln > 0, nrm / np.where(ln > 0, ln, 1.0), np.array([0.0, 0.0, 1.0]))
    axis = np.eye(3)[np.argmin(np.abs(nrm), axis=1)]
    u = np.cross(nrm, axis)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    w = np.cross(nrm, u)
    x = np.einsum("bnk,bk->bn", c, u)
    y = np.einsum("bnk,bk->bn", c, w)
    return x, y


def _ear_clip_batch(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ear clipping of ``B`` counter-clockwise polygons with ``n`` corners at once: ``B×(n-2)×3``."""
    B, n = x.shape
    ext = np.maximum(np.ptp(x, axis=1), np.ptp(y, axis=1))
    eps = (1e-12 * ext * ext)[:, None]
    rem = np.tile(np.arange(n), (B, 1))
    rows = np.arange(B)[:, None]
    tris = []
    for m in range(n, 3, -1):
        xr = x[rows, rem]
        yr = y[rows, rem]
        xp, yp = np.roll(xr, 1, axis=1), np.roll(yr, 1, axis=1)
        xn, yn = np.roll(xr, -1, axis=1), np.roll(yr, -1, axis=1)
        cr = (xr - xp) * (yn - yp) - (yr - yp) * (xn - xp)  # B×m, > 0: convex corner
        convex = cr > eps
        # does remaining point s (axis 2) lie in the ear triangle (prev, t, next) of candidate t (axis 1)?
        X = xr[:, None, :]
        Y = yr[:, None, :]
        P0x, P0y = xp[:, :, None], yp[:, :, None]
        P1x, P1y = xr[:, :, None], yr[:, :, None]
        P2x, P2y = xn[:, :, None], yn[:, :, None]
        e = eps[:, :, None]
        d1 = (P1x - P0x) * (Y - P0y) - (P1y - P0y) * (X - P0x)
        d2 = (P2x - P1x) * (Y - P1y) - (P2y - P1y) * (X - P1x)
        d3 = (P0x - P2x) * (Y - P2y) - (P0y - P2y) * (X - P2x)
        inside = (d1 >= -e) & (d2 >= -e) & (d3 >= -e)
        same = ((X == P0x) & (Y == P0y)) | ((X == P1x) & (Y == P1y)) | ((X == P2x) & (Y == P2y))
        blocked = (inside & ~same).any(axis=2)
        ear = convex & ~blocked
        has = ear.any(axis=1)
        t = np.where(has, ear.argmax(axis=1), cr.argmax(axis=1))
        b = np.arange(B)
        tris.append(np.stack([rem[b, t - 1], rem[b, t], rem[b, (t + 1) % m]], axis=1))
        keep = np.ones((B, m), dtype=bool)
        keep[b, t] = False
        rem = rem[keep].reshape(B, m - 1)
    tris.append(rem)
    return np.stack(tris, axis=1)


def _ear_clip_single(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ear clipping of one counter-clockwise polygon (for polygons with many corners)."""
    n = len(x)
    ext = max(np.ptp(x), np.ptp(y))
    eps = 1e-12 * ext * ext
    rem = list(range(n))
    tris = []

    def corner_cross(i0, i1, i2):
        return (x[i1] - x[i0]) * (y[i2] - y[i0]) - (y[i1] - y[i0]) * (x[i2] - x[i0])

    while len(rem) > 3:
        m = len(rem)
        ra = np.asarray(rem)
        xr, yr = x[ra], y[ra]
        best_t, best_cr = 0, -np.inf
        for t in range(m):
            i0, i1, i2 = rem[t - 1], rem[t], rem[(t + 1) % m]
            c = corner_cross(i0, i1, i2)
            if c > best_cr:
                best_t, best_cr = t, c
            if c <= eps:
                continue
            d1 = (x[i1] - x[i0]) * (yr - y[i0]) - (y[i1] - y[i0]) * (xr - x[i0])
            d2 = (x[i2] - x[i1]) * (yr - y[i1]) - (y[i2] - y[i1]) * (xr - x[i1])
            d3 = (x[i0] - x[i2]) * (yr - y[i2]) - (y[i0] - y[i2]) * (xr - x[i2])
            inside = (d1 >= -eps) & (d2 >= -eps) & (d3 >= -eps)
            same = np.zeros(m, dtype=bool)
            for i in (i0, i1, i2):
                same |= (xr == x[i]) & (yr == y[i])
            if not (inside & ~same).any():
                best_t = t
                break
        t = best_t
        tris.append((rem[t - 1], rem[t], rem[(t + 1) % m]))
        del rem[t]
    tris.append(tuple(rem))
    return np.asarray(tris, dtype=np.int64)
