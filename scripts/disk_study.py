"""Why moving vertices hardly lower ``c`` on the disk with holes when the boundary normals are fixed.

    python scripts/disk_study.py

Mesh ``assets/disk_holes.obj`` at unit average edge length, normality version 2 (Eq. 7*), initial
normals the area-weighted vertex normals, ``c`` = Σ_f r_f² (docs/conventions.md). Faces are classed by their
number of boundary vertices (3 / 2 / 1 / 0); on a "3" face all three normals are fixed when the
boundary normals are fixed, so with fixed vertices its residual cannot change at all.

What it prints:

1. where ``c`` lives (sum and fraction per class) for the initial normals, the fixed-vertex
   optimisation (``optimize_normals``, default μ and μ = 0), the joint optimisation
   (``optimize_mesh_and_normals``, paper weights) with boundary normals fixed, and with
   ``free_boundary=True``;
2. the row norms of ``∂r_f/∂a`` (``normality.vertex_jacobian``) and of ``∂r_f/∂e`` restricted to the free
   normals, per class, with ``h κ`` ~ mean ``|e_j − e_i|`` over the face edges;
3. a sweep of the proximity weight with boundary normals fixed: ``c``, ``c`` on the "3" faces
   against the linearised model ``min |r0 + G δ|² + w |δ|²`` (``G`` = ``∂r/∂a`` of the "3" faces,
   ``r0`` their residuals; the 1-D version is ``c/c0 = (w / (g² + w))²``), the displacement
   (max / RMS in edge lengths), iterations and the final gradient ``|∇Φ|`` relative to the start;
   then convergence checks of the paper-weight run (its ``c`` history, a run to the gradient
   tolerance with tight linear solves, and the exact-Hessian engine);
4. the same with ``free_boundary=True`` (paper weights) and the deviation of the boundary normals
   from the estimated ones, in degrees.

Conclusion (measured on this asset; the numbers are what the script prints). The asset has **no**
face with three boundary vertices: every boundary face has two (one free normal, whose only useful
component is along the boundary edge). With boundary normals fixed the fixed-vertex problem lacks
exactly −(2χ − b) = 250 constraints' worth of freedom: the left null space of ``∂r/∂e_free`` has
dimension 250, and the fixed-vertex optimum (μ = 0) is entirely in it. The 246 two-boundary-vertex
faces (5 % of the faces) carry ~60 % of ``c`` (~35× the interior per-face residual). So the
hypothesis holds in its mechanism but not literally ("all normals fixed"): ``|∂r/∂a|`` ~ ``h κ``
~ 3e-2 at unit edge length on *every* face (boundary and interior alike); restricted to the deficit
subspace the vertex Jacobian has σ ~ 5e-3..7e-2, σ² ≪ w = 1/4, so the optimum keeps
``(w / (σ² + w))²`` ≈ 99 % of the residual, and the linearised model matches the runs (for
w ≥ 1e-2 within 1 % without fairing and orthogonality, within 15 % at w = 1e-3). The w = 1/4 run is a
converged minimum (|∇Φ| down 1e-6; a run to the gradient tolerance and the exact-Hessian engine
agree to 4e-5 relative). c ∝ w² only once w ≲ σ² (~1e-4 and below), with displacements ~ r0 / σ
(0.1 edge lengths max). ``free_boundary=True`` removes the residual without moving the vertices at
all (< 1e-4 edge lengths): fixed vertices with free boundary normals and μ = 0 reach even lower
``c``, so that drop is the boundary normals' freedom (they turn by < 1°), not vertex motion.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from congviz.core import moving as M  # noqa: E402
from congviz.core.io import load_mesh  # noqa: E402
from congviz.core.normality import jacobian_v2, residuals_v2, vertex_jacobian  # noqa: E402
from congviz.core.normals import vertex_normals  # noqa: E402
from congviz.core.optimize import DEFAULT_REGULARIZATION, optimize_normals, tangent_bases  # noqa: E402

PROXIMITIES = (0.25, 0.05, 0.01, 1e-3, 1e-4)
CLASSES = (3, 2, 1, 0)


def row_norms(J) -> np.ndarray:
    return np.sqrt(np.asarray(J.multiply(J).sum(axis=1)).reshape(-1))


def main() -> None:
    mesh, _ = load_mesh(ROOT / "assets" / "disk_holes.obj")
    unit = mesh.with_vertices(mesh.vertices / mesh.mean_edge_length)
    a0 = unit.vertices / unit.mean_edge_length  # exactly what the optimisers use
    faces = np.asarray(unit.faces)
    V = unit.n_vertices
    bnd = unit.boundary_vertex_mask
    nb = bnd[faces].sum(axis=1)
    e0 = vertex_normals(unit, "area")
    print(f"disk_holes.obj: V={V} F={unit.n_faces} boundary vertices {int(bnd.sum())}, "
          f"d.o.f. 2χ−b = {unit.degrees_of_freedom}, file edge length {mesh.mean_edge_length:.4g}")
    print("faces per class (boundary vertices 3/2/1/0): " + " / ".join(str(int((nb == k).sum())) for k in CLASSES))

    def rsq(a, e):
        r = residuals_v2(a, faces, e)
        return r * r

    def by_class(label, q):
        tot = q.sum()
        cells = "  ".join(f"{q[nb == k].sum():9.3e} ({100 * q[nb == k].sum() / tot:5.1f}%)" for k in CLASSES)
        print(f"  {label:<34} c={tot:9.3e}  {cells}")

    # ------------------------------------------------------------------ 1. where c lives
    print("\n1. c per face class: total, then 3 / 2 / 1 / 0 boundary vertices (sum and share)")
    by_class("initial normals", rsq(a0, e0))
    fx = optimize_normals(a0, faces, e0, version=2, boundary_mask=bnd)
    by_class(f"fixed vertices, μ={DEFAULT_REGULARIZATION:g}", rsq(a0, fx.normals))
    fx0 = optimize_normals(a0, faces, e0, version=2, boundary_mask=bnd, regularization=0.0, max_iterations=100)
    by_class("fixed vertices, μ=0", rsq(a0, fx0.normals))
    fxf = optimize_normals(a0, faces, e0, version=2, boundary_mask=bnd, free_boundary=True)
    by_class(f"fixed vertices, μ={DEFAULT_REGULARIZATION:g}, free boundary", rsq(a0, fxf.normals))
    fxf0 = optimize_normals(a0, faces, e0, version=2, boundary_mask=bnd, free_boundary=True, regularization=0.0,
                            max_iterations=100)
    by_class("fixed vertices, μ=0, free boundary", rsq(a0, fxf0.normals))

    def moving(**kw):
        t0 = time.perf_counter()
        rep = M.optimize_mesh_and_normals(unit, e0, version=2, **kw)
        rep.a = rep.vertices / rep.edge_length
        rep.wall = time.perf_counter() - t0
        return rep

    mv = moving()
    by_class("moving, boundary normals fixed", rsq(mv.a, mv.normals))
    mvf = moving(free_boundary=True)
    by_class("moving, free boundary", rsq(mvf.a, mvf.normals))

    # ------------------------------------------------------------------ 2. Jacobians
    print("\n2. row norms per class (unit edge length): |∂r/∂a| median / RMS, |∂r/∂e (free normals)| RMS,"
          " h·κ ≈ mean |e_j − e_i|")
    E = e0[faces]
    dE = np.linalg.norm(E - np.roll(E, 1, axis=1), axis=2).mean(axis=1)
    free_cols = np.repeat(~bnd, 3).astype(float)
    for label, e in (("initial normals", e0), ("after moving (bnd fixed)", mv.normals)):
        Ga = row_norms(vertex_jacobian(a0, faces, e, 2))
        Ge = row_norms(jacobian_v2(a0, faces, V) @ sp.diags(free_cols))
        print(f"  {label}:")
        for k in CLASSES:
            s = nb == k
            if not s.any():
                print(f"    {k} bnd: no faces")
                continue
            print(f"    {k} bnd: |∂r/∂a| {np.median(Ga[s]):.3e} / {np.sqrt(np.mean(Ga[s] ** 2)):.3e}   "
                  f"|∂r/∂e_free| {np.sqrt(np.mean(Ge[s] ** 2)):.3e}   h·κ {dE[s].mean():.3e}")

    # Exact linearisation at the fixed-vertex optimum (μ = 0): min |r + J_e T δt + G δa|² + w |δa|²,
    # δt the tangent moves of the free normals. Eliminating δt leaves the residual's component in the
    # left null space N of J_e T (dimension F − 2 V_free = −(2χ − b) when J_e T has full rank):
    # min |Nᵀr + NᵀG δa|² + w |δa|²  →  c(w) = Σ_k (w / (σ_k² + w))² β_k² + (rest), σ, β from the SVD of NᵀG.
    e_s = fx0.normals
    T = tangent_bases(e_s)
    fr = np.flatnonzero(~bnd)
    rows = (3 * fr[:, None, None] + np.arange(3)[None, None, :]).repeat(2, axis=1)
    cols = (2 * np.arange(fr.size)[:, None, None] + np.arange(2)[None, :, None]).repeat(3, axis=2)
    Bt = sp.csr_matrix((T[fr].reshape(-1), (rows.reshape(-1), cols.reshape(-1))), shape=(3 * V, 2 * fr.size))
    JeT = (jacobian_v2(a0, faces, V) @ Bt).tocsr()
    t0 = time.perf_counter()
    lam, vecs = spla.eigsh((JeT @ JeT.T).tocsc(), k=-unit.degrees_of_freedom + 40, sigma=-1e-6, which="LM")
    null = lam < 1e-10 * lam.max()
    N = vecs[:, null]
    r_s = residuals_v2(a0, faces, e_s)
    beta_all = N.T @ r_s
    G = (vertex_jacobian(a0, faces, e_s, 2).T @ N).T  # k × 3V
    U, sig, _ = np.linalg.svd(G, full_matrices=False)
    beta = U.T @ beta_all
    rest = float(r_s @ r_s - beta @ beta)
    mass = (N * N).sum(axis=1)
    print(f"  left null space of ∂r/∂e_free at the fixed-vertex optimum: dim {int(null.sum())} "
          f"(−(2χ−b) = {-unit.degrees_of_freedom}; next eigenvalue {lam[~null].min():.1e}; "
          f"{time.perf_counter() - t0:.0f} s)")
    print("  its mass per class 3/2/1/0: " + " / ".join(f"{100 * mass[nb == k].sum() / mass.sum():.1f}%"
                                                       for k in CLASSES)
          + f"; |Nᵀr|² = {beta_all @ beta_all:.3e} of c = {r_s @ r_s:.3e}")
    print(f"  σ(NᵀG) = singular values of the vertex Jacobian on it: min {sig.min():.2e} median {np.median(sig):.2e}"
          f" max {sig.max():.2e}; β-weighted RMS σ = {np.sqrt((sig ** 2 * beta ** 2).sum() / (beta @ beta)):.2e}")
    g1 = float(np.sqrt(np.mean(row_norms(vertex_jacobian(a0, faces, e_s, 2))[nb == 2] ** 2)))
    c_s = float(r_s @ r_s)

    def model(w):
        res = (w / (sig ** 2 + w)) * beta
        step = (sig / (sig ** 2 + w)) * beta
        return float(res @ res + rest), float(np.sqrt(step @ step))

    # ------------------------------------------------------------------ 3. proximity sweep
    print(f"\n3. boundary normals fixed, proximity weight w; 'model' = linearisation above, '1-D' = "
          f"c_s (w/(g²+w))² with g = RMS |∂r/∂a| on the 2-bnd faces = {g1:.3e}, c_s = {c_s:.3e};"
          " |δ| model and disp in edge lengths")
    hdr = (f"  {'w':>7} {'c':>10} {'2-bnd %':>7} {'model':>10} {'1-D':>10} {'|δ| mdl':>8} {'|δ| run':>8} {'n':>9}"
           f" {'disp max':>9} {'disp rms':>9} {'it':>3} {'conv':>5} {'|∇Φ|/|∇Φ0|':>11} {'s':>5}")
    free = np.concatenate([np.ones(3 * V), free_cols])
    pure = {"mesh_fairing": 0.0, "normal_fairing": 0.0, "orthogonality": 0.0}
    for title, extra in (("paper weights except proximity", {}),
                         ("normality + unit + proximity only (fairing, orthogonality 0)", pure)):
        print(f"  {title}:")
        print(hdr)
        for w in PROXIMITIES:
            weights = M.resolve_weights({**extra, "proximity": w})
            rep = mv if (w == 0.25 and not extra) else moving(weights=weights)
            q = rsq(rep.a, rep.normals)
            prob = M._Problem(a0, faces, e0, 2, weights)
            x0 = np.r_[a0.ravel(), e0.ravel()]
            x = np.r_[rep.a.ravel(), rep.normals.ravel()]
            g0 = np.linalg.norm(2 * (prob.jacobian(x0).T @ prob.residual(x0)) * free)
            g = np.linalg.norm(2 * (prob.jacobian(x).T @ prob.residual(x)) * free)
            m_c, m_d = model(w)
            disp = np.linalg.norm(rep.a - a0, axis=1)
            print(f"  {w:7.0e} {rep.c:10.3e} {100 * q[nb == 2].sum() / q.sum():7.1f} {m_c:10.3e}"
                  f" {c_s * (w / (g1 ** 2 + w)) ** 2:10.3e} {m_d:8.3f} {np.linalg.norm(rep.a - a0):8.3f}"
                  f" {rep.n:9.2e} {disp.max():9.4f} {np.sqrt(np.mean(disp ** 2)):9.4f} {rep.iterations:3d}"
                  f" {rep.converged!s:>5} {g / g0:11.2e} {rep.wall:5.1f}")

    print(f"\n  convergence, w = 0.25: c history {', '.join(f'{h[0]:.5e}' for h in mv.history)}")
    tight = moving(max_iterations=300, tolerance=0.0, solver_rtol=1e-10)
    print(f"  to the gradient tolerance (tolerance=0, solver_rtol=1e-10): c = {tight.c:.6e} "
          f"({tight.iterations} it, converged {tight.converged}); default run c = {mv.c:.6e}")
    tot = M._Problem(a0, faces, e0, 2, M.resolve_weights(None))
    phi = {k: float(v @ v) * tot.w[k] for k, v in tot.terms(np.r_[mv.a.ravel(), mv.normals.ravel()]).items()}
    print("  weighted terms at the w = 0.25 optimum: " + ", ".join(f"{k} {v:.3e}" for k, v in phi.items()))

    # ------------------------------------------------------------------ 4. free boundary
    print("\n4. free_boundary=True (paper weights):")

    def angles(e, ref):
        u = e / np.linalg.norm(e, axis=1, keepdims=True)
        return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", u, ref), -1.0, 1.0)))

    disp = np.linalg.norm(mvf.a - a0, axis=1)
    q = rsq(mvf.a, mvf.normals)
    print(f"  c = {mvf.c:.3e} (share on 2-bnd faces {100 * q[nb == 2].sum() / q.sum():.1f}%), "
          f"n = {mvf.n:.2e}, {mvf.iterations} it, "
          f"converged {mvf.converged}, disp max {disp.max():.1e} / RMS {np.sqrt(np.mean(disp ** 2)):.1e} edge lengths")
    for label, e in (("moving, free boundary", mvf.normals), ("fixed vertices, μ=1e-3, free bnd", fxf.normals),
                     ("fixed vertices, μ=0, free bnd", fxf0.normals),
                     ("moving, boundary fixed", mv.normals)):
        ang = angles(e, e0)
        print(f"  {label:<30} deviation from the estimated normals, boundary: max {ang[bnd].max():6.2f}° "
              f"mean {ang[bnd].mean():6.2f}° | interior: max {ang[~bnd].max():6.2f}° mean {ang[~bnd].mean():6.2f}°")
    print(f"  reference, fixed vertices: free boundary c = {fxf.c:.3e} (μ=1e-3), {fxf0.c:.3e} (μ=0); "
          f"boundary fixed c = {fx.c:.3e} (μ=1e-3), {fx0.c:.3e} (μ=0)")


if __name__ == "__main__":
    main()
