"""Analytic test surfaces with exact curvature: sample meshes and ground truth.

Every surface is an implicit ``F(x) = 0`` whose gradient points to the side the mesh normals
point to (outward on closed surfaces), so :meth:`Surface.curvature` returns H and K in the
paper's convention (docs/conventions.md: a sphere of radius R has ``H = −1/R``, ``K = 1/R²``):

    H = (gᵀ ∇²F g − |g|² tr ∇²F) / (2 |g|³),   K = −det([[∇²F, g], [gᵀ, 0]]) / |g|⁴.

The mesh builders produce faces wound counter-clockwise seen from the normal side: parameter
grids, random points (irregular triangulations), marching cubes of the closed surfaces
(:func:`marching_cubes_mesh`, scikit-image), and CAD-like shapes without a smooth truth (rounded
box, capped cylinder, unions of boxes, many small parts) of the kinds users open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, Delaunay

from congviz.core.io.repair import repair_mesh
from congviz.core.mesh import TriMesh, edges_of


@dataclass(frozen=True)
class Surface:
    """An implicit surface with value, gradient and Hessian (vectorised over ``N×3`` points)."""

    name: str
    kind: str
    params: tuple

    # -- implicit function ---------------------------------------------------------------
    def value_grad_hess(self, x: np.ndarray):
        x = np.asarray(x, dtype=np.float64)
        N = x.shape[0]
        H = np.zeros((N, 3, 3))
        if self.kind in ("sphere", "ellipsoid"):
            ax = np.asarray(self.params, dtype=float)
            inv = 1.0 / ax**2
            f = (x * x * inv).sum(axis=1) - 1.0
            g = 2.0 * x * inv
            H[:, [0, 1, 2], [0, 1, 2]] = 2.0 * inv
        elif self.kind == "torus":
            R, r = self.params
            rho = np.sqrt(x[:, 0] ** 2 + x[:, 1] ** 2)
            rho = np.maximum(rho, 1e-300)
            q = rho - R
            f = q * q + x[:, 2] ** 2 - r * r
            g = np.stack([2 * q * x[:, 0] / rho, 2 * q * x[:, 1] / rho, 2 * x[:, 2]], axis=1)
            # ∂²(q²)/∂xi∂xj = 2 ∂q/∂xi ∂q/∂xj + 2 q ∂²q/∂xi∂xj,  q = ρ − R
            dq = np.stack([x[:, 0] / rho, x[:, 1] / rho, np.zeros(N)], axis=1)
            d2q = np.zeros((N, 3, 3))
            d2q[:, 0, 0] = x[:, 1] ** 2 / rho**3
            d2q[:, 1, 1] = x[:, 0] ** 2 / rho**3
            d2q[:, 0, 1] = d2q[:, 1, 0] = -x[:, 0] * x[:, 1] / rho**3
            H = 2 * np.einsum("ni,nj->nij", dq, dq) + 2 * q[:, None, None] * d2q
            H[:, 2, 2] = 2.0
        elif self.kind == "cylinder":
            (r,) = self.params
            f = x[:, 0] ** 2 + x[:, 1] ** 2 - r * r
            g = np.stack([2 * x[:, 0], 2 * x[:, 1], np.zeros(N)], axis=1)
            H[:, 0, 0] = H[:, 1, 1] = 2.0
        elif self.kind == "saddle":
            (c,) = self.params  # z = c (x² − y²) / 2, normal towards +z
            f = x[:, 2] - 0.5 * c * (x[:, 0] ** 2 - x[:, 1] ** 2)
            g = np.stack([-c * x[:, 0], c * x[:, 1], np.ones(N)], axis=1)
            H[:, 0, 0] = -c
            H[:, 1, 1] = c
        elif self.kind == "blobby":
            # F = T − Σ exp(−|x − c_i|² / s²): a union of Gaussian blobs, F < 0 inside
            T, s = self.params[0], self.params[1]
            centers = np.asarray(self.params[2:], dtype=float).reshape(-1, 3)
            f = np.full(N, float(T))
            g = np.zeros((N, 3))
            for c in centers:  # a handful of blobs: the loop is over blobs, vectorised over points
                d = x - c
                w = np.exp(-np.einsum("ij,ij->i", d, d) / s**2)
                f -= w
                g += (2.0 / s**2) * w[:, None] * d
                H += w[:, None, None] * ((2.0 / s**2) * np.eye(3) - (4.0 / s**4) * np.einsum("ni,nj->nij", d, d))
        elif self.kind == "plane":
            f = x[:, 2].copy()
            g = np.tile([0.0, 0.0, 1.0], (N, 1))
        else:
            raise ValueError(self.kind)
        return f, g, H

    def project(self, x: np.ndarray, iterations: int = 8) -> np.ndarray:
        """Closest-point-like projection onto the surface (Newton steps along the gradient)."""
        y = np.array(x, dtype=np.float64)
        for _ in range(iterations):
            f, g, _ = self.value_grad_hess(y)
            y -= (f / np.maximum(np.einsum("ij,ij->i", g, g), 1e-300))[:, None] * g
        return y

    def normal(self, x: np.ndarray) -> np.ndarray:
        _, g, _ = self.value_grad_hess(x)
        return g / np.linalg.norm(g, axis=1, keepdims=True)

    def curvature(self, x: np.ndarray):
        """``(H, K)`` at points on the surface, in the paper's sign convention."""
        _, g, Hs = self.value_grad_hess(x)
        gn = np.linalg.norm(g, axis=1)
        gHg = np.einsum("ni,nij,nj->n", g, Hs, g)
        tr = np.trace(Hs, axis1=1, axis2=2)
        H = (gHg - gn**2 * tr) / (2.0 * gn**3)
        B = np.zeros((x.shape[0], 4, 4))
        B[:, :3, :3] = Hs
        B[:, :3, 3] = g
        B[:, 3, :3] = g
        K = -np.linalg.det(B) / gn**4
        return H, K

    def principal_curvatures(self, x: np.ndarray):
        """``(k1, k2)``, ``k1 ≥ k2``, with ``k1 + k2 = 2H`` and ``k1 k2 = K`` (paper's signs)."""
        H, K = self.curvature(x)
        d = np.sqrt(np.maximum(H * H - K, 0.0))
        return H + d, H - d

    def values(self, x: np.ndarray, chunk: int = 1 << 16) -> np.ndarray:
        """``F(x)`` alone, in chunks of points (for sampling a grid without the N×3×3 Hessians at once)."""
        x = np.asarray(x, dtype=np.float64).reshape(-1, 3)
        return np.concatenate([self.value_grad_hess(x[i:i + chunk])[0] for i in range(0, len(x), chunk)] or
                              [np.zeros(0)])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """An axis-aligned box ``(lo, hi)`` that contains the closed surface (sphere, ellipsoid, torus, blobby)."""
        if self.kind in ("sphere", "ellipsoid"):
            hi = np.asarray(self.params, dtype=float)
        elif self.kind == "torus":
            R, r = self.params
            hi = np.array([R + r, R + r, r], dtype=float)
        elif self.kind == "blobby":
            T, s = self.params[0], self.params[1]
            centers = np.asarray(self.params[2:], dtype=float).reshape(-1, 3)
            # outside radius √(ln(n/T)) s of every centre, Σ w < T: F > 0
            reach = s * np.sqrt(np.log(len(centers) / T))
            return centers.min(axis=0) - reach, centers.max(axis=0) + reach
        else:
            raise ValueError(f"{self.kind} is not a closed surface")
        return -hi, hi


def sphere(radius: float = 1.0) -> Surface:
    return Surface("sphere", "sphere", (radius, radius, radius))


def ellipsoid(a: float = 1.0, b: float = 0.75, c: float = 0.5) -> Surface:
    return Surface("ellipsoid", "ellipsoid", (a, b, c))


def torus(R: float = 1.0, r: float = 0.4) -> Surface:
    return Surface("torus", "torus", (R, r))


def blobby() -> Surface:
    """Four Gaussian blobs in a bent chain: a non-convex closed surface with K < 0 at its waists.

    ``F = T − Σ exp(−|x − c_i|² / s²)`` with ``s = 0.5``, ``T = 0.4``; the gradient does not vanish on
    ``F = 0`` (the waists stay open), and it points outward.
    """
    centers = ((-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.7, 0.7, 0.0), (0.7, 0.7, 1.0))
    return Surface("blobby", "blobby", (0.4, 0.5) + tuple(c for p in centers for c in p))


def cylinder(r: float = 1.0) -> Surface:
    return Surface("cylinder", "cylinder", (r,))


def saddle(c: float = 1.0) -> Surface:
    return Surface("saddle", "saddle", (c,))


# ---------------------------------------------------------------------------- mesh builders
def _icosahedron():
    t = (1.0 + 5**0.5) / 2.0
    v = np.array(
        [[-1, t, 0], [1, t, 0], [-1, -t, 0], [1, -t, 0], [0, -1, t], [0, 1, t],
         [0, -1, -t], [0, 1, -t], [t, 0, -1], [t, 0, 1], [-t, 0, -1], [-t, 0, 1]], dtype=float)
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    return v / np.linalg.norm(v, axis=1, keepdims=True), f


def _subdivide(v, f):
    """Loop-style 1→4 midpoint subdivision (vectorised)."""
    edges, inv = edges_of(f, v.shape[0])
    inv = inv.reshape(3, -1).T + v.shape[0]
    mid = 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])
    v2 = np.vstack([v, mid])
    a, b, c = f[:, 0], f[:, 1], f[:, 2]
    ab, bc, ca = inv[:, 0], inv[:, 1], inv[:, 2]
    f2 = np.concatenate([np.stack([a, ab, ca], 1), np.stack([b, bc, ab], 1),
                         np.stack([c, ca, bc], 1), np.stack([ab, bc, ca], 1)])
    return v2, f2


def icosphere_mesh(subdivisions: int = 4, radius: float = 1.0) -> TriMesh:
    """Geodesic sphere with ``20·4^s`` faces, outward winding."""
    v, f = _icosahedron()
    for _ in range(subdivisions):
        v, f = _subdivide(v, f)
        v /= np.linalg.norm(v, axis=1, keepdims=True)
    return TriMesh(v * radius, f, name=f"icosphere{subdivisions}")


def ellipsoid_mesh(subdivisions: int = 4, axes=(1.0, 0.75, 0.5)) -> TriMesh:
    """Icosphere scaled to an ellipsoid and re-projected onto it."""
    m = icosphere_mesh(subdivisions)
    surf = ellipsoid(*axes)
    v = surf.project(m.vertices * np.asarray(axes))
    return TriMesh(v, m.faces, name=f"ellipsoid{subdivisions}")


def grid_faces(nu: int, nv: int, wrap_u: bool, wrap_v: bool) -> np.ndarray:
    """Triangulated (u, v) grid with alternating diagonals; vertex index ``i*nv_pts + j``."""
    nv_pts = nv if wrap_v else nv + 1
    nu_cells, nv_cells = nu, nv
    i, j = np.meshgrid(np.arange(nu_cells), np.arange(nv_cells), indexing="ij")
    i, j = i.reshape(-1), j.reshape(-1)
    nu_pts = nu if wrap_u else nu + 1
    i1 = (i + 1) % nu_pts
    j1 = (j + 1) % nv_pts
    p00, p10, p01, p11 = i * nv_pts + j, i1 * nv_pts + j, i * nv_pts + j1, i1 * nv_pts + j1
    alt = ((i + j) % 2) == 0
    f1 = np.where(alt[:, None], np.stack([p00, p10, p11], 1), np.stack([p00, p10, p01], 1))
    f2 = np.where(alt[:, None], np.stack([p00, p11, p01], 1), np.stack([p10, p11, p01], 1))
    return np.concatenate([f1, f2]).astype(np.int64)


def torus_mesh(nu: int = 96, nv: int = 48, R: float = 1.0, r: float = 0.4) -> TriMesh:
    """Torus ``((R + r cos θ) cos φ, (R + r cos θ) sin φ, r sin θ)``, ``2·nu·nv`` faces, outward."""
    phi = np.arange(nu) * 2 * np.pi / nu
    th = np.arange(nv) * 2 * np.pi / nv
    P, T = np.meshgrid(phi, th, indexing="ij")
    v = np.stack([(R + r * np.cos(T)) * np.cos(P), (R + r * np.cos(T)) * np.sin(P), r * np.sin(T)], -1)
    f = grid_faces(nu, nv, True, True)
    return _orient_like(TriMesh(v.reshape(-1, 3), f, name=f"torus{nu}x{nv}"), torus(R, r))


def cylinder_mesh(nu: int = 64, nv: int = 32, r: float = 1.0, height: float = 2.0) -> TriMesh:
    """Open cylinder of radius r around the z axis, outward winding."""
    phi = np.arange(nu) * 2 * np.pi / nu
    z = np.linspace(-height / 2, height / 2, nv + 1)
    P, Z = np.meshgrid(phi, z, indexing="ij")
    v = np.stack([r * np.cos(P), r * np.sin(P), Z], -1).reshape(-1, 3)
    f = grid_faces(nu, nv, True, False)
    return _orient_like(TriMesh(v, f, name=f"cylinder{nu}x{nv}"), cylinder(r))


def saddle_mesh(n: int = 40, half_width: float = 1.0, c: float = 1.0) -> TriMesh:
    """Patch of ``z = c (x² − y²)/2`` over ``[−w, w]²``, normals towards +z."""
    x = np.linspace(-half_width, half_width, n + 1)
    X, Y = np.meshgrid(x, x, indexing="ij")
    v = np.stack([X, Y, 0.5 * c * (X**2 - Y**2)], -1).reshape(-1, 3)
    f = grid_faces(n, n, False, False)
    return _orient_like(TriMesh(v, f, name=f"saddle{n}"), saddle(c))


def _orient_like(mesh: TriMesh, surf: Surface) -> TriMesh:
    """Flip faces whose winding disagrees with the surface's normal side."""
    n = surf.normal(mesh.face_barycenters)
    flip = np.einsum("ij,ij->i", n, mesh.face_cross) < 0
    f = mesh.faces.copy()
    f[flip] = f[flip][:, ::-1]
    return TriMesh(mesh.vertices, f, name=mesh.name)


def marching_cubes_mesh(surf: Surface, resolution: int = 48, *, project: bool = True,
                        offset: float = 0.37) -> tuple[TriMesh, list[str]]:
    """Mesh a closed implicit surface with ``skimage.measure.marching_cubes``; outward winding.

    Parameters
    ----------
    surf : Surface
        A closed surface (:meth:`Surface.bounds`).
    resolution : int
        Grid cells along the longest side of the bounding box (the face count grows as its square).
    project : bool
        Move the vertices onto ``F = 0`` (:meth:`Surface.project`); marching cubes puts them on the
        grid edges by linear interpolation of ``F``, off the surface by ``O(h²)``.
    offset : float
        Shift of the grid against the box, in cells, so that the grid is not symmetric about the
        surface's centre (a level set of scanned or modelled data has no reason to be).

    Returns
    -------
    mesh : TriMesh
        Through :func:`congviz.core.io.repair.repair_mesh`, as the loader would treat the same mesh in
        a file: the zero-area triangles that marching cubes emits where the surface passes through a
        grid vertex are removed and the vertices they leave unused dropped.
    repairs : list of str
        The loader's announcements of those repairs.
    """
    from skimage.measure import marching_cubes  # here: scikit-image (~0.5 s) loads for marching cubes only

    lo, hi = surf.bounds()
    h = float(np.max(hi - lo)) / int(resolution)
    start = lo - (1.0 + offset) * h  # one cell of margin outside the box, so the level set is closed
    n = np.ceil((hi - start) / h).astype(int) + 2
    axes = [start[i] + h * np.arange(n[i]) for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = surf.values(X).reshape(tuple(n))
    v, f, _, _ = marching_cubes(values, level=0.0, spacing=(h, h, h))
    v = v + start
    if project:
        v = surf.project(v)
    c = v[f]
    cross = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    if np.einsum("ij,ij->", surf.normal(c.mean(axis=1)), cross) < 0:  # one consistent winding: flip it whole
        f = f[:, ::-1]
    name = f"mc-{surf.name}{int(resolution)}"
    mesh, repairs = repair_mesh(v, f, name=name)
    return mesh, repairs


def marching_cubes_resolution(surf: Surface, n_faces: int) -> int:
    """The grid resolution whose :func:`marching_cubes_mesh` has about ``n_faces`` faces (faces ∝ resolution²)."""
    probe = 24
    m, _ = marching_cubes_mesh(surf, probe, project=False)
    return max(4, int(round(probe * np.sqrt(n_faces / m.n_faces))))


def relative_rms_error(estimate: np.ndarray, truth: np.ndarray, mask=None) -> float:
    """RMS of ``estimate − truth`` over ``mask``, relative to ``max |truth|`` (docs/accuracy.md)."""
    if mask is not None:
        estimate, truth = estimate[mask], truth[mask]
    return float(np.sqrt(np.mean((estimate - truth) ** 2)) / np.max(np.abs(truth)))


# ------------------------------------------------------------------ irregular triangulations
def face_quality(mesh: TriMesh) -> np.ndarray:
    """Triangle quality ``4√3 · area / Σ edge²`` (1 for equilateral, → 0 for slivers)."""
    c = mesh.face_corners
    e2 = sum(np.einsum("ij,ij->i", c[:, (q + 1) % 3] - c[:, q], c[:, (q + 1) % 3] - c[:, q]) for q in range(3))
    return 4.0 * np.sqrt(3.0) * mesh.face_areas / np.maximum(e2, 1e-300)


def irregular_ellipsoid_mesh(n_points: int = 2500, axes=(1.0, 0.75, 0.5), seed: int = 0) -> TriMesh:
    """Random points on an ellipsoid, triangulated by their convex hull (``≈ 2 n_points`` faces).

    The points are uniform on the unit sphere, scaled to the axes and projected onto the
    ellipsoid, so triangle sizes vary with the stretch and a Poisson point set gives slivers
    (about 10 % of faces with :func:`face_quality` below 0.3). Outward winding.
    """
    rng = np.random.default_rng(seed)
    p = rng.standard_normal((int(n_points), 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    surf = ellipsoid(*axes)
    v = surf.project(p * np.asarray(axes))
    hull = ConvexHull(v)
    return _orient_like(TriMesh(v, hull.simplices, name=f"irregular-ellipsoid{len(hull.simplices)}"), surf)


def irregular_torus_mesh(n_points: int = 3000, R: float = 1.0, r: float = 0.4, seed: int = 0) -> TriMesh:
    """Random points on a torus, triangulated by a periodic Delaunay triangulation in ``(u, v)``.

    ``u`` (around the axis) and ``v`` (around the tube) are uniform, the Delaunay triangulation is
    taken in ``(R u, r v)`` (the metric at the tube's centre line) over a 3×3 tiling of the
    periodic domain, and each periodic triangle is kept once (the copy whose barycenter lies in
    the central tile). ``2 n_points`` faces, outward winding, slivers as for a Poisson point set.
    """
    rng = np.random.default_rng(seed)
    n = int(n_points)
    uv = rng.random((n, 2)) * 2 * np.pi
    L = np.array([2 * np.pi * R, 2 * np.pi * r])
    xy = uv * np.array([R, r])
    tiles = np.array([(i, j) for i in (-1, 0, 1) for j in (-1, 0, 1)], dtype=float)
    pts = (xy[None, :, :] + tiles[:, None, :] * L).reshape(-1, 2)
    tri = Delaunay(pts).simplices
    bc = pts[tri].mean(axis=1)
    keep = np.all((bc >= 0) & (bc < L), axis=1)
    f = tri[keep] % n
    u, v = uv[:, 0], uv[:, 1]
    verts = np.stack([(R + r * np.cos(v)) * np.cos(u), (R + r * np.cos(v)) * np.sin(u), r * np.sin(v)], axis=1)
    return _orient_like(TriMesh(verts, f, name=f"irregular-torus{len(f)}"), torus(R, r))


def disk_with_holes_mesh(n_boundary: int = 160, spacing: float = 0.035, seed: int = 7) -> TriMesh:
    """A curved disk ``z = 0.25 (x² − y²) + 0.15 x y`` of radius 1 with three circular holes.

    The open mesh with holes of the paper's Fig. 10 and Table 1 (``assets/disk_holes.obj`` is the
    default size); normals towards +z.
    """
    rng = np.random.default_rng(seed)
    holes = [((0.45, 0.1), 0.18), ((-0.35, 0.35), 0.15), ((-0.2, -0.45), 0.16)]
    pts = [np.stack([np.cos(t), np.sin(t)], 1) for t in [np.linspace(0, 2 * np.pi, n_boundary, endpoint=False)]]
    for (cx, cy), r in holes:
        k = max(24, int(2 * np.pi * r / spacing))
        t = np.linspace(0, 2 * np.pi, k, endpoint=False)
        pts.append(np.stack([cx + r * np.cos(t), cy + r * np.sin(t)], 1))
    # jittered grid inside, away from all boundaries
    g = np.arange(-1, 1 + spacing, spacing)
    X, Y = np.meshgrid(g, g, indexing="ij")
    inner = np.stack([X.ravel(), Y.ravel()], 1) + 0.25 * spacing * rng.standard_normal((X.size, 2))
    keep = np.linalg.norm(inner, axis=1) < 1 - 0.6 * spacing
    for (cx, cy), r in holes:
        keep &= np.linalg.norm(inner - [cx, cy], axis=1) > r + 0.6 * spacing
    pts.append(inner[keep])
    P = np.concatenate(pts)
    tri = Delaunay(P).simplices
    c = P[tri].mean(axis=1)
    ok = np.linalg.norm(c, axis=1) < 1.0
    for (cx, cy), r in holes:
        ok &= np.linalg.norm(c - [cx, cy], axis=1) > r
    tri = tri[ok]
    # counter-clockwise in the plane -> normals towards +z
    u, v = P[tri[:, 1]] - P[tri[:, 0]], P[tri[:, 2]] - P[tri[:, 0]]
    d = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    tri[d < 0] = tri[d < 0][:, ::-1]
    used = np.unique(tri)
    remap = -np.ones(len(P), dtype=np.int64)
    remap[used] = np.arange(len(used))
    P = P[used]
    z = 0.25 * (P[:, 0] ** 2 - P[:, 1] ** 2) + 0.15 * P[:, 0] * P[:, 1]
    return TriMesh(np.column_stack([P, z]), remap[tri], name="disk_holes")
# ------------------------------------------------------------- CAD-like shapes (no smooth truth)
#: An L-bracket with a step and a post, as unit cells of :func:`voxel_union`: flat faces and convex
#: and concave 90° creases.
BRACKET_CELLS = ((0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0), (0, 0, 1), (0, 0, 2), (3, 0, 1), (0, 1, 0), (1, 1, 0))


def _grid_cube(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The surface of ``[−1, 1]³`` as an ``n × n`` grid per side, two triangles per cell, outward, shared vertices."""
    t = np.linspace(-1.0, 1.0, n + 1)
    A, B = np.meshgrid(t, t, indexing="ij")
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            p = np.zeros((n + 1, n + 1, 3))
            u, w = (axis + 1) % 3, (axis + 2) % 3
            p[..., axis], p[..., u], p[..., w] = sign, A, B
            idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1) + sum(len(x) for x in verts)
            a, b, c, d = idx[:-1, :-1], idx[1:, :-1], idx[1:, 1:], idx[:-1, 1:]
            q = np.stack([a, b, c, a, c, d], -1).reshape(-1, 3)
            faces.append(q if sign > 0 else q[:, ::-1])
            verts.append(p.reshape(-1, 3))
    v, f = np.concatenate(verts), np.concatenate(faces)
    key = np.round(v * n).astype(np.int64)  # the sides share their border vertices: merge them
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    return v[first], inv.reshape(-1)[f]


def rounded_box(half=(1.0, 0.7, 0.5), radius: float = 0.2, n: int = 12) -> TriMesh:
    """A box with rounded edges and corners (the box ``half − radius`` swept by a ball), coarse grid."""
    v, f = _grid_cube(n)
    inner = np.asarray(half) - radius
    x = v * np.asarray(half)
    c = np.clip(x, -inner, inner)
    d = x - c
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    d = np.where(norm > 0, d / np.maximum(norm, 1e-300), 0.0)
    return TriMesh(c + radius * d, f, name="cad-rounded-box")


def capped_cylinder(sections: int = 24, radius: float = 0.5, height: float = 1.6) -> TriMesh:
    """trimesh's cylinder: fan-triangulated caps, one strip of long thin triangles, 90° creases."""
    import trimesh  # here: trimesh (~0.3 s) loads for its primitives only

    m = trimesh.creation.cylinder(radius=radius, height=height, sections=sections)
    return TriMesh(m.vertices, m.faces, name="cad-capped-cylinder")


def voxel_union(cells, n: int = 2) -> TriMesh:
    """The boundary of a union of unit cubes (a set of integer cells), each cube side an ``n × n`` grid."""
    cells = {tuple(c) for c in cells}
    v0, f0 = _grid_cube(n)
    verts, faces = [], []
    for c in cells:
        for axis in range(3):
            for sign in (-1, 1):
                nb = list(c)
                nb[axis] += sign
                if tuple(nb) in cells:
                    continue
                keep = np.all(np.isclose(v0[f0][:, :, axis], sign), axis=1)
                verts.append(0.5 * v0 + np.asarray(c, float) + 0.5)
                faces.append(f0[keep] + sum(len(x) for x in verts[:-1]))
    v, f = np.concatenate(verts), np.concatenate(faces)
    key = np.round(v * 2 * n).astype(np.int64)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    f = inv.reshape(-1)[f]
    used, f = np.unique(f, return_inverse=True)  # the grid vertices of hidden sides are unused
    return TriMesh(v[first][used], f.reshape(-1, 3), name="cad-voxel-union")


def box_cylinder_level_set(resolution: int = 40) -> TriMesh:
    """Marching cubes of ``min(box, cylinder)`` distances: a union with sharp creases, vertices where the grid cuts."""
    from skimage.measure import marching_cubes  # here: scikit-image (~0.5 s) loads for marching cubes only

    h = 2.4 / resolution
    axes = [np.arange(-1.2 - 0.37 * h, 1.2 + h, h)] * 3
    X = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    q = np.abs(X) - np.array([0.9, 0.5, 0.3])
    box = np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(axis=-1), 0)
    rho = np.hypot(X[..., 0] - 0.4, X[..., 2])
    cyl = np.maximum(rho - 0.45, np.abs(X[..., 1]) - 0.9)
    v, f, _, _ = marching_cubes(np.minimum(box, cyl), 0.0, spacing=(h, h, h))
    v += axes[0][0]
    mesh, _ = repair_mesh(v, f[:, ::-1] if _inward(v, f) else f, name="cad-box-cylinder-mc")
    return mesh


def _inward(v, f) -> bool:
    """Negative signed volume: the winding of a closed mesh points inward."""
    c = v[f]
    return float(np.einsum("ij,ij->", c[:, 0], np.cross(c[:, 1], c[:, 2]))) < 0


def small_parts(count: int = 15) -> TriMesh:
    """``count`` small separate parts (icospheres, cylinders, capsules) in a row: ~60 faces each."""
    import trimesh  # here: trimesh (~0.3 s) loads for its primitives only

    parts = []
    for k in range(count):
        kind = k % 3
        if kind == 0:
            m = trimesh.creation.icosphere(subdivisions=1, radius=0.3)
        elif kind == 1:
            m = trimesh.creation.cylinder(radius=0.25, height=0.6, sections=10)
        else:
            m = trimesh.creation.capsule(height=0.4, radius=0.2, count=[6, 6])
        parts.append((m.vertices + [k % 5, k // 5, 0.0], m.faces))
    offs = np.cumsum([0] + [len(v) for v, _ in parts[:-1]])
    v = np.concatenate([p[0] for p in parts])
    f = np.concatenate([p[1] + o for p, o in zip(parts, offs, strict=True)])
    return TriMesh(v, f, name="cad-small-parts")
