"""Face curvatures of big meshes in blocks of faces, with cancel points between the blocks.

Eq. 13 (:func:`congviz.core.curvature.face_curvatures`) and β are per face, and the Steiner patch
means (:func:`congviz.core.curvature.patch_curvatures`) need only the faces around a face. So
:func:`blockwise_face_curvatures` computes them on blocks of faces (the patch means on a block
plus the faces sharing a vertex with it, blocks taken in Morton order of the faces' first vertices
so that this halo stays small on any face order). Between two blocks it polls ``cancel`` and raises
:class:`congviz.core.linalg.Cancelled`: the app's worker can stop a run after the optimiser within
a fraction of a second at a million faces, where the one-piece computation takes seconds. The
results are those of the one-piece functions (the same formulas per face and the same sums:
bit-identical in tests/core/test_facewise.py).
"""

from __future__ import annotations

from dataclasses import fields, replace

import numpy as np

from congviz.core.curvature import (
    FaceCurvatures,
    beta_angles,
    bow_tensors,
    face_curvatures,
    patch_curvatures,
    patch_reach,
)
from congviz.core.linalg import Cancelled, is_cancelled, polling
from congviz.core.mesh import vertex_face_matrix_of

#: Faces per block (Eq. 13: ~0.1 s per block at 1M faces on the 2-core test machine).
FACE_BLOCK = 65536
#: Faces per block of the patch means (each block also touches its halo of neighbouring faces, so
#: blocks cost ~30 % more than one piece: meshes up to PATCH_ONE_PIECE faces take one piece, ~0.2 s);
#: halved for every ring beyond two of the "ring3"/"ring4" patches, whose halos are wider.
PATCH_BLOCK = 32768
PATCH_ONE_PIECE = 131072


def _poll(cancel, what: str) -> None:
    if is_cancelled(cancel):
        raise Cancelled(f"{what} cancelled")


def take(curv: FaceCurvatures, rows) -> FaceCurvatures:
    """The faces ``rows`` of ``curv`` (every per-face array indexed)."""
    return replace(curv, **{f.name: getattr(curv, f.name)[rows] for f in fields(curv) if f.name != "version"})


def _spread_bits(x: np.ndarray) -> np.ndarray:
    """10-bit integers → the same bits at every third position (for Morton codes)."""
    x = x.astype(np.uint64)
    x = (x | (x << np.uint64(16))) & np.uint64(0x030000FF)
    x = (x | (x << np.uint64(8))) & np.uint64(0x0300F00F)
    x = (x | (x << np.uint64(4))) & np.uint64(0x030C30C3)
    return (x | (x << np.uint64(2))) & np.uint64(0x09249249)


_SPREAD = _spread_bits(np.arange(1024))


def morton_order(points: np.ndarray) -> np.ndarray:
    """Indices of ``points`` (``N×3``) sorted along a Morton (Z-order) curve, 10 bits per axis."""
    p = np.asarray(points, dtype=np.float64)
    if len(p) == 0:
        return np.zeros(0, dtype=np.int64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    q = (p - lo) * (1023.0 / np.maximum(hi - lo, 1e-300))
    q = np.clip(np.nan_to_num(q), 0, 1023).astype(np.intp)
    key = _SPREAD[q[:, 0]] | (_SPREAD[q[:, 1]] << np.uint64(1)) | (_SPREAD[q[:, 2]] << np.uint64(2))
    return np.argsort(key, kind="stable")


def blockwise_beta_angles(vertices, faces, normals, cancel=None, block: int | None = None) -> np.ndarray:
    """:func:`congviz.core.curvature.beta_angles` in blocks of faces (``block``, default
    :data:`FACE_BLOCK`), polling ``cancel`` between them."""
    faces = np.asarray(faces, dtype=np.int64)
    block = block or FACE_BLOCK
    out = []
    for s in range(0, max(len(faces), 1), block):
        _poll(cancel, "β angles")
        out.append(beta_angles(vertices, faces[s : s + block], normals))
    return np.concatenate(out)


def _scatter(out: dict | None, rows, part: FaceCurvatures, F: int) -> dict:
    """Write the faces of ``part`` to the rows ``rows`` of the per-face arrays ``out`` (allocated
    on the first call)."""
    names = [f.name for f in fields(part) if f.name != "version"]
    if out is None:
        out = {n: np.empty((F,) + getattr(part, n).shape[1:], dtype=getattr(part, n).dtype) for n in names}
    for n in names:
        out[n][rows] = getattr(part, n)
    return out


def _halo(VF, faces: np.ndarray, rows: np.ndarray, rings: int) -> np.ndarray:
    """Sorted indices of the faces within ``rings`` face rings of the faces ``rows`` (ring 1: every
    face sharing a vertex with them): all that the patches of ``rows`` read. Marks instead of sorts:
    the gathers are the block's size, the scans of the marks one byte per vertex and face."""
    vmark = np.zeros(VF.shape[0], dtype=bool)
    fmark = np.zeros(VF.shape[1], dtype=bool)
    vmark[faces[rows]] = True
    for ring in range(rings):
        fmark[VF[np.flatnonzero(vmark)].indices] = True
        if ring + 1 < rings:
            vmark[faces[fmark]] = True
    return np.flatnonzero(fmark)


def _compact(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices, local faces)``: the sorted vertices the ``faces`` use and the faces renumbered
    into them (``np.unique(faces, return_inverse=True)`` by marks instead of a sort)."""
    used = np.zeros(n_vertices, dtype=bool)
    used[faces] = True
    vids = np.flatnonzero(used)
    lut = np.empty(n_vertices, dtype=np.int64)
    lut[vids] = np.arange(len(vids))
    return vids, lut[faces]


def blockwise_face_curvatures(vertices, faces, normals, version: int = 2, patch: str = "face", *,
                              cancel=None, block: int | None = None, patch_block: int | None = None
                              ) -> FaceCurvatures:
    """``patch_curvatures(face_curvatures(...), patch)`` (Eq. 13, then the Steiner patch mean) in
    blocks of faces (``block``, ``patch_block``; defaults :data:`FACE_BLOCK`, :data:`PATCH_BLOCK`, and
    the patch means in one piece up to :data:`PATCH_ONE_PIECE` faces),
    polling ``cancel`` (a ``threading.Event`` or a callable) before every block; raises
    :class:`congviz.core.linalg.Cancelled` when it is set."""
    one_piece = patch_block or PATCH_ONE_PIECE  # faces for one-piece patch means
    block = block or FACE_BLOCK
    a = np.asarray(vertices, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    F = len(faces)
    if F <= block:
        _poll(cancel, "face curvatures")
        curv = face_curvatures(a, faces, normals, version)
    else:
        out = None
        for s in range(0, F, block):
            _poll(cancel, "face curvatures")
            out = _scatter(out, slice(s, s + block), face_curvatures(a, faces[s : s + block], normals, version), F)
        curv = FaceCurvatures(**out, version=int(version))
    if patch == "face" or F == 0:
        return curv
    _poll(cancel, "patch curvatures")
    if F <= one_piece:
        return patch_curvatures(a, faces, curv, patch, normals=normals)
    # vertex → incident faces (CSR rows), for the halo of each block
    VF = polling(lambda: vertex_face_matrix_of(faces, a.shape[0], dtype=np.int8), cancel, "patch curvatures")
    # how far a face's patch reaches: its edge/vertex neighbours (1), or the k-ring neighbourhoods of
    # its vertices' stars ("vertex" = 1 ring, "ringk" = k rings, "curved" 3: curvature.patch_reach)
    rings = patch_reach(patch)
    bows = None
    if patch == "curved":  # the edges' operators from the whole mesh: the blocks then read 1 ring
        bows = polling(lambda: bow_tensors(a, faces, curv), cancel, "patch curvatures")
        rings = 1
    if not patch_block:  # a block's work grows with its halo: ~2x per ring beyond 2
        patch_block = PATCH_BLOCK if rings <= 2 else max(PATCH_BLOCK >> (rings - 2), 1024)
    # blocks of nearby faces: small halos on any face order
    order = polling(lambda: morton_order(a[faces[:, 0]]), cancel, "patch curvatures")
    out = None
    for s in range(0, F, patch_block):
        _poll(cancel, "patch curvatures")
        rows = np.sort(order[s : s + patch_block])
        halo = _halo(VF, faces, rows, rings)  # the block and every face its patches reach
        # the halo's own vertices only (numbered in the same order): the sparse vertex matrices of
        # a block are then the block's size, not the whole mesh's
        vids, local = _compact(faces[halo], a.shape[0])
        sub = patch_curvatures(a[vids], local, take(curv, halo), patch,
                               normals=None if normals is None else np.asarray(normals)[vids],
                               bows=None if bows is None else bows[vids])
        out = _scatter(out, rows, take(sub, np.searchsorted(halo, rows)), F)
    return FaceCurvatures(**out, version=curv.version)
