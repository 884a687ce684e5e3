"""The default run's policy: one place that decides, from the mesh and the settings, how strongly the
optimised normals are pulled to the initial ones (μ of Φ = Σ r² + μ Σ |e − e⁰|²), which Steiner patch
averages the face curvatures (Eq. 13) and whether the boundary normals are free.

The decision rests on a noise model, not on a yes/no switch (docs/noise-rule.md):

* The degree-3 jet fit through each vertex and its 24 nearest neighbours leaves a height residual.
  Smooth detail the mesh under-resolves, creases and coarse triangles leave residuals that are
  **correlated** between neighbouring vertices (the fit misses the same bump at all of them).
  White vertex noise leaves residuals that are **anti-correlated** (a vertex pushed up lifts its
  neighbours' fits, so their offsets point down): for this fit operator the neighbour correlation of
  pure white noise is −0.55 ± 0.02 on regular, irregular and marching-cubes triangulations alike.
* The part of the residual that is white is estimated from that correlation:
  ``σ_w = level · √clip(−corr / 0.55, 0, 1)`` (``level``: the median residual in mean edge lengths).
  A clean mesh, however coarse or creased, has σ_w = 0; white noise of σ edge lengths gives σ_w ≈ σ.
* The jet-fit normals' error grows like σ_w, so they are weighted by their inverse variance:
  ``μ = 1e-5 / σ_w²``, clipped to ``[1e-3, 100]`` (μ = 100 on clean meshes, μ = 1e-3 at σ_w ≥ 0.1).
* The Steiner patch grows with σ_w, where the measured error curves of the patches cross
  (vertex stars with curved edges below 0.001 edge lengths, 2-rings to 0.008, 3-rings to 0.07,
  4-rings above; measured on irregular, regular and marching-cubes triangulations, docs/noise-rule.md),
  and with the resolution: a vertex offset δ costs ~δ / r² in the curvature of a patch of radius r,
  the patch's smoothing bias grows like r² |∇²H| ≈ r² κ² ΔH (H varying by ΔH on the length scale
  1/κ), so the best radius is ``r / h ≈ (σ_w / b)^(1/4)`` with the bias scale ``b = (h κ)² h ΔH``,
  and the thresholds, which hold at the bias scale ``b₀ = 0.05³`` where they were measured, are
  compared with ``σ_w · b₀ / b`` on finer or smoother meshes (κ the RMS principal curvature, ΔH the
  standard deviation of H, both of the 48-neighbour fits of the scale test, which noise does not
  inflate much). Never a smaller patch than σ_w alone gives: on coarse meshes the measured
  thresholds stand.

A misjudged mesh costs little: nothing switches at once, and :func:`turn_guard` keeps every optimised
normal within :data:`TURN_GUARD_DEGREES` of its initial estimate whatever μ is (a constraint of the
minimisation, docs/noise-rule.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from congviz.core.estimators import jet_fit_curvatures, jet_residuals_at
from congviz.core.hashing import row_hashes

#: μ where the initial normals are trusted (clean meshes): the optimisation only nudges them.
CLEAN_REGULARIZATION = 100.0
#: The smallest μ of the noise rule (white noise of 0.1 mean edge lengths and more).
NOISY_REGULARIZATION = 1e-3
#: μ of ``exact_normality``: the paper's normal congruence (the smallest μ that keeps a torus from
#: drifting to the constant-field solutions; docs/method.md).
EXACT_REGULARIZATION = 1e-4
#: Neighbour correlation of the jet-fit offsets of pure white vertex noise (the fit operator's own
#: signature: −0.53 … −0.57 on every triangulation type measured).
WHITE_NOISE_CORRELATION = -0.55
#: The residual of a fit through 48 neighbours over one through 24 (median): white noise leaves the
#: residual as it is (1.01-1.08 measured: the fit's degrees of freedom), a smooth surface's grows with
#: the fit's radius (O(r⁴): 4 in theory, 3.4-7.5 on clean meshes; coarse lattices whose residuals
#: alternate like noise, e.g. a 320-face icosphere, 3.4). In between, the share of white noise.
WHITE_SCALE_RATIO = 1.05
SMOOTH_SCALE_RATIO = 3.0
#: Vertices of the scale test's sample (:func:`scale_test_sample`: the same mesh, in any vertex order,
#: gives the same decision).
SCALE_TEST_SAMPLE = 4000
#: ``μ = NOISE_MU_SCALE / σ_w²``: inverse-variance weighting of the initial normals; μ = 1e-3 at
#: σ_w = 0.1 mean edge lengths (a stronger floor, 1e-2, costs 10-30 % more H error at noise 0.3).
NOISE_MU_SCALE = 1e-5
#: ``(σ_w upper bound, patch)``: the Steiner patch of ``patch="auto"`` by the white-noise level.
PATCH_BY_NOISE = ((0.001, "curved"), (0.008, "ring2"), (0.07, "ring3"), (float("inf"), "ring4"))
#: The bias scale ``b^(1/3)`` (``b = (h κ)² · h ΔH``, :attr:`NoiseEstimate.bias_scale`) at which
#: :data:`PATCH_BY_NOISE` holds: the thresholds are compared with ``σ_w · max(1, REFERENCE_BIAS_SCALE³ / b)``.
#: The largest value that moves no cell of the noise rule's patch curves (docs/noise-rule.md) to a
#: worse patch; on a finer mesh, or one whose curvature varies less, the same σ_w calls for a larger
#: patch.
REFERENCE_BIAS_SCALE = 0.05
#: From this white-noise level on the run warns that the vertices look noisy (3-ring patches and
#: weaker proximity: the curvatures stay rough, ``--denoise`` moves the vertices).
NOISY_LEVEL = 0.015
#: Below this μ the boundary normals are optimised too: noisy, and fixed they pin the noise (Fig. 11).
FREE_BOUNDARY_BELOW = 1.0
#: Relative accuracy of the first Gauss-Newton system's CG solve where μ < 1 (noisy normals): the
#: normals then carry noise of degrees, and solving to 1e-3 instead of 1e-5 changes them by ~0.001°
#: on average (a noisy 56k-face scan) for ~25 % less CG work.
NOISY_SOLVER_RTOL = 1e-3
#: Inexact-Newton forcing of the later Gauss-Newton steps where μ < 1: each CG solve stops at a tenth
#: of its own gradient (never looser than a tenth of the stopping threshold) until a step is predicted
#: badly (:func:`~congviz.core.optimize.optimize_normals`). The outer iteration converges only
#: linearly there (the sphere-curvature term of the Hessian is clipped to μ/2 where it would make the
#: matrix indefinite), so solving each step to 1e-5 of the first gradient buys nothing: on the noisy
#: real models (σ = 0.1) the CG iterations fall by 24-61 % and face H ends as close to a tightly
#: converged reference as before (docs/noise-rule.md, "The solve under noise").
NOISY_FORCING = 0.1
#: No optimised normal turns farther than this from its initial estimate in the default run (just below
#: a flip: under heavy noise a turn of 60-85° is often the correction of a bad estimate, and holding
#: those costs up to 35 % more H error at noise 0.3). A constraint of the optimisation
#: (:func:`~congviz.core.optimize.optimize_normals`' ``max_turn``), not a re-weighting.
TURN_GUARD_DEGREES = 89.0


@dataclass(frozen=True)
class NoiseEstimate:
    """The jet fit's residual statistics (:func:`noise_estimate`).

    ``level``: median RMS height residual in mean edge lengths; ``ratio``: median ratio of that
    residual to the RMS spread of the neighbours' heights; ``correlation``: correlation over vertices
    of a vertex's signed offset from its jet with its edge neighbours' mean offset.
    """

    level: float = float("nan")
    ratio: float = float("nan")
    correlation: float = float("nan")
    #: median residual of fits through 48 neighbours over that of fits through 24, on a sample of the
    #: vertices (NaN where the correlation already says "no noise", so the second fit never ran)
    scale_ratio: float = float("nan")
    #: ``h κ``: the mean edge length times the RMS principal curvature of the 48-neighbour fits of the
    #: scale test (NaN where it did not run): the resolution against the surface's curvature
    curvature_scale: float = float("nan")
    #: ``h ΔH``: the mean edge length times the standard deviation of those fits' mean curvature H
    #: (NaN where the scale test did not run): how much the curvature varies
    curvature_variation: float = float("nan")

    @property
    def white_fraction(self) -> float:
        """The share (0-1) of the residual's variance that is white: both signatures must agree, the
        anti-correlation of neighbours' offsets and a residual that does not grow with the fit's scale."""
        if not (np.isfinite(self.level) and np.isfinite(self.correlation)):
            return 0.0
        w = float(np.clip(self.correlation / WHITE_NOISE_CORRELATION, 0.0, 1.0))
        if w > 0 and np.isfinite(self.scale_ratio):
            w *= float(np.clip((SMOOTH_SCALE_RATIO - self.scale_ratio) / (SMOOTH_SCALE_RATIO - WHITE_SCALE_RATIO),
                               0.0, 1.0))
        return w

    @property
    def white_level(self) -> float:
        """σ_w: the white part of the residual, in mean edge lengths (0 when clean)."""
        return float(self.level * np.sqrt(self.white_fraction)) if np.isfinite(self.level) else 0.0

    @property
    def bias_scale(self) -> float:
        """``b = (h κ)² · h ΔH``: a Steiner patch of k edge lengths is biased by ~k² b (relative to h⁻¹)
        (Eq. 13's mean over a patch of radius r differs from the centre's value by ~r² |∇²H|, and H
        varies by ΔH on the length scale 1/κ); NaN without the scale test's fits."""
        return float(self.curvature_scale**2 * self.curvature_variation)

    @property
    def patch_level(self) -> float:
        """σ_w at the bias scale :data:`PATCH_BY_NOISE` was measured at:
        ``σ_w · max(1, b₀ / b)`` (``b₀`` = :data:`REFERENCE_BIAS_SCALE`³, ``b`` = :attr:`bias_scale`).
        The best patch radius balances the cost ~δ / r² of a vertex offset δ = σ_w h against the
        smoothing bias ~r² b / h³, which gives ``r / h ≈ (σ_w / b)^(1/4)``: at a given σ_w it grows
        as the mesh refines (b falls like h³) and where the curvature varies little (none on a
        sphere)."""
        w = self.white_level
        b = self.bias_scale
        if not (w > 0 and np.isfinite(b)):
            return w
        return float(w * max(1.0, REFERENCE_BIAS_SCALE**3 / max(b, 1e-300)))


def noise_estimate(mesh, fit_residual=None) -> NoiseEstimate:
    """The :class:`NoiseEstimate` of a :class:`~congviz.core.mesh.TriMesh` from its jet fit's residuals
    (``fit_residual``: the ``V×3`` residuals of :func:`~congviz.core.estimators.jet_fit_curvatures`;
    ``None``: fitted here): the median RMS height residual in mean edge lengths, the median ratio of
    that residual to the RMS spread of the neighbours' heights, and the correlation over vertices of a
    vertex's signed offset from its jet with the mean offset of its edge neighbours.

    Degree-3 jets through 24 nearest neighbours fit a smooth surface to O(h⁴), so on clean meshes
    the residual is a small part of the heights' spread even where the mesh is coarse; vertex noise
    σ adds ≈ 0.7 σ to the residual and little to the spread. Medians keep sharp creases (a minority
    of vertices) from counting as noise.
    """
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        return NoiseEstimate(0.0, 0.0, float("nan"))
    if fit_residual is None:
        _, fit_residual = jet_fit_curvatures(mesh, with_residual=True)
    res, spread = fit_residual[:, 0], fit_residual[:, 1]
    ratio = np.median(res / np.maximum(spread, 1e-300 + 1e-12 * mesh.mean_edge_length))
    corr = float("nan")
    if fit_residual.shape[1] > 2:
        d = fit_residual[:, 2]
        A = mesh.vertex_adjacency  # the edge graph (cached on the mesh)
        nb = (A @ d) / np.maximum(np.asarray(mesh.vertex_valence, dtype=float), 1.0)
        if np.std(d) > 1e-12 * mesh.mean_edge_length and np.std(nb) > 0:
            corr = float(np.corrcoef(d, nb)[0, 1])
    q = kappa_h = variation_h = float("nan")
    if np.isfinite(corr) and corr < 0:  # it may be noise: the scale test (a second fit, on a sample)
        sample = scale_test_sample(mesh.vertices, SCALE_TEST_SAMPLE)
        fit48, k1, k2 = jet_residuals_at(mesh, sample, k_neighbors=48, with_curvatures=True)
        r48 = fit48[:, 0]
        r24 = res[sample]
        ok = np.isfinite(r48) & np.isfinite(r24)
        if ok.any() and np.median(r24[ok]) > 0:
            q = float(np.median(r48[ok]) / np.median(r24[ok]))
        kappa_h, variation_h = curvature_scales(k1, k2, mesh.mean_edge_length)
    return NoiseEstimate(float(np.median(res) / mesh.mean_edge_length), float(ratio), corr, q, kappa_h, variation_h)


def scale_test_sample(vertices: np.ndarray, size: int) -> np.ndarray:
    """The sorted indices of ``size`` vertices (all of them if there are fewer) picked by a hash of
    their coordinates' bits: a pseudo-random sample that does not depend on the order in which the
    file lists the vertices (the loader merges coincident vertices, so no two hash alike but by
    chance), so a mesh and its reordered copy get the same noise decision."""
    V = vertices.shape[0]
    if size >= V:
        return np.arange(V)
    h = row_hashes(np.asarray(vertices, dtype=np.float64))
    return np.sort(np.argpartition(h, size - 1)[:size])


def curvature_scales(k1, k2, h: float) -> tuple[float, float]:
    """``(h κ, h ΔH)``: the edge length ``h`` times the RMS principal curvature ``√(mean (k1² + k2²) / 2)``
    and times the standard deviation of ``H = (k1 + k2) / 2`` of fitted jets (NaN without finite
    ones). From the scale test's fits through 48 neighbours: twice the area of the 24-neighbour
    fit's, so vertex noise inflates their curvatures far less (white noise of 0.1 edge lengths: h κ by
    2-6 %, h ΔH by 7-18 % on analytic meshes; of 0.3: κ by 0-25 %, against 60-160 % for the
    24-neighbour fit). Inflated values only make the patch smaller
    (:attr:`NoiseEstimate.patch_level`), never below the patch of σ_w alone."""
    k1 = np.asarray(k1, dtype=np.float64)
    k2 = np.asarray(k2, dtype=np.float64)
    ok = np.isfinite(k1) & np.isfinite(k2)
    if not ok.any():
        return float("nan"), float("nan")
    k1, k2 = k1[ok], k2[ok]
    return float(h * np.sqrt(np.mean((k1**2 + k2**2) / 2.0))), float(h * np.std((k1 + k2) / 2.0))


@dataclass(frozen=True)
class Treatment:
    """What the default run does with a mesh: μ, the Steiner patch, free boundary normals, and
    whether it warns that the vertices look noisy."""

    regularization: float
    patch: str
    free_boundary: bool
    noisy: bool
    #: the first CG solve's relative tolerance (:func:`~congviz.core.optimize.optimize_normals`)
    solver_rtol: float = 1e-5
    #: the later CG solves' forcing (:func:`~congviz.core.optimize.optimize_normals`; None: absolute)
    forcing: float | None = None


def noise_regularization(white_level: float) -> float:
    """μ of the noise rule: the inverse variance of the initial normals' noise, clipped."""
    if not white_level > 0:
        return CLEAN_REGULARIZATION
    return float(np.clip(NOISE_MU_SCALE / white_level**2, NOISY_REGULARIZATION, CLEAN_REGULARIZATION))


def noise_patch(white_level: float) -> str:
    """The Steiner patch for a white-noise level at the reference resolution (:data:`PATCH_BY_NOISE`;
    the default run passes :attr:`NoiseEstimate.patch_level`)."""
    w = white_level if np.isfinite(white_level) else 0.0
    return next(p for bound, p in PATCH_BY_NOISE if w < bound)


def is_noisy(noise: NoiseEstimate) -> bool:
    """Whether the run warns that the vertices look noisy (σ_w ≥ :data:`NOISY_LEVEL`)."""
    return noise.white_level >= NOISY_LEVEL


def default_treatment(noise: NoiseEstimate, *, regularization=None, patch: str = "auto",
                      free_boundary: bool = False, exact_normality: bool = False,
                      move_vertices: bool = False, method: str = "congruence") -> Treatment:
    """The treatment of a mesh with ``noise`` under the given settings (the user's μ, patch and
    free boundary win over the rule)."""
    noisy = is_noisy(noise) and method == "congruence" and not exact_normality
    if regularization is not None:
        mu = float(regularization)
    elif exact_normality:
        mu = EXACT_REGULARIZATION
    else:
        mu = noise_regularization(noise.white_level)
    if patch == "auto":
        if exact_normality:
            patch = "face"  # the paper's set-up
        elif move_vertices:
            patch = "ring3"  # the moved mesh is smooth at the scale of a few edges, not at one
        else:
            patch = noise_patch(noise.patch_level)
    free = bool(free_boundary)
    if regularization is None and not exact_normality and not move_vertices:
        free = free or mu < FREE_BOUNDARY_BELOW
    # exact normality: fixed boundary normals leave 2χ − b < 0 d.o.f. (Sect. 5), so the vertices would
    # have to move ~0.25 edge lengths; freed, they reach r = 0 with far less (docs/method.md)
    free = free or (exact_normality and method == "congruence" and not move_vertices)
    noisy_solve = regularization is None and not exact_normality and mu < 1.0
    return Treatment(regularization=mu, patch=patch, free_boundary=free, noisy=noisy,
                     solver_rtol=NOISY_SOLVER_RTOL if noisy_solve else 1e-5,
                     forcing=NOISY_FORCING if noisy_solve else None)


def turn_angles(initial: np.ndarray, final: np.ndarray) -> np.ndarray:
    """Per vertex the angle in degrees between the initial and the optimised normal."""
    e0 = np.asarray(initial, dtype=np.float64)
    e = np.asarray(final, dtype=np.float64)
    cos = np.einsum("ij,ij->i", e0, e) / np.maximum(np.linalg.norm(e0, axis=1) * np.linalg.norm(e, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def turn_guard(rep, initial: np.ndarray):
    """The safety net behind the turn limit :data:`TURN_GUARD_DEGREES` of a solved
    :class:`~congviz.core.optimize.OptimizeReport` ``rep`` (the limit is a constraint of that
    minimisation, so one solve of one objective): a normal still turned by more than 90° from
    ``initial`` (none is, unless the limit is raised) is set back to its initial estimate, so that no
    normal flips.

    Returns ``(report, number of vertices held at the limit or set back)``.
    """
    held = np.zeros(len(initial), dtype=bool) if rep.held is None else np.asarray(rep.held, dtype=bool)
    flipped = turn_angles(initial, rep.normals) > 90.0
    if flipped.any() and not rep.cancelled:
        normals = np.array(rep.normals)
        normals[flipped] = initial[flipped] / np.linalg.norm(initial[flipped], axis=1, keepdims=True)
        rep.normals = normals
        rep.flipped = np.zeros(len(normals), dtype=bool)
        held = held | flipped
    return rep, int(np.count_nonzero(held))
