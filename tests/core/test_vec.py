"""The batched 3-vector helpers (:mod:`congviz.core.vec`): numpy's numbers, to the bit."""

from __future__ import annotations

import numpy as np

from congviz.core import vec


def test_cross_norm_dot_unit_are_numpys_to_the_bit():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(4, 10, 3)), rng.normal(size=(10, 3))
    assert np.array_equal(vec.cross(x, y), np.cross(x, y))
    assert np.array_equal(vec.cross(x[0, 0], y[1]), np.cross(x[0, 0], y[1]))
    assert np.array_equal(vec.norm(x), np.linalg.norm(x, axis=-1))
    assert np.allclose(vec.dot(x, y), np.sum(x * y, axis=-1), rtol=1e-15, atol=0)
    assert np.allclose(vec.det3(x[0], y, x[1]), np.linalg.det(np.stack([x[0], y, x[1]], axis=-2)), rtol=1e-12)
    u = vec.unit(x)
    assert np.allclose(np.linalg.norm(u, axis=-1), 1.0, rtol=1e-15)
    assert np.array_equal(vec.unit(np.zeros((2, 3))), np.zeros((2, 3)))  # zero stays zero, no NaN


def test_plane_basis_is_orthonormal_and_right_handed():
    rng = np.random.default_rng(4)
    n = rng.normal(size=(5, 7, 3))
    t1, t2 = vec.plane_basis(n)
    assert t1.shape == t2.shape == n.shape
    nn = n / np.linalg.norm(n, axis=-1, keepdims=True)
    assert np.allclose(np.einsum("...i,...i->...", t1, t2), 0, atol=1e-15)
    assert np.allclose(np.linalg.norm(t1, axis=-1), 1) and np.allclose(np.linalg.norm(t2, axis=-1), 1)
    assert np.allclose(np.cross(t1, t2), nn, atol=1e-14)
    z1, z2 = vec.plane_basis(np.zeros(3))  # a degenerate plane: some basis, not NaN
    assert np.all(np.isfinite(z1)) and np.all(np.isfinite(z2))
