"""Sample meshes of :mod:`congviz.core.surfaces`: the disk with holes is the asset it generates."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from congviz.core.io import load_mesh
from congviz.core.surfaces import disk_with_holes_mesh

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
