"""The sample meshes of :mod:`congviz.core.surfaces`: the implicit surfaces' exact curvatures, their
marching-cubes meshes, and the disk with holes (the asset it generates)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from congviz.core import surfaces as S
from congviz.core.io import load_mesh
from congviz.core.surfaces import disk_with_holes_mesh

CLOSED = [S.sphere(1.3), S.ellipsoid(), S.torus(), S.blobby()]


def _points_on(surf: S.Surface, n: int = 400, seed: int = 0) -> np.ndarray:
    """Random points of the box projected onto the surface (kept where the projection converged)."""
    rng = np.random.default_rng(seed)
    lo, hi = surf.bounds()
    x = surf.project(lo + (hi - lo) * rng.random((n, 3)), iterations=40)
    f, g, _ = surf.value_grad_hess(x)
    gn = np.linalg.norm(g, axis=1)
    return x[(gn > 1e-6) & (np.abs(f) < 1e-12 * np.maximum(gn, 1e-6))]


@pytest.mark.parametrize("surf", CLOSED, ids=lambda s: s.name)
def test_gradient_and_hessian_are_derivatives_of_the_value(surf):
    x = _points_on(surf)
    _, g, Hs = surf.value_grad_hess(x)
    eps = 1e-5
    for i in range(3):
        d = np.zeros(3)
        d[i] = eps
        fp, gp, _ = surf.value_grad_hess(x + d)
        fm, gm, _ = surf.value_grad_hess(x - d)
        np.testing.assert_allclose((fp - fm) / (2 * eps), g[:, i], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose((gp - gm) / (2 * eps), Hs[:, :, i], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("surf", CLOSED, ids=lambda s: s.name)
def test_curvature_matches_the_derivative_of_the_normal_field(surf):
    """H = −½ tr dn, K = det dn on the tangent plane (outward n: H = −1/R on a sphere), dn by differences."""
    x = _points_on(surf)
    n = surf.normal(x)
    t1 = np.cross(n, np.where(np.abs(n[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    t2 = np.cross(n, t1)
    eps = 1e-6
    dn = [(surf.normal(x + eps * t) - surf.normal(x - eps * t)) / (2 * eps) for t in (t1, t2)]
    W = np.stack([np.stack([np.einsum("ij,ij->i", dn[b], t) for t in (t1, t2)], 1) for b in range(2)], 2)
    H, K = surf.curvature(x)
    np.testing.assert_allclose(H, -0.5 * (W[:, 0, 0] + W[:, 1, 1]), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(K, W[:, 0, 0] * W[:, 1, 1] - W[:, 0, 1] * W[:, 1, 0], rtol=1e-5, atol=1e-6)


def test_known_values_sphere_ellipsoid_torus():
    x = _points_on(S.sphere(1.3))
    H, K = S.sphere(1.3).curvature(x)
    np.testing.assert_allclose(H, -1 / 1.3)
    np.testing.assert_allclose(K, 1 / 1.3**2)
    a, b, c = 1.0, 0.75, 0.5
    x = _points_on(S.ellipsoid(a, b, c))
    _, K = S.ellipsoid(a, b, c).curvature(x)
    q = (x**2 / np.array([a, b, c]) ** 4).sum(axis=1)
    np.testing.assert_allclose(K, 1.0 / (a * b * c) ** 2 / q**2, rtol=1e-10)
    R, r = 1.0, 0.4
    x = _points_on(S.torus(R, r))
    cos_t = (np.hypot(x[:, 0], x[:, 1]) - R) / r
    H, K = S.torus(R, r).curvature(x)
    np.testing.assert_allclose(K, cos_t / (r * (R + r * cos_t)), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(H, -(R + 2 * r * cos_t) / (2 * r * (R + r * cos_t)), rtol=1e-9)
    k1, k2 = S.torus(R, r).principal_curvatures(x)
    tube, parallel = -1 / r * np.ones_like(cos_t), -cos_t / (R + r * cos_t)
    np.testing.assert_allclose(k1, np.maximum(tube, parallel), atol=1e-9)
    np.testing.assert_allclose(k2, np.minimum(tube, parallel), atol=1e-9)


@pytest.mark.parametrize("surf", CLOSED, ids=lambda s: s.name)
def test_principal_curvatures_sum_and_product(surf):
    x = _points_on(surf)
    H, K = surf.curvature(x)
    k1, k2 = surf.principal_curvatures(x)
    assert np.all(k1 >= k2)
    np.testing.assert_allclose(k1 + k2, 2 * H, atol=1e-12)
    np.testing.assert_allclose(k1 * k2, K, rtol=1e-9, atol=1e-9)


def test_blobby_is_non_convex():
    _, K = S.blobby().curvature(_points_on(S.blobby(), 2000))
    assert (K < 0).mean() > 0.05 and (K > 0).mean() > 0.5


@pytest.mark.parametrize("surf,genus", [(S.sphere(), 0), (S.ellipsoid(), 0), (S.torus(), 1), (S.blobby(), 0)],
                         ids=lambda s: getattr(s, "name", str(s)))
def test_marching_cubes_mesh_is_closed_outward_and_on_the_surface(surf, genus):
    mesh, _ = S.marching_cubes_mesh(surf, 32)
    V, F = mesh.n_vertices, mesh.n_faces
    assert V - mesh.edges.shape[0] + F == 2 - 2 * genus  # closed, one component of the right genus
    f, g, _ = surf.value_grad_hess(mesh.vertices)
    assert np.max(np.abs(f) / np.linalg.norm(g, axis=1)) < 1e-10 * np.max(surf.bounds()[1])
    agree = np.einsum("ij,ij->i", surf.normal(mesh.face_barycenters), mesh.face_cross) > 0
    assert agree.all()
    assert mesh.face_areas.min() > 0
    # valence of a marching-cubes triangulation: irregular, not the 6 of a regular grid
    valence = np.bincount(mesh.edges.reshape(-1), minlength=V)
    assert valence.min() <= 4 and valence.max() >= 8


def test_marching_cubes_resolution_scales_the_face_count():
    res = S.marching_cubes_resolution(S.ellipsoid(), 20000)
    n = S.marching_cubes_mesh(S.ellipsoid(), res, project=False)[0].n_faces
    assert 0.8 * 20000 < n < 1.25 * 20000


def test_degenerate_marching_cubes_triangles_are_repaired_as_the_loader_would():
    """A grid through (±1, 0, 0) of the unit sphere makes marching cubes emit zero-area triangles."""
    mesh, repairs = S.marching_cubes_mesh(S.sphere(), 20, offset=0.0, project=False)
    assert any("degenerate" in r for r in repairs), repairs
    assert mesh.face_areas.min() > 0
    assert mesh.n_vertices - mesh.edges.shape[0] + mesh.n_faces == 2


def test_rounded_box_lies_on_the_rounded_box():
    m = S.rounded_box(half=(1.0, 0.7, 0.5), radius=0.2)
    d = np.linalg.norm(np.maximum(np.abs(m.vertices) - np.array([0.8, 0.5, 0.3]), 0.0), axis=1)
    np.testing.assert_allclose(d, 0.2, atol=1e-12)


@pytest.mark.parametrize("make,components", [
    (S.rounded_box, 1), (S.capped_cylinder, 1), (lambda: S.voxel_union(S.BRACKET_CELLS), 1),
    (S.box_cylinder_level_set, 1), (S.small_parts, 15)], ids=["rounded-box", "capped-cylinder", "voxel-union",
                                                           "box-cylinder-mc", "small-parts"])
def test_cad_like_shapes_are_closed_outward_manifolds(make, components):
    from congviz.core.io.repair import repair_mesh

    m = make()
    repaired, repairs = repair_mesh(m.vertices, m.faces)
    assert repaired.n_faces == m.n_faces and repaired.n_vertices == m.n_vertices
    assert all("connected components" in r for r in repairs), repairs
    assert m.n_vertices - m.edges.shape[0] + m.n_faces == 2 * components  # closed, genus-0 parts
    c = m.face_corners
    assert np.einsum("ij,ij->", c[:, 0], np.cross(c[:, 1], c[:, 2])) > 0  # outward
    np.testing.assert_array_equal(repaired.faces, m.faces)  # the winding needed no fixing


ROOT = Path(__file__).resolve().parents[2]


def test_disk_with_holes_is_the_asset_and_has_three_holes():
    m = disk_with_holes_mesh()
    asset, _ = load_mesh(ROOT / "assets" / "disk_holes.obj")
    assert m.faces.shape == asset.faces.shape and np.array_equal(m.faces, asset.faces)
    assert np.allclose(m.vertices, asset.vertices, rtol=0, atol=1e-9)  # the OBJ keeps 10 digits
    # an open disk with three holes: χ = 1 − 3 = −2, four boundary loops
    V, E, F = m.n_vertices, len(m.edges), m.n_faces
    assert V - E + F == -2
    assert m.degrees_of_freedom < 0
    n = np.cross(m.vertices[m.faces[:, 1]] - m.vertices[m.faces[:, 0]],
                 m.vertices[m.faces[:, 2]] - m.vertices[m.faces[:, 0]])
    assert np.all(n[:, 2] > 0)  # wound towards +z


def test_disk_with_holes_is_deterministic_and_sized_by_its_spacing():
    a, b = disk_with_holes_mesh(48, 0.12), disk_with_holes_mesh(48, 0.12)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)
    assert a.n_faces < disk_with_holes_mesh().n_faces / 10
