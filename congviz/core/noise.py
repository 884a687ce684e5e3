"""Gaussian noise on vertices and normals, for robustness experiments (Fig. 11) and tests.

- Vertices: every coordinate gets independent Gaussian noise of standard deviation
  ``vertex_sigma · h`` with ``h`` the mesh's average edge length (so the 3D displacement has RMS
  ``sqrt(3) · vertex_sigma · h``).
- Normals: every unit normal ``n`` is rotated along a random tangent direction: with ``t`` a
  Gaussian vector in the tangent plane of ``n`` whose two components have standard deviation
  ``normal_sigma`` (radians), the noisy normal is ``cos|t| n + sin|t| t/|t|`` (the exponential
  map), i.e. a rotation by the angle ``|t|`` (RMS angle ``sqrt(2) · normal_sigma``).

The clean normals are the file's normals when the mesh has them, else area-weighted vertex
normals of the clean mesh; the noisy normals do *not* follow the noisy vertices (both are
perturbed independently, as in Fig. 11b).
"""

from __future__ import annotations

import numpy as np

from congviz.core.mesh import TriMesh
from congviz.core.normals import vertex_normals
from congviz.core.optimize import tangent_bases


def rotate_normals(normals, sigma: float, rng) -> np.ndarray:
    """Rotate each unit normal by a random tangent vector of per-component std ``sigma`` (radians)."""
    n = np.asarray(normals, dtype=np.float64)
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    if sigma == 0 or n.shape[0] == 0:
        return n.copy()
    T = tangent_bases(n)
    c = rng.normal(scale=float(sigma), size=(n.shape[0], 2))
    t = np.einsum("vk,vkd->vd", c, T)
    ang = np.linalg.norm(t, axis=1, keepdims=True)
    direction = t / np.maximum(ang, 1e-300)
    return np.cos(ang) * n + np.sin(ang) * direction


def add_noise(mesh: TriMesh, vertex_sigma: float = 0.0, normal_sigma: float = 0.0, seed=None,
              normals=None) -> tuple[TriMesh, np.ndarray]:
    """Return ``(noisy mesh, noisy unit normals)``; see the module docstring for the model.

    ``vertex_sigma`` is in units of the average edge length, ``normal_sigma`` in radians; ``seed``
    (int or ``numpy.random.Generator``) makes it reproducible. ``normals`` overrides the clean
    normals. The returned mesh carries the noisy normals as ``vertex_normals_file``.
    """
    vertex_sigma = float(vertex_sigma)
    normal_sigma = float(normal_sigma)
    if not (np.isfinite(vertex_sigma) and vertex_sigma >= 0):
        raise ValueError(f"vertex sigma must be a finite number >= 0, got {vertex_sigma!r}")
    if not (np.isfinite(normal_sigma) and normal_sigma >= 0):
        raise ValueError(f"normal sigma must be a finite number >= 0, got {normal_sigma!r}")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if normals is None:
        if mesh.vertex_normals_file is not None:
            normals = mesh.vertex_normals_file
        else:
            normals = vertex_normals(mesh, "area")
    normals = np.asarray(normals, dtype=np.float64)
    if normals.shape != mesh.vertices.shape:
        raise ValueError("normals must have the shape of the vertices")
    h = mesh.mean_edge_length
    v = mesh.vertices + rng.normal(scale=vertex_sigma * h, size=mesh.vertices.shape)
    n = rotate_normals(normals, normal_sigma, rng)
    return TriMesh(v, mesh.faces, name=mesh.name, vertex_normals_file=n), n
