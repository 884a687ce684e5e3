"""The analysis pipeline: path → :class:`~congviz.core.mesh.TriMesh` → initial normals → the default
run's treatment (:mod:`congviz.core.policy`) → optimised congruence (:mod:`congviz.core.optimize`,
:mod:`congviz.core.moving`) → face curvatures (Eq. 13, Steiner patches) → :class:`Analysis`.
Everything downstream (CLI, scene, app, scripts) consumes an :class:`Analysis`.

The settings live in :mod:`congviz.core.settings`, the result and its files in
:mod:`congviz.core.result`; their names are importable from here too (the pipeline's vocabulary).

>>> from congviz import analyze
>>> result = analyze("assets/torus.obj", normality=2)        # doctest: +SKIP
>>> result.H, result.K, result.summary()["residual_c"]        # doctest: +SKIP
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from os import PathLike

import numpy as np

from congviz.core import estimators, moving, policy
from congviz.core.curvature import beta_angles
from congviz.core.facewise import blockwise_beta_angles, blockwise_face_curvatures
from congviz.core.io import MeshError, load_mesh, repair_mesh
from congviz.core.linalg import Cancelled, dot, is_cancelled, polling, release_free_memory
from congviz.core.mesh import TriMesh
from congviz.core.normality import normality_residuals, unit_residuals
from congviz.core.normals import neighbour_agreement, right_inverted_normals, unit_rows, vertex_normals
from congviz.core.optimize import Progress, exact_normal_congruence, optimize_normals
from congviz.core.policy import (  # noqa: F401  (CLEAN_/NOISY_/EXACT_REGULARIZATION: the rule's constants)
    CLEAN_REGULARIZATION,
    EXACT_REGULARIZATION,
    NOISY_REGULARIZATION,
    NoiseEstimate,
    Treatment,
    default_treatment,
    noise_estimate,
    turn_guard,
)
from congviz.core.report import tradeoff_text  # noqa: F401
from congviz.core.result import NPZ_KEYS, QUANTITIES, Analysis  # noqa: F401
from congviz.core.scale import in_file_units, mean_edge_length, size_problem, unit_scale
from congviz.core.settings import (  # noqa: F401
    CURVATURE_METHODS,
    PATCH_CHOICES,
    SETTINGS,
    AnalysisError,
    AnalysisSettings,
    denoise_settings,
    parse_weights,
    settings_with,
)
from congviz.core.signatures import mesh_first

#: ``--denoise`` keeps its faired normals when they stay within this median angle (degrees) of the
#: moved surface's area-weighted normals; beyond it they were faired across features a few edges wide
#: (real models: 10.6-17.1°; the smooth noisy test surfaces ≤ 4.5° up to noise 0.3; docs/accuracy.md)
#: and the congruence is re-estimated from the moved vertices (:func:`_congruence_of_moved_mesh`).
FAIRED_NORMALS_MAX_DEVIATION = 7.0
#: A jet-fit normal more than 60° from the area-weighted vertex normal is replaced by the latter: the
#: 24 nearest neighbours were no graph over any plane near the surface (both sides of a thin part, a
#: strip along a coarse crease), so the fitted jet is steep and its normal meaningless.
JET_NORMAL_MIN_COS = 0.5


def noise_warning(name: str, noise: NoiseEstimate, treatment: Treatment) -> str:
    return (f"{name}: the vertices look noisy (white noise ≈ {noise.white_level:.3f} mean edge lengths: jet-fit "
            f"residual {noise.level:.3f}, neighbour correlation of the offsets {noise.correlation:+.2f}); "
            f"curvatures are averaged over the {treatment.patch} patch with proximity "
            f"μ {treatment.regularization:.3g}, "
            f"but they stay rough: use --denoise (Analysis ▸ Denoise) to move the vertices")


@mesh_first
def table1_residuals(vertices, faces, normals, version: int) -> tuple[float, float]:
    """Table 1's ``c`` and ``n`` for given normals, at unit average edge length."""
    mesh = TriMesh(vertices, faces)
    a = mesh.vertices / mesh.mean_edge_length
    r = normality_residuals(a, mesh.faces, normals, version, edges=mesh.edges)
    u = unit_residuals(np.asarray(normals, dtype=float))
    return dot(r, r), dot(u, u)


def _unexplained_flips(faces, initial, final, flipped) -> int:
    """How many of the ``flipped`` normals (turned > 90° by the optimiser) are not an inverted initial
    estimate turned back: a normal that pointed against its 1-ring's initial normals and after the
    optimisation agrees with its ring's final ones was righted, not broken (a folded sliver of a
    noisy scan inverts a jet normal now and then; docs/accuracy.md)."""
    fl = np.flatnonzero(flipped)
    righted = (neighbour_agreement(faces, initial)[fl] < 0.0) & (neighbour_agreement(faces, final)[fl] > 0.0)
    return int(len(fl) - np.count_nonzero(righted))


faired_normals_deviation = moving.faired_normals_deviation


@dataclass
class _Start:
    """The initial congruence of a run: normals ``e0``, the jet fit (when it ran), the noise estimate
    and how many initial normals were repaired."""

    normals: np.ndarray
    jet: object = None
    noise: NoiseEstimate = NoiseEstimate()
    repaired: int = 0
    #: of those, replaced by area-weighted normals (the rest turned over)
    replaced: int = 0

    def repair_warning(self, name: str) -> str | None:
        """The repair of the initial normals, announced (``None`` when there was none)."""
        if not self.repaired:
            return None
        parts = []
        if self.replaced:
            parts.append(f"{self.replaced} jet-fit normal{'s' if self.replaced != 1 else ''} more than 60° off the "
                         f"surface (their nearest neighbours span a gap, a thin part or a fold) replaced by "
                         f"area-weighted normals")
        if self.repaired - self.replaced:
            n = self.repaired - self.replaced
            parts.append(f"{n} initial normal{'s' if n != 1 else ''} pointing against {'their' if n != 1 else 'its'} "
                         f"1-ring turned over")
        return f"{name}: " + "; ".join(parts)


def _initial_jet_normals(mesh: TriMesh, cancel) -> _Start:
    """The default's initial normals: jet-fit normals, replaced by the area-weighted ones where they lie
    more than 60° from them (:data:`JET_NORMAL_MIN_COS`), inverted ones righted; and the noise estimate
    of the same fit."""
    jet, fit = estimators.jet_fit_curvatures(mesh, with_residual=True, cancel=cancel)
    _poll(cancel)  # each step below is a pass over all faces or vertices (~0.1-0.3 s at 1M faces)
    area = vertex_normals(mesh, "area")
    e0 = unit_rows(np.array(jet.normal), area)
    tilted = np.einsum("ij,ij->i", e0, area) < JET_NORMAL_MIN_COS
    e0[tilted] = area[tilted]
    _poll(cancel)
    e0, righted = polling(lambda: right_inverted_normals(mesh.faces, e0), cancel, "analysis")
    n_tilted = int(np.count_nonzero(tilted))
    polling(lambda: mesh.vertex_adjacency, cancel, "analysis")  # the noise estimate's edge graph (cached)
    noise = polling(lambda: noise_estimate(mesh, fit), cancel, "analysis")
    return _Start(e0, jet, noise, righted + n_tilted, n_tilted)


def _poll(cancel) -> None:
    if is_cancelled(cancel):
        raise Cancelled("analysis cancelled")


def _initial_congruence(mesh: TriMesh, settings: AnalysisSettings, cancel) -> _Start:
    """The initial normals of ``settings`` and, where the rule needs it, the noise estimate."""
    needs_noise = settings.method == "congruence" and not settings.exact_normality and (
        settings.regularization is None or settings.patch == "auto")
    jet_start = _initial_jet_normals(mesh, cancel) if settings.normals == "jet" or needs_noise else None
    if settings.normals == "jet":
        start = jet_start
    else:
        e0, righted = vertex_normals(mesh, settings.normals), 0
        if settings.regularization is None and not settings.exact_normality:
            e0, righted = right_inverted_normals(mesh.faces, e0)
        start = _Start(e0, None if jet_start is None else jet_start.jet,
                       NoiseEstimate() if jet_start is None else jet_start.noise, righted, 0)
    if is_cancelled(cancel):
        raise Cancelled("analysis cancelled")
    return start


def _optimise_default(mesh: TriMesh, e0, settings: AnalysisSettings, treatment: Treatment, progress, cancel):
    """The fixed-vertex optimisation (Eqs. 7, 7*, 11 with the proximity term), under the turn guard
    (:func:`congviz.core.policy.turn_guard`) unless the user gave μ. Returns ``(report, vertices held)``."""

    given = settings.regularization is not None or settings.exact_normality  # the user's μ, or the paper's r = 0
    guard = {} if given else dict(max_turn=policy.TURN_GUARD_DEGREES)

    rep = optimize_normals(mesh.vertices, mesh.faces, e0, version=settings.normality,
                           regularization=treatment.regularization, free_boundary=treatment.free_boundary,
                           boundary_mask=mesh.boundary_vertex_mask, max_iterations=settings.max_iterations,
                           progress=progress, cancel=cancel, edges=mesh.edges, solver_rtol=treatment.solver_rtol,
                           forcing=treatment.forcing,
                           **guard)
    return (rep, 0) if given else turn_guard(rep, e0)


def _congruence_of_moved_mesh(mesh: TriMesh, settings: AnalysisSettings, progress, cancel):
    """The default congruence of a mesh moved by ``--denoise``: the default run's treatment of the moved
    vertices (jet-fit normals, the noise rule or the user's μ, the Steiner patch of its own noise estimate).
    Returns ``(report, initial normals, μ, patch)``."""
    start = _initial_jet_normals(mesh, cancel)
    t = default_treatment(start.noise, regularization=settings.regularization, patch=settings.patch,
                          free_boundary=settings.free_boundary)
    rep, _ = _optimise_default(mesh, start.normals, replace(settings, exact_normality=False), t, progress, cancel)
    return rep, start.normals, t.regularization, t.patch


@dataclass
class _Run:
    """What the optimisation stage hands on: the report, the mesh it ends on, the vertices it started
    from (moved meshes), the normals flips are counted from, μ of the result, the patch, the
    vertices the turn guard held."""

    report: object
    mesh: TriMesh
    vertices_initial: np.ndarray | None
    flip_reference: np.ndarray
    regularization: float
    patch: str
    held: int = 0


def _moving_vertices(mesh, e0, settings, treatment, name, warnings, progress, cancel) -> _Run:
    """``move_vertices``: the joint optimisation of Sect. 5 (:mod:`congviz.core.moving`); where the faired
    normals left the moved surface, the congruence re-estimated from the moved vertices."""
    faired = dict(settings.weights).get("normal_fairing", 0.0) > 0.0  # the --denoise recipe
    release_free_memory()  # the freed arrays of the start (the jet fit) still count in the resident memory
    rep = moving.optimize_mesh_and_normals(mesh, e0, version=settings.normality, weights=dict(settings.weights),
                                    free_boundary=settings.free_boundary,
                                    max_iterations=settings.max_iterations, progress=progress, cancel=cancel,
                                    normals_deviation_stop=FAIRED_NORMALS_MAX_DEVIATION if faired else None,
                                    step_tolerance=moving.DENOISE_STEP_TOLERANCE if faired else 0.0)
    moved = polling(lambda: mesh.with_vertices(rep.vertices), cancel, "analysis")
    run = _Run(rep, moved, np.array(mesh.vertices), e0, float("nan"), treatment.patch)
    deviation = (polling(lambda: faired_normals_deviation(moved, rep.normals), cancel, "analysis")
                 if faired and not rep.cancelled else 0.0)
    if deviation > FAIRED_NORMALS_MAX_DEVIATION:
        # the fairing smoothed the normals across features a few edges wide (real models): the
        # moved vertices are good, their normals are not; the congruence comes from the moved mesh
        rep2, run.flip_reference, run.regularization, run.patch = _congruence_of_moved_mesh(
            moved, settings, progress, cancel)
        warnings.append(
            f"{name}: the denoised normals left the surface (median {deviation:.0f}° from its "
            f"normals: the fairing smoothed features a few edges wide); the congruence is re-estimated from "
            f"the denoised vertices (jet-fit normals, μ {run.regularization:g}, patch {run.patch})")
        rep.normals, rep.c, rep.n, rep.cancelled = rep2.normals, rep2.c, rep2.n, rep2.cancelled
        rep.flipped = rep2.flipped  # turned > 90° from the re-estimate's own starting normals
        rep.iterations += rep2.iterations
        rep.converged = rep.converged and rep2.converged
        rep.history = list(rep.history) + list(rep2.history)
    return run


def _exact_normality(run: _Run, e0, settings, treatment, name, warnings, cancel) -> None:
    """μ → 0: project the proximity solution onto r = 0 (moving the vertices where the normals can't)."""
    rep, mesh = run.report, run.mesh
    ex = exact_normal_congruence(mesh.vertices, mesh.faces, rep.normals, version=settings.normality,
                                 free_boundary=treatment.free_boundary, boundary_mask=mesh.boundary_vertex_mask,
                                 cancel=cancel, edges=mesh.edges)
    if ex.cancelled:
        raise Cancelled("analysis cancelled")
    if ex.message:
        warnings.append(f"{name}: {ex.message}")
    rep.normals, rep.flipped = ex.normals, np.einsum("ij,ij->i", ex.normals, e0) < 0.0
    if ex.vertices is not None:
        run.vertices_initial = np.array(mesh.vertices)
        run.mesh = mesh.with_vertices(ex.vertices)
    rep.c, rep.n = table1_residuals(run.mesh.vertices, run.mesh.faces, rep.normals, settings.normality)


def _optimised_congruence(mesh, start: _Start, settings, treatment, name, warnings, progress, cancel) -> _Run:
    """The optimisation stage of the pipeline: fixed or moving vertices, exact normality; its warnings
    (flips that are failures of the version, the iteration cap)."""
    if settings.move_vertices:
        run = _moving_vertices(mesh, start.normals, settings, treatment, name, warnings, progress, cancel)
    else:
        rep, held = _optimise_default(mesh, start.normals, settings, treatment, progress, cancel)
        run = _Run(rep, mesh, None, start.normals, treatment.regularization, treatment.patch, held)
    rep = run.report
    if settings.exact_normality and not settings.move_vertices and not rep.cancelled:
        _exact_normality(run, start.normals, settings, treatment, name, warnings, cancel)
    n_wrong = polling(lambda: _unexplained_flips(run.mesh.faces, run.flip_reference, rep.normals, rep.flipped),
                      cancel, "analysis") if rep.n_flipped else 0  # two passes over the faces
    if n_wrong:
        warnings.append(f"{name}: {n_wrong} optimised normals flipped (turned more than 90° "
                        f"from the initial normals); version {settings.normality} is unreliable on this mesh")
    if rep.cancelled:  # the caller asked to stop: no curvatures are computed (seconds at 1M faces)
        raise Cancelled("analysis cancelled")
    if not rep.converged and settings.max_iterations > 0:
        n_it = settings.max_iterations
        warnings.append(f"{name}: the optimisation stopped at the iteration cap ({n_it} Gauss-Newton "
                        f"step{'s' if n_it != 1 else ''} per solve) before its convergence test passed; the result is "
                        f"its last accepted step (raise the cap: --max-iterations, Analysis ▸ max iterations)")
    return run


def _nonfinite_faces(mesh: TriMesh, curv) -> int:
    """Faces of non-zero area whose H, K, k1 or k2 is not finite."""
    bad = ~(np.isfinite(curv.H) & np.isfinite(curv.K) & np.isfinite(curv.k1) & np.isfinite(curv.k2))
    return int(np.count_nonzero(bad & (mesh.face_areas > 0)))


def _source_mesh(source):
    """``(mesh, source label, loader warnings)`` of a path, a :class:`TriMesh` or a ``trimesh.Trimesh``
    (repaired like a file)."""
    if isinstance(source, TriMesh):
        return source, source.name, []
    if hasattr(source, "vertices") and hasattr(source, "faces") and not isinstance(source, (str, PathLike)):
        mesh, warnings = repair_mesh(source.vertices, source.faces, name=getattr(source, "name", "") or "")
        return mesh, mesh.name, list(warnings)
    if not isinstance(source, (str, PathLike)):
        raise AnalysisError(f"source must be a mesh file path or a TriMesh (or a trimesh.Trimesh), got "
                            f"{type(source).__name__}")
    mesh, warnings = load_mesh(source)
    return mesh, str(source), list(warnings)


def _estimator_result(mesh, start: _Start, settings, warnings, t0, common, cancel) -> Analysis:
    """``method="jet"`` / ``"normal-cycles"``: the estimator's own normals and face means of its curvatures."""
    if settings.method == "jet" and start.jet is not None:
        vc = start.jet  # the same fit as the initial normals' (default parameters)
    else:  # one fit: its normals are the result's, its face means the curvatures
        extra = {"cancel": cancel} if settings.method == "jet" else {}
        vc = estimators.vertex_curvatures(mesh, settings.method, **extra)
    curv = estimators.face_curvatures_of(vc, mesh)
    c, n = table1_residuals(mesh.vertices, mesh.faces, vc.normal, settings.normality)
    return Analysis(mesh=mesh, settings=settings, normals_initial=start.normals, normals=vc.normal, curvatures=curv,
                    residual_c=c, residual_n=n, seconds=time.perf_counter() - t0, warnings=warnings,
                    residual_c_initial=c, regularization=float("nan"), patch="face",
                    beta_initial=beta_angles(mesh.vertices, mesh.faces, start.normals),
                    nonfinite_faces=_nonfinite_faces(mesh, curv), **common)


def analyze(
    source,
    settings: AnalysisSettings | None = None,
    *,
    progress: Callable[[Progress], None] | None = None,
    cancel=None,
    **overrides,
) -> Analysis:
    """Run the whole pipeline on a mesh file path or a :class:`TriMesh`.

    ``settings`` (or keyword overrides such as ``normality=1``, ``normals="angle"``,
    ``regularization=1e-3``, ``free_boundary=True``, ``method="jet"``, ``move_vertices=True,
    weights="denoise"``) choose the computation; what the default run does with the mesh (μ, the
    Steiner patch, free boundary normals) is :func:`congviz.core.policy.default_treatment`.
    ``progress``/``cancel`` are passed to the optimiser (see :func:`optimize_normals`); ``cancel`` is
    also polled in the jet fit and between blocks of faces of the curvatures, and a cancel anywhere
    raises :class:`congviz.core.linalg.Cancelled` (nothing is returned). Raises
    :class:`congviz.core.io.MeshError` for bad mesh files and :class:`AnalysisError` for bad settings.
    """
    settings = settings_with(settings, **overrides)  # weights: "denoise", "paper,proximity=0.5", a dict, pairs
    t0 = time.perf_counter()
    mesh, src, warnings = _source_mesh(source)
    name = mesh.name or src
    mesh.compute_edges(cancel)  # the edge list: a sort in buckets, polling cancel between them
    _poll(cancel)
    s = unit_scale(mesh)  # a huge or tiny mesh: analysed at unit mean edge length, exactly (core/scale.py)
    if s != 1.0:
        problem = size_problem(mesh.vertices, mean_edge_length(mesh))
        if problem:
            raise MeshError(name or "mesh", problem)
        inner = analyze(mesh.transformed(1.0 / s), settings, progress=progress, cancel=cancel)
        return in_file_units(inner, mesh, s).with_source(src, warnings)
    if settings.normals == "file" and mesh.vertex_normals_file is None:
        raise AnalysisError(f"{name}: the file has no vertex normals (use --normals jet)")
    start = _initial_congruence(mesh, settings, cancel)
    if repaired := start.repair_warning(name):
        warnings.append(repaired)
    treatment = default_treatment(start.noise, regularization=settings.regularization, patch=settings.patch,
                                  free_boundary=settings.free_boundary, exact_normality=settings.exact_normality,
                                  move_vertices=settings.move_vertices, method=settings.method)
    if treatment.noisy and not settings.move_vertices:
        warnings.append(noise_warning(name, start.noise, treatment))
    common = dict(source=src, noise_level=start.noise.level, noise_ratio=start.noise.ratio,
                  noise_correlation=start.noise.correlation, noise_scale_ratio=start.noise.scale_ratio,
                  noise_curvature_scale=start.noise.curvature_scale,
                  noise_curvature_variation=start.noise.curvature_variation, repaired_normals=start.repaired)
    if settings.method != "congruence":
        return _estimator_result(mesh, start, settings, warnings, t0, common, cancel)

    run = _optimised_congruence(mesh, start, settings, treatment, name, warnings, progress, cancel)
    rep, e0 = run.report, start.normals
    before = mesh.vertices if run.vertices_initial is None else run.vertices_initial
    # in blocks of faces with cancel polls between them (congviz.core.facewise)
    beta0 = blockwise_beta_angles(before, mesh.faces, e0, cancel=cancel)
    curv = blockwise_face_curvatures(run.mesh.vertices, run.mesh.faces, rep.normals, settings.normality, run.patch,
                                     cancel=cancel)
    nonfinite = _nonfinite_faces(run.mesh, curv)
    if nonfinite:
        warnings.append(f"{name}: {nonfinite} face{'s' if nonfinite != 1 else ''} of non-zero area "
                        f"{'have' if nonfinite != 1 else 'has'} no finite curvature (the Steiner patch "
                        f"{run.patch!r} is degenerate there)")
    c_initial = rep.c_initial if np.isfinite(rep.c_initial) else table1_residuals(
        before, mesh.faces, e0, settings.normality)[0]
    return Analysis(
        mesh=run.mesh, settings=settings, normals_initial=e0, normals=rep.normals, curvatures=curv,
        residual_c=rep.c, residual_n=rep.n, iterations=rep.iterations, seconds=time.perf_counter() - t0,
        converged=rep.converged, cancelled=rep.cancelled, flipped=rep.flipped, history=list(rep.history),
        warnings=warnings, vertices_initial=run.vertices_initial, residual_c_initial=float(c_initial),
        regularization=run.regularization, patch=run.patch,
        free_boundary=bool(settings.free_boundary if settings.move_vertices else treatment.free_boundary),
        beta_initial=beta0, guarded_vertices=run.held, nonfinite_faces=nonfinite, **common,
    )
