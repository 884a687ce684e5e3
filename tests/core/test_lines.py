"""Line tracing (congviz.core.lines): principal, asymptotic and torsal lines on analytic meshes.

The meshes and the exact normals are built here; the per-face fields come either from analytic
directions projected onto the faces or from :func:`congviz.core.curvature.face_curvatures`
(version 2) with the exact unit normals at the vertices. Measured numbers are printed (``-s``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Delaunay, cKDTree

from congviz.core import lines as L
from congviz.core.curvature import face_curvatures
from congviz.core.mesh import TriMesh
from congviz.core.surfaces import icosphere_mesh, torus_mesh
from congviz.core.surfaces import torus as torus_surface

R_T, r_T = 1.0, 0.4


# ----------------------------------------------------------------------------- meshes
def torus(nu: int, nv: int, R: float = R_T, r: float = r_T):
    """Regular (u, v) grid torus (:func:`congviz.core.surfaces.torus_mesh`) and its exact unit normals."""
    mesh = torus_mesh(nu, nv, R, r)
    return mesh, torus_surface(R, r).normal(mesh.vertices)


def torus_dirs(p, R: float = R_T):
    """Unit tangents of the parallel (u) and the meridian (v) through the points ``p``."""
    u = np.arctan2(p[:, 1], p[:, 0])
    v = np.arctan2(p[:, 2], np.hypot(p[:, 0], p[:, 1]) - R)
    tu = np.stack([-np.sin(u), np.cos(u), 0 * u], 1)
    tv = np.stack([-np.sin(v) * np.cos(u), -np.sin(v) * np.sin(u), np.cos(v)], 1)
    return tu, tv


def saddle(n: int = 30, jitter: float = 0.3, seed: int = 1):
    """``z = x y`` over a jittered Delaunay triangulation of ``[-1, 1]²`` (edges not along the rulings)."""
    rng = np.random.default_rng(seed)
    g = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(g, g, indexing="ij")
    h = g[1] - g[0]
    inner = (np.abs(X) < 1) & (np.abs(Y) < 1)
    X = X + inner * rng.uniform(-jitter, jitter, X.shape) * h
    Y = Y + inner * rng.uniform(-jitter, jitter, Y.shape) * h
    xy = np.stack([X.ravel(), Y.ravel()], 1)
    tri = Delaunay(xy).simplices
    p = xy[tri]
    cr = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    tri[cr < 0] = tri[cr < 0][:, [0, 2, 1]]
    x, y = xy[:, 0], xy[:, 1]
    nn = np.stack([-y, -x, np.ones_like(x)], 1)
    return TriMesh(np.stack([x, y, x * y], 1), tri), nn / np.linalg.norm(nn, axis=1, keepdims=True)


def icosphere(sub: int = 3, R: float = 1.0):
    """Geodesic sphere (:func:`congviz.core.surfaces.icosphere_mesh`) and its exact unit normals."""
    mesh = icosphere_mesh(sub, radius=R)
    return mesh, mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)


def project_field(mesh: TriMesh, d, kind="analytic"):
    n = mesh.face_normals
    d = d - np.einsum("ij,ij->i", d, n)[:, None] * n
    return L.LineField.from_directions(d, kind=kind)


# ----------------------------------------------------------------------------- measures
def segment_deviation_deg(pl: L.Polylines, ref_fn, mesh: TriMesh | None = None) -> tuple[float, float]:
    """Length-weighted mean and max sign-free angle between segments and ``ref_fn(midpoints)``.

    With ``mesh`` the reference direction is first projected onto the plane of the face the segment
    runs in (the tracer's best possible answer; without it the tilt of the face plane against the
    tangent plane, O(h), is counted too).
    """
    seg = pl.segments()
    d = pl.points[seg[:, 1]] - pl.points[seg[:, 0]]
    ln = np.linalg.norm(d, axis=1)
    ok = ln > 1e-9
    # the segment that closes a loop (last point -> seed) absorbs the drift of one lap: skip it
    closing = np.zeros(pl.n_points, bool)
    closing[pl.offsets[1:] - 1] = pl.stop_end == "loop"
    ok &= ~closing[seg[:, 1]]
    d, ln, seg = d[ok], ln[ok], seg[ok]
    ref = ref_fn(0.5 * (pl.points[seg[:, 0]] + pl.points[seg[:, 1]]))
    if mesh is not None:
        n = mesh.face_normals[pl.faces[seg[:, 1]]]
        ref = ref - np.einsum("ij,ij->i", ref, n)[:, None] * n
        ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    ang = np.degrees(np.arccos(np.clip(np.abs(np.einsum("ij,ij->i", d, ref)) / ln, 0, 1)))
    return float((ang * ln).sum() / ln.sum()), float(ang.max())


def straightness(P):
    """Max distance of the points from their best-fit line, over the line's extent, and its direction."""
    ctr = P.mean(0)
    _, _, vt = np.linalg.svd(P - ctr)
    d = vt[0]
    x = (P - ctr) @ d
    r = (P - ctr) - np.outer(x, d)
    return float(np.linalg.norm(r, axis=1).max()), float(np.ptp(x)), d


def check_on_faces(mesh: TriMesh, pl: L.Polylines, tol=1e-9):
    """Every point lies on its face, and every segment lies in one face (the face of its end point)."""
    assert np.all(pl.bary >= -tol) and np.allclose(pl.bary.sum(1), 1.0)
    pts = np.einsum("nk,nkj->nj", pl.bary, mesh.face_corners[pl.faces])
    assert np.allclose(pts, pl.points, atol=1e-12)
    dist = np.abs(np.einsum("ij,ij->i", pl.points - mesh.face_corners[pl.faces, 0], mesh.face_normals[pl.faces]))
    assert dist.max() < 1e-12
    seg = pl.segments()
    b0 = L.barycentric(mesh, pl.faces[seg[:, 1]], pl.points[seg[:, 0]])
    assert b0.min() > -1e-7, "a segment leaves the face it runs in"


# ----------------------------------------------------------------------------- torus
@pytest.fixture(scope="module")
def torus_mid():
    return torus(120, 48)


@pytest.mark.parametrize("which", ["max", "min"])
def test_torus_principal_lines_analytic_field(torus_mid, which):
    mesh, _ = torus_mid
    tu, tv = torus_dirs(mesh.face_barycenters)
    # paper signs (outward normals): k(meridian) = -1/r < k(parallel), so dir1 = parallels
    fld = project_field(mesh, tu if which == "max" else tv)
    pl = L.trace_even(mesh, fld, 0.2)
    ref = (lambda p: torus_dirs(p)[0]) if which == "max" else (lambda p: torus_dirs(p)[1])
    mean3, _ = segment_deviation_deg(pl, ref)
    mean, mx = segment_deviation_deg(pl, ref, mesh)
    print(f"\ntorus 120x48 analytic {which}: {pl.n_lines} lines, mean deviation {mean:.3f} deg in the face "
          f"planes ({mean3:.3f} deg in 3D, with the face tilt), max {mx:.3f} deg")
    assert pl.n_lines >= 5
    assert mean < 0.4 and mx < 3.0 and mean3 < 2.0
    assert set(pl.stop_counts()) <= {"loop", "separation"}
    check_on_faces(mesh, pl)
    loops = (pl.stop_start == "loop") & (pl.stop_end == "loop")
    assert loops.sum() >= 0.5 * pl.n_lines
    # closed loops have the analytic length: 2 pi r (meridian) or 2 pi (R + r cos v) (parallel)
    for i in np.flatnonzero(loops):
        P = pl.line(i)
        if which == "min":
            expect = 2 * np.pi * r_T
        else:
            expect = 2 * np.pi * np.hypot(P[:, 0], P[:, 1]).mean()
        assert abs(pl.lengths()[i] - expect) / expect < 0.01


def test_torus_principal_lines_face_curvatures_converge():
    devs = {}
    for nu, nv in [(60, 24), (120, 48)]:
        mesh, n = torus(nu, nv)
        curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
        for which, k in (("max", 0), ("min", 1)):
            pl = L.trace_even(mesh, L.principal_field(curv, which), 0.25)
            mean3, _ = segment_deviation_deg(pl, lambda p, k=k: torus_dirs(p)[k])
            mean, mx = segment_deviation_deg(pl, lambda p, k=k: torus_dirs(p)[k], mesh)
            devs[(nu, which)] = mean
            print(f"\ntorus {nu}x{nv} face_curvatures v2 {which}: {pl.n_lines} lines, mean deviation "
                  f"{mean:.3f} deg in the face planes ({mean3:.3f} in 3D), max {mx:.3f} deg, stops {pl.stop_counts()}")
            check_on_faces(mesh, pl)
            assert mx < 6.0
    assert devs[(120, "max")] < 0.6 and devs[(120, "min")] < 1.2
    # the field error is O(h): the deviation halves with the mesh size
    assert devs[(120, "max")] < 0.7 * devs[(60, "max")]
    assert devs[(120, "min")] < 0.7 * devs[(60, "min")]


def test_torus_vertex_method(torus_mid):
    mesh, n = torus_mid
    curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
    for which, k in (("max", 0), ("min", 1)):
        pl = L.trace_even(mesh, L.principal_field(curv, which), 0.25, method="vertex")
        mean, mx = segment_deviation_deg(pl, lambda p, k=k: torus_dirs(p)[k], mesh)
        print(f"\ntorus 120x48 vertex method {which}: {pl.n_lines} lines, {pl.n_points} points, "
              f"mean deviation {mean:.3f} deg in the face planes, max {mx:.3f}")
        assert mean < 1.2
        check_on_faces(mesh, pl)


def test_separation_keeps_lines_apart(torus_mid):
    mesh, _ = torus_mid
    _, tv = torus_dirs(mesh.face_barycenters)
    sep = 0.1
    pl = L.trace_even(mesh, project_field(mesh, tv), 2 * sep)
    li = pl.line_index
    pairs = cKDTree(pl.points).query_pairs(0.99 * sep, output_type="ndarray")
    pairs = pairs[li[pairs[:, 0]] != li[pairs[:, 1]]]
    last = np.zeros(pl.n_points, bool)
    last[pl.offsets[1:] - 1] = pl.stop_end == "separation"
    last[pl.offsets[:-1]] |= pl.stop_start == "separation"
    assert np.all(last[pairs[:, 0]] | last[pairs[:, 1]])
    # and the surface is covered: every barycenter is within 2 spacings of a line
    dist, _ = cKDTree(pl.points).query(mesh.face_barycenters)
    assert dist.max() < 2 * (2 * sep)


# ----------------------------------------------------------------------------- saddle
@pytest.fixture(scope="module")
def saddle_mesh():
    return saddle(30)


def _ruling_fields(mesh):
    p = mesh.face_barycenters
    one, zero = np.ones(len(p)), np.zeros(len(p))
    return (project_field(mesh, np.stack([zero, one, p[:, 0]], 1)),  # x = const
            project_field(mesh, np.stack([one, zero, p[:, 1]], 1)))  # y = const


@pytest.mark.parametrize("source", ["analytic", "face_curvatures"])
def test_saddle_asymptotic_lines_are_rulings(saddle_mesh, source):
    mesh, n = saddle_mesh
    if source == "analytic":
        fields = _ruling_fields(mesh)
    else:
        curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
        assert np.all(curv.K < 0)
        fields = L.asymptotic_fields(curv)
    axes = []
    worst_rel, worst_abs, worst_axis = 0.0, 0.0, 0.0
    for fld in fields:
        pl = L.trace_even(mesh, fld, 0.25)
        assert pl.n_lines >= 5
        check_on_faces(mesh, pl)
        fam_axes = []
        for i in range(pl.n_lines):
            P = pl.line(i)
            if len(P) < 4:
                continue
            dev, ext, d = straightness(P)
            worst_abs, worst_rel = max(worst_abs, dev), max(worst_rel, dev / ext)
            fam_axes.append(np.abs(d[:2]) / np.linalg.norm(d[:2]))
        fam_axes = np.array(fam_axes)
        axes.append(int(np.argmax(fam_axes.mean(0))))
        # every line of the family is parallel to the same coordinate axis: x = const or y = const
        off_axis = fam_axes.max(0).min()
        worst_axis = max(worst_axis, off_axis)
        assert off_axis < 1e-2
        # lines run from boundary to boundary
        assert set(pl.stop_counts()) <= {"boundary", "separation"}
    print(f"\nsaddle z=xy ({source}): max deviation from the best-fit line {worst_abs:.2e} "
          f"(relative to line extent {worst_rel:.2e}); "
          f"max sine of the angle to the coordinate axis {worst_axis:.2e}")
    assert worst_rel < 5e-3
    assert sorted(axes) == [0, 1]  # one family along x, the other along y


def test_lines_never_cross_the_boundary(saddle_mesh):
    mesh, _ = saddle_mesh
    fld, _ = _ruling_fields(mesh)
    pl = L.trace_lines(mesh, fld, L.even_seeds(mesh, 0.3))
    check_on_faces(mesh, pl)
    assert np.all(np.abs(pl.points[:, :2]) <= 1 + 1e-12)
    # a line ending at the boundary ends on a boundary edge of its last face
    ends = pl.offsets[1:] - 1
    b = pl.stop_end == "boundary"
    adj = mesh.face_adjacency[pl.faces[ends[b]]]
    zero = pl.bary[ends[b]] < 1e-12
    on_boundary_edge = np.zeros(b.sum(), bool)
    for c in range(3):  # edge c (corner c -> c+1) is where the bary of corner c+2 vanishes
        on_boundary_edge |= zero[:, (c + 2) % 3] & (adj[:, c] < 0)
    assert b.sum() > 0 and on_boundary_edge.all()


# ----------------------------------------------------------------------------- sphere
def test_sphere_all_umbilic_stops():
    mesh, n = icosphere(3)
    curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
    fld = L.principal_field(curv, "max")
    assert np.all(fld.stop == L.UMBILIC)
    pl = L.trace_lines(mesh, fld, L.even_seeds(mesh, 0.3))
    assert pl.n_lines > 10
    assert np.all(pl.counts == 1)  # just the seed: no noise
    assert set(pl.stop_counts()) == {"umbilic"}
    even = L.trace_even(mesh, fld, 0.3)
    assert even.n_lines == 0 and even.info["skipped_seeds"]["umbilic"] > 0


def test_stop_on_entering_umbilic_and_singularity():
    # a planar grid: field along x on the left half, along y on the right (a 90° jump at x = 0)
    mesh, _ = saddle(20, jitter=0.2, seed=3)
    flat = TriMesh(mesh.vertices * [1, 1, 0], mesh.faces)
    bc = flat.face_barycenters
    d = np.where((bc[:, 0] < 0)[:, None], [1.0, 0, 0], [0, 1.0, 0])
    fld = L.LineField.from_directions(d)
    pl = L.trace_lines(flat, fld, L.seeds_from(flat, [int(np.argmin(np.linalg.norm(bc - [-0.5, 0.1, 0], axis=1)))]))
    assert set(pl.stop_reasons[0]) == {"singularity", "boundary"}
    # the same with the right half umbilic instead
    fld2 = fld.with_stop(bc[:, 0] >= 0, "umbilic")
    pl2 = L.trace_lines(flat, fld2, L.seeds_from(flat, [int(np.argmin(np.linalg.norm(bc - [-0.5, 0.1, 0], axis=1)))]))
    assert set(pl2.stop_reasons[0]) == {"umbilic", "boundary"}


def test_length_cap_and_pick_seed(torus_mid):
    mesh, _ = torus_mid
    tu, _ = torus_dirs(mesh.face_barycenters)
    fld = project_field(mesh, tu)
    seed = L.seed_from_point(mesh, 10, mesh.face_barycenters[10] + [0.001, 0.0, 0.05])
    assert len(seed) == 1 and seed.faces[0] == 10
    pl = L.trace_lines(mesh, fld, seed, max_length=1.0)
    assert pl.n_lines == 1 and tuple(pl.stop_reasons[0]) == ("length", "length")
    assert 2.0 <= pl.lengths()[0] < 2.2


# ----------------------------------------------------------------------------- torsal lines
@pytest.mark.parametrize("perturb", [0.0, 0.05])
def test_torsal_lines_and_strips(torus_mid, perturb):
    mesh, n = torus_mid
    e = n + perturb * np.sin(3 * mesh.vertices[:, [1, 2, 0]])
    t1, t2 = L.torsal_fields(mesh, e)
    if perturb == 0:  # normal congruence: torsal directions = principal directions
        curv = face_curvatures(mesh.vertices, mesh.faces, e, version=2)
        assert np.abs(np.einsum("ij,ij->i", t1.directions, curv.dir1)).min() > 1 - 1e-9
    T = L.trace_torsal(mesh, e, spacing=0.4)
    A, B = T.on_a, T.on_b
    assert A.n_lines > 5 and B.n_lines == A.n_lines and np.array_equal(A.offsets, B.offsets)
    check_on_faces(mesh, A)
    # B points are the barycentric images on B = A + e
    eb = np.einsum("nk,nkj->nj", A.bary, e[mesh.faces[A.faces]])
    assert np.allclose(B.points, A.points + eb)
    nseg = len(A.segments())
    assert T.strip_faces.shape == (2 * nseg, 3) and T.strip_vertices.shape == (2 * A.n_points, 3)
    assert T.strip_faces.max() < len(T.strip_vertices)
    flat = T.flatness()
    print(f"\ntorsal strips (perturbation {perturb}): {A.n_lines} lines, {len(T.strip_faces)} triangles, "
          f"flatness mean {flat.mean():.2e} max {flat.max():.2e}")
    assert flat.mean() < (1e-9 if perturb == 0 else 2e-2)


# ----------------------------------------------------------------------------- files & scene
def test_npz_roundtrip_and_pyvista(tmp_path, saddle_mesh):
    mesh, n = saddle_mesh
    curv = face_curvatures(mesh.vertices, mesh.faces, n, version=2)
    a1, a2 = L.asymptotic_fields(curv)
    pl = L.Polylines.concatenate([L.trace_even(mesh, a1, 0.3), L.trace_even(mesh, a2, 0.3)])
    path = pl.to_npz(tmp_path / "lines.npz")
    back = L.Polylines.from_npz(path)
    for k in ("points", "faces", "bary", "offsets", "seed"):
        assert np.array_equal(getattr(back, k), getattr(pl, k))
    assert list(back.kind) == list(pl.kind) and list(back.stop_end) == list(pl.stop_end)
    assert set(back.kind) == {"asymptotic-1", "asymptotic-2"}
    pytest.importorskip("pyvista")
    from congviz.scene.lines import polylines_to_pyvista, save_vtp

    poly = polylines_to_pyvista(pl)
    assert poly.n_cells == int((pl.counts >= 2).sum()) and poly.n_points == pl.nonempty().n_points
    assert set(poly.cell_data["kind"]) == {"asymptotic-1", "asymptotic-2"}
    out = save_vtp(pl, tmp_path / "lines.vtp")
    assert out.exists() and out.stat().st_size > 0


def test_torsal_stops_follow_the_one_classification_rule(torus_mid):
    """lines.torsal_fields classifies faces with focal.torsal_directions / quadratic_kind (one rule)."""
    from congviz.core import focal as fc

    mesh, n = torus_mid
    rng = np.random.default_rng(4)
    e = n + 0.6 * rng.normal(size=n.shape)  # far from normal: every kind of line occurs
    t1, _ = L.torsal_fields(mesh, e, umbilic_tol=0.05)
    third = np.full(mesh.n_faces, 1 / 3)
    td = fc.torsal_directions(mesh.face_corners, e[mesh.faces], third, third, double_tol=0.05**2)
    expect = np.select([td.kind == fc.HYPERBOLIC, td.kind == fc.ELLIPTIC], [L.Stop.OK, L.Stop.NO_TORSAL],
                       L.Stop.UMBILIC)
    np.testing.assert_array_equal(t1.stop, expect)
    assert {int(L.Stop.OK), int(L.Stop.NO_TORSAL), int(L.Stop.UMBILIC)} <= set(np.unique(t1.stop).tolist())
    # the classification is the sign of the discriminant of Eq. 3 (∝ −det M of Eq. 1)
    c2, c1, c0 = fc.focal_coefficients(mesh.face_corners, e[mesh.faces], third, third)
    D = c1 * c1 - 4 * c2 * c0
    far = np.abs(D) > 0.01 * (c1 * c1 + 4 * np.abs(c2 * c0))
    assert np.all((t1.stop[far] == L.Stop.NO_TORSAL) == (D[far] < 0))
    # where defined, both directions solve Eq. 1: (u_t, v_t) M (u_t, v_t)ᵀ = 0
    M = fc.torsal_matrix(mesh.face_corners, e[mesh.faces], third, third)
    ok = t1.stop == L.Stop.OK
    uv = td.uv[ok]
    q = np.einsum("fki,fij,fkj->fk", uv, M[ok], uv) / np.abs(M[ok]).max(axis=(1, 2))[:, None]
    assert np.abs(q).max() < 1e-9
    assert L.STOP_REASONS[L.Stop.NO_TORSAL] == "no-torsal" and "PARABOLIC" not in vars(L)
