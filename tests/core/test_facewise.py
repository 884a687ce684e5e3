"""Blockwise face curvatures and the cancel points of the whole analysis (cancel latency).

The blocks are made tiny here so that a small mesh has many of them; no timing is asserted: the
tests check that the blockwise results equal the one-piece ones and that a cancel request at any
poll stops the run there.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from congviz.core import estimators, facewise, linalg, optimize
from congviz.core import surfaces as S
from congviz.core.analysis import analyze
from congviz.core.curvature import PATCHES, beta_angles, face_curvatures, patch_curvatures
from congviz.core.linalg import Cancelled
from congviz.core.mesh import TriMesh
from congviz.core.normals import vertex_normals


def _same(a, b):
    for f in fields(a):
        if f.name == "version":
            assert a.version == b.version
            continue
        x, y = getattr(a, f.name), getattr(b, f.name)
        assert x.shape == y.shape, f.name
        np.testing.assert_array_equal(x, y, err_msg=f.name)


def _scrambled(mesh: TriMesh, seed=0) -> TriMesh:
    """The same surface with its vertices and faces in random order (no locality at all)."""
    rng = np.random.default_rng(seed)
    pv = rng.permutation(mesh.n_vertices)
    inv = np.empty_like(pv)
    inv[pv] = np.arange(len(pv))
    f = inv[mesh.faces][rng.permutation(mesh.n_faces)]
    return TriMesh(mesh.vertices[pv], f)


@pytest.mark.parametrize("patch", PATCHES)
@pytest.mark.parametrize("version", [1, 2, 3])
def test_blockwise_curvatures_equal_the_one_piece_ones(patch, version):
    for mesh in (S.irregular_ellipsoid_mesh(600), _scrambled(S.torus_mesh(24, 12))):
        e = vertex_normals(mesh, "area")
        ref = patch_curvatures(mesh.vertices, mesh.faces, face_curvatures(mesh.vertices, mesh.faces, e, version),
                               patch, normals=e)
        got = facewise.blockwise_face_curvatures(mesh.vertices, mesh.faces, e, version, patch, block=97,
                                                 patch_block=53)
        _same(ref, got)
        np.testing.assert_array_equal(facewise.blockwise_beta_angles(mesh.vertices, mesh.faces, e, block=61),
                                      beta_angles(mesh.vertices, mesh.faces, e))


def test_morton_order_is_a_permutation_that_groups_nearby_points():
    rng = np.random.default_rng(1)
    p = rng.random((5000, 3))
    order = facewise.morton_order(p)
    assert np.array_equal(np.sort(order), np.arange(len(p)))
    # consecutive points along the curve are far closer than random pairs
    step = np.linalg.norm(np.diff(p[order], axis=0), axis=1).mean()
    assert step < 0.25 * np.linalg.norm(p[1:] - p[:-1], axis=1).mean()
    assert facewise.morton_order(np.zeros((0, 3))).size == 0
    assert np.array_equal(facewise.morton_order(np.ones((4, 3))), np.arange(4))  # degenerate box


class _Poll:
    """A cancel callable that says "stop" from its ``k``-th call on (``k=None``: never)."""

    def __init__(self, k=None):
        self.k, self.calls = k, 0

    def __call__(self):
        self.calls += 1
        return self.k is not None and self.calls >= self.k


@pytest.fixture
def tiny_blocks(monkeypatch):
    """Blocks small enough that a 4k-face mesh has dozens of them in every stage."""
    monkeypatch.setattr(estimators, "_JET_BLOCK", 128)
    monkeypatch.setattr(estimators, "JET_THREADS", 1)  # the polls in a fixed order (threads: see below)
    monkeypatch.setattr(optimize, "_ROW_BLOCK", 256)
    monkeypatch.setattr(facewise, "FACE_BLOCK", 256)
    monkeypatch.setattr(facewise, "PATCH_BLOCK", 128)
    monkeypatch.setattr(facewise, "PATCH_ONE_PIECE", 0)
    monkeypatch.setattr(linalg, "POLL_INTERVAL", 600.0)  # no polls by the clock: their count is the blocks'


def test_every_stage_of_analyze_polls_cancel_per_block(tiny_blocks):
    mesh = S.irregular_torus_mesh(2000)
    F, V = mesh.n_faces, mesh.n_vertices
    probe = _Poll()
    res = analyze(mesh, cancel=probe)
    assert res.converged and not res.cancelled
    n = probe.calls
    # at least one poll per block of the jet fit, the Jacobian rows, β, Eq. 13 and the patch means
    assert n >= -(-V // 128) + -(-F // 256) + -(-F // 256) + -(-F // 256) + -(-F // 128)
    same = analyze(mesh)  # the polls change nothing
    np.testing.assert_array_equal(same.H, res.H)
    np.testing.assert_array_equal(same.normals, res.normals)


def test_a_cancel_at_any_poll_stops_analyze_there(tiny_blocks):
    mesh = S.irregular_torus_mesh(2000)
    total = _Poll()
    analyze(mesh, cancel=total)
    n = total.calls
    for k in sorted({1, 2, 3, n // 5, n // 3, n // 2, 2 * n // 3, 4 * n // 5, n - 2, n - 1, n}):
        probe = _Poll(k)
        with pytest.raises(Cancelled):
            analyze(mesh, cancel=probe)
        assert probe.calls == k, (k, probe.calls)  # stopped at the first poll that said so


def test_optimiser_cancelled_in_its_set_up_returns_the_initial_normals(tiny_blocks):
    mesh = S.irregular_ellipsoid_mesh(1500)
    e0 = vertex_normals(mesh, "area")
    for k in (1, 2, 3):
        probe = _Poll(k)
        rep = optimize.optimize_normals(mesh.vertices, mesh.faces, e0, cancel=probe)
        assert rep.cancelled and rep.iterations == 0 and probe.calls == k
        np.testing.assert_array_equal(rep.normals, e0)
