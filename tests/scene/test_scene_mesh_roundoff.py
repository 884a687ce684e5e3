"""Round-off curvatures (|κ|·h < 1e-9) are shown as 0: a tilted plane looks like an axis-aligned one."""

from __future__ import annotations

import numpy as np
import pytest

from congviz.core.analysis import analyze
from congviz.core.mesh import TriMesh
from congviz.scene.mesh import (
    ROUNDOFF,
    SceneOptions,
    analysis_polydata,
    display_curvatures,
    display_quantity,
    roundoff_threshold,
    trace_overlay_lines,
)


def _plane(tilted: bool, scale: float = 1.0, seed: int = 1) -> TriMesh:
    from scipy.spatial import Delaunay

    rng = np.random.default_rng(seed)
    xy = rng.random((600, 2))
    v = np.c_[xy, np.zeros(len(xy))] * scale
    if tilted:
        v = v @ np.linalg.qr(rng.normal(size=(3, 3)))[0].T + rng.normal(size=3) * scale
    return TriMesh(v, Delaunay(xy).simplices)


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e4])
def test_tilted_plane_is_shown_flat_like_an_axis_aligned_one(scale):
    a = analyze(_plane(True, scale))
    tau = roundoff_threshold(a.mesh)
    raw = np.abs(a.H)
    assert 0 < raw.max() < tau  # there is round-off in the raw result, below the threshold
    for q in ("H", "K", "k1", "k2"):
        assert np.all(display_quantity(a, q) == 0.0)
        assert np.all(analysis_polydata(a).cell_data[q] == 0.0)
    opt = SceneOptions(show="H").resolved(a)
    assert opt.clim == (-1.0, 1.0)  # the flat-colour range of an exact plane, not ±1e-13
    flat = analyze(_plane(False, scale))
    assert SceneOptions(show="H").resolved(flat).clim == opt.clim
    # no asymptotic (or principal) lines on round-off
    assert trace_overlay_lines(a, "asymptotic").n_lines == 0
    assert trace_overlay_lines(a, "principal").n_lines == 0
    np.testing.assert_array_equal(a.H, a.curvatures.H)  # the stored result is unchanged


def test_real_curvature_is_kept_and_cylinder_K_is_zeroed():
    from congviz.core.surfaces import icosphere_mesh, torus_mesh

    a = analyze(icosphere_mesh(3, radius=1e6))  # big but curved: |κ| h ~ 1e-1, far above round-off
    assert display_curvatures(a) is a.curvatures or np.array_equal(display_quantity(a, "H"), a.H)
    t = analyze(torus_mesh(32, 16))
    np.testing.assert_array_equal(display_quantity(t, "K"), t.K)
    assert ROUNDOFF * 1e3 < 1e-5  # the threshold is far below any drawn signal


def test_cylinder_gaussian_curvature_roundoff_is_zero():
    import trimesh

    cyl = trimesh.creation.cylinder(radius=1.0, height=4.0, sections=64)
    # the open side wall only (the caps are planes)
    keep = np.abs(cyl.face_normals[:, 2]) < 1e-6
    m = TriMesh(cyl.vertices, cyl.faces[keep])
    a = analyze(m)
    k_small = np.minimum(np.abs(a.k1), np.abs(a.k2))
    parab = k_small < roundoff_threshold(a.mesh)
    assert parab.mean() > 0.5  # the axial curvature of a cylinder is round-off
    shown = display_quantity(a, "K")
    assert np.all(shown[parab] == 0.0)
    np.testing.assert_array_equal(shown[~parab], a.K[~parab])
