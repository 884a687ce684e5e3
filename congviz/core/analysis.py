"""The analysis pipeline and its result object.

Data flows one way: path → :class:`~congviz.core.mesh.TriMesh` → estimated normals →
optimised congruence (:mod:`congviz.core.optimize`) → face curvatures (Eq. 13) → :class:`Analysis`.
Everything downstream (CLI, scene, app, scripts) consumes an :class:`Analysis`.

>>> from congviz import analyze
>>> result = analyze("assets/torus.obj", normality=2)        # doctest: +SKIP
>>> result.H, result.K, result.summary()["residual_c"]        # doctest: +SKIP
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields, replace
from os import PathLike
from pathlib import Path

import numpy as np

from congviz.core.atomic import atomic_write_encoded, npz_bytes
from congviz.core.curvature import PATCHES, FaceCurvatures, beta_angles, face_curvatures
from congviz.core.facewise import blockwise_beta_angles, blockwise_face_curvatures
from congviz.core.linalg import Cancelled, dot, is_cancelled
from congviz.core.mesh import TriMesh
from congviz.core.normality import normality_residuals, unit_residuals
from congviz.core.normals import METHODS as NORMAL_METHODS
from congviz.core.normals import vertex_normals
from congviz.core.optimize import OptimizeReport, Progress, optimize_normals
from congviz.core.scale import in_file_units, mean_edge_length, size_problem, unit_scale
from congviz.core.signatures import mesh_first

CURVATURE_METHODS = ("congruence", "jet", "normal-cycles")
#: The proximity rule of the default run (``regularization=None``; docs/accuracy.md): on clean meshes
#: the jet-fit normals are far more accurate than anything normality can add, so μ is large and the
#: optimisation only nudges them; on meshes that look noisy the normals are noisy too and the old
#: weak proximity lets normality smooth them.
CLEAN_REGULARIZATION = 100.0
NOISY_REGULARIZATION = 1e-3
#: μ of ``exact_normality`` (``--exact-normality``): the paper's normal congruence. Smallest μ that
#: keeps the torus from drifting to the constant-field solutions (README regularisation table).
EXACT_REGULARIZATION = 1e-4
#: ``--denoise`` keeps its faired normals when they stay within this median angle (degrees) of the
#: moved surface's area-weighted normals; beyond it they were faired across features a few edges wide
#: (real models: 10.6-17.1°; the smooth noisy test surfaces ≤ 4.5° up to noise 0.3; docs/accuracy.md)
#: and the congruence is re-estimated from the moved vertices (:func:`_congruence_of_moved_mesh`).
FAIRED_NORMALS_MAX_DEVIATION = 7.0
#: A mesh counts as noisy when, in the median over vertices, the RMS height residual of the degree-3
#: jet fit (24 nearest neighbours) exceeds this fraction of the RMS spread of the neighbours' heights
#: (docs/accuracy.md: clean analytic meshes ≤ 0.1, the six real models 0.1-0.36, Gaussian vertex
#: noise of 0.1 mean edge lengths 0.58-0.83, of 0.03 edge lengths 0.2-0.36: not detected by the ratio)
NOISE_THRESHOLD = 0.45
#: ... or when the signed offsets of the vertices from their jets are anti-correlated between
#: neighbours (white noise: −0.4 … −0.7 already at σ = 0.01 edge lengths, where the ratio is
#: 0.07-0.13) rather than correlated (smooth under-resolved detail: clean analytic meshes +0.4 … +1,
#: the six real models +0.14 … +0.78; docs/accuracy.md).
NOISE_CORRELATION = -0.2
#: ... the correlation counts only above this ratio: rounding in the file (a clean mesh written with
#: few digits) is white too, but orders of magnitude below the noise of σ = 0.01 edge lengths.
NOISE_CORRELATION_MIN_RATIO = 0.04
#: Above this noise ratio (Gaussian vertex noise of ~0.3 mean edge lengths scores ~1.0, of 0.1 scores
#: 0.6-0.85) the noisy default averages over 4 rings instead of 3.
VERY_NOISY_RATIO = 0.9
PATCH_CHOICES = ("auto",) + PATCHES
#: Keys every saved ``.npz`` has (the CLI contract), besides the extra diagnostics.
NPZ_KEYS = ("vertices", "faces", "normals", "normals_initial", "H", "K", "k1", "k2", "dir1", "dir2", "beta",
            "residual")


def _finite_or_none(x) -> float | None:
    return float(x) if x is not None and np.isfinite(x) else None


def _float_or_nan(x) -> float:
    return float(x) if x is not None else float("nan")


class AnalysisError(Exception):
    """A problem with the analysis request or a result file (one line, user-facing)."""


def _resolved_weights(settings) -> dict[str, float]:
    from congviz.core.moving import resolve_weights

    return resolve_weights(dict(settings.weights))


def parse_weights(text: str) -> tuple[tuple[str, float], ...]:
    """``"proximity=0.25,normal_fairing=1e-4"`` → sorted ``(name, value)`` pairs (CLI and app).

    A bare preset name (``congviz.core.moving.WEIGHT_PRESETS``, e.g. ``"denoise,proximity=0.5"``)
    expands to all of its weights first; the ``NAME=VALUE`` items override them.
    """
    from congviz.core.moving import WEIGHT_PRESETS, resolve_weights

    weights = {}
    preset = None
    for item in (text or "").split(","):
        if not item.strip():
            continue
        name, sep, value = item.partition("=")
        if not sep and name.strip() in WEIGHT_PRESETS:
            if preset is not None and preset != name.strip():
                raise AnalysisError(f"weights: more than one preset ({preset}, {name.strip()})")
            preset = name.strip()
            continue
        try:
            if not sep:
                raise ValueError
            weights[name.strip()] = float(value)
        except ValueError:
            raise AnalysisError(f"weights: expected NAME=VALUE or a preset ({', '.join(WEIGHT_PRESETS)}), "
                                f"got {item.strip()!r}") from None
    if preset is not None:
        weights = {**WEIGHT_PRESETS[preset], **weights}
    try:
        resolve_weights(weights)  # unknown names, negative or non-finite values
    except ValueError as exc:
        raise AnalysisError(f"weights: {exc}") from None
    return tuple(sorted(weights.items()))


@dataclass(frozen=True)
class AnalysisSettings:
    """Everything that determines a result (hashable: the app caches results by it)."""

    normality: int = 2
    normals: str = "jet"
    #: proximity μ at unit mean edge length; ``None``: the rule (CLEAN_/NOISY_REGULARIZATION)
    regularization: float | None = None
    free_boundary: bool = False
    method: str = "congruence"
    max_iterations: int = 30
    move_vertices: bool = False
    weights: tuple[tuple[str, float], ...] = ()
    #: Steiner patch of the face curvatures: "face" (Eq. 13 per face), "edges", "star", "vertex", or
    #: "ring2"-"ring4", or "auto" (:func:`auto_patch`: "vertex" on clean meshes, "ring3"/"ring4" on
    #: noisy ones, "ring3" with moving vertices, "face" with exact_normality)
    patch: str = "auto"
    #: the paper's normal congruence: μ = EXACT_REGULARIZATION (unless regularization is given), patch "face"
    exact_normality: bool = False

    def __post_init__(self):
        """Check every field's type and range (one-line :class:`AnalysisError`) and normalise
        ``weights`` (a preset string, a mapping or ``(name, value)`` pairs) to sorted pairs."""
        for name in ("free_boundary", "move_vertices", "exact_normality"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise AnalysisError(f"{name} must be True or False, got {getattr(self, name)!r}")
        for name in ("normals", "method", "patch"):
            if not isinstance(getattr(self, name), str):
                raise AnalysisError(f"{name} must be a string, got {getattr(self, name)!r}")
        if isinstance(self.normality, bool) or not isinstance(self.normality, (int, np.integer)):
            raise AnalysisError(f"normality version must be 1, 2 or 3, got {self.normality!r}")
        if (isinstance(self.max_iterations, bool) or not isinstance(self.max_iterations, (int, np.integer))
                or self.max_iterations < 0):
            raise AnalysisError(f"max_iterations must be an integer >= 0, got {self.max_iterations!r}")
        if self.regularization is not None and (isinstance(self.regularization, bool)
                                                or not isinstance(self.regularization, (int, float, np.number))):
            raise AnalysisError(f"regularization must be a number (or None for the rule), got {self.regularization!r}")
        object.__setattr__(self, "weights", _weight_pairs(self.weights))
        if self.normality not in (1, 2, 3):
            raise AnalysisError(f"normality version must be 1, 2 or 3, got {self.normality!r}")
        if self.normals not in NORMAL_METHODS:
            raise AnalysisError(f"unknown normals {self.normals!r} (choose {', '.join(NORMAL_METHODS)})")
        if self.method not in CURVATURE_METHODS:
            raise AnalysisError(f"unknown method {self.method!r} (choose {', '.join(CURVATURE_METHODS)})")
        if self.patch not in PATCH_CHOICES:
            raise AnalysisError(f"unknown patch {self.patch!r} (choose {', '.join(PATCH_CHOICES)})")
        if self.regularization is not None and not (self.regularization >= 0 and np.isfinite(self.regularization)):
            raise AnalysisError(f"regularization must be a finite number >= 0, got {self.regularization!r}")

    def to_dict(self) -> dict:
        d = asdict(self)
        d["weights"] = dict(self.weights)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> AnalysisSettings:
        """Settings from :meth:`to_dict` (a session or result file): unknown keys are ignored
        (files written by other versions), known ones validated as in the constructor."""
        if not isinstance(d, Mapping):
            raise AnalysisError(f"settings must be a mapping of setting names to values, got {d!r}")
        d = dict(d)
        d["weights"] = d.get("weights") or ()
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in d.items() if k in known})


def _weight_pairs(weights) -> tuple[tuple[str, float], ...]:
    """``weights`` as sorted ``(name, value)`` pairs, names and values checked (:class:`AnalysisError`)."""
    if isinstance(weights, str):
        return parse_weights(weights)
    try:
        items = dict(weights or {})
        pairs = tuple(sorted((str(k), float(v)) for k, v in items.items()))
    except (TypeError, ValueError):
        raise AnalysisError(f"weights must be a preset name, a mapping or (name, value) pairs, "
                            f"got {weights!r}") from None
    from congviz.core.moving import resolve_weights

    try:
        resolve_weights(dict(pairs))  # unknown names, negative or non-finite values
    except ValueError as exc:
        raise AnalysisError(f"weights: {exc}") from None
    return pairs


def settings_with(settings: AnalysisSettings | None = None, **overrides) -> AnalysisSettings:
    """``settings`` (:class:`AnalysisSettings`, a mapping of setting names, or ``None`` for the
    defaults) with keyword overrides: the one place ``analyze``'s arguments are checked. An unknown
    name is an :class:`AnalysisError` that names the closest setting (``normalty`` → ``normality``);
    values are checked by :class:`AnalysisSettings` itself."""
    import difflib

    known = list(AnalysisSettings.__dataclass_fields__)
    if isinstance(settings, Mapping):  # {"normality": 1, ...}: checked like keyword overrides
        settings, overrides = None, {**settings, **overrides}
    if settings is not None and not isinstance(settings, AnalysisSettings):
        raise AnalysisError(f"settings must be AnalysisSettings, a mapping or None, got {settings!r}")
    settings = settings or AnalysisSettings()
    for k in overrides:
        if k not in known:
            close = difflib.get_close_matches(k, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else f" (settings: {', '.join(known)})"
            raise AnalysisError(f"unknown setting {k!r}{hint}")
    return replace(settings, **overrides) if overrides else settings


#: The per-face quantities of a result by name (:meth:`Analysis.quantity`; the app's and the
#: inspector's choices): each is also the attribute of that name, ``result.H``.
QUANTITIES = ("H", "K", "k1", "k2", "beta", "residual", "asymmetry")


def _face_quantity(name: str, doc: str) -> property:
    """A read-only attribute of :class:`Analysis`: the face quantity ``name`` of its record."""

    def get(self) -> np.ndarray:
        return getattr(self.curvatures, name)

    get.__name__, get.__doc__ = name, doc
    return property(get, doc=doc)


@dataclass(frozen=True, eq=False, repr=False)
class Analysis:
    """One analysed mesh: the mesh, its congruence ``e_i`` and the face curvatures. Frozen: a
    result is data, like the :class:`TriMesh` it belongs to (fields cannot be set, arrays are
    read-only, ``warnings`` and ``history`` are tuples); :meth:`with_source` and
    :func:`dataclasses.replace` make changed copies.

    Read a face quantity as an attribute, ``result.H`` (``K``, ``k1``, ``k2``, ``dir1``, ``dir2``,
    ``beta``, ``residual``, ``asymmetry``), or by name with :meth:`quantity` (UIs). ``curvatures``
    is the :class:`~congviz.core.curvature.FaceCurvatures` record the core's functions take
    (line tracing, Steiner patches), not a second way to read the quantities.

    Curvatures are in the units of the file (docs/conventions.md: outward normals, sphere ``H = −1/R``);
    ``residual_c`` and ``residual_n`` are Table 1's ``c`` and ``n`` at unit average edge length.
    """

    mesh: TriMesh
    settings: AnalysisSettings
    normals_initial: np.ndarray
    normals: np.ndarray
    curvatures: FaceCurvatures
    residual_c: float
    residual_n: float
    iterations: int = 0
    seconds: float = 0.0
    converged: bool = True
    cancelled: bool = False
    flipped: np.ndarray | None = None
    #: ``(c, n)`` after each iteration
    history: tuple[tuple[float, float], ...] = ()
    warnings: tuple[str, ...] = ()
    source: str = ""
    vertices_initial: np.ndarray | None = None
    residual_c_initial: float = float("nan")
    #: μ actually used, the patch actually used, and the noise estimate (median jet-fit residual in
    #: mean edge lengths) that chose them
    regularization: float = float("nan")
    patch: str = "face"
    noise_level: float = float("nan")
    noise_ratio: float = float("nan")
    noise_correlation: float = float("nan")
    #: whether the boundary normals were optimised (the setting, or freed by the noise rule)
    free_boundary: bool = False
    #: per-face β (degrees) of the initial normals on the initial mesh
    beta_initial: np.ndarray | None = None

    def __post_init__(self):
        # a result is data, like the mesh it belongs to: its arrays are read-only, its lists tuples
        object.__setattr__(self, "history", tuple(tuple(float(x) for x in h) for h in self.history))
        object.__setattr__(self, "warnings", tuple(str(w) for w in self.warnings))
        arrays = [self.normals_initial, self.normals, self.flipped, self.vertices_initial, self.beta_initial]
        arrays += [getattr(self.curvatures, f.name) for f in fields(self.curvatures)]
        for a in arrays:
            if isinstance(a, np.ndarray):
                a.flags.writeable = False

    def __repr__(self) -> str:
        m = self.mesh
        return (f"<Analysis {m.name or self.source or 'mesh'!s}: {m.n_faces} faces, {self.settings.method}, "
                f"normality v{self.settings.normality}, c = {self.residual_c:.3g}, {self.iterations} iterations>")

    def with_source(self, source: str, warnings=()) -> Analysis:
        """The same result attributed to ``source`` (a path or a label), with ``warnings`` (e.g. the
        loader's repairs) before its own: how the app and batches label a result computed from a
        mesh they loaded themselves."""
        return replace(self, source=str(source), warnings=(*warnings, *self.warnings))

    # -- the face quantities: one attribute each (F rows; dir1/dir2 F×3) --------------------
    H = _face_quantity("H", "Mean curvature per face (Eq. 13; sphere of radius R: −1/R).")
    K = _face_quantity("K", "Gaussian curvature per face (Eq. 13).")
    k1 = _face_quantity("k1", "Larger principal curvature per face (eigenvalue of the shape operator, Prop. 4.1).")
    k2 = _face_quantity("k2", "Smaller principal curvature per face.")
    dir1 = _face_quantity("dir1", "Unit principal direction of ``k1`` per face (F×3).")
    dir2 = _face_quantity("dir2", "Unit principal direction of ``k2`` per face (F×3).")
    beta = _face_quantity("beta", "Angle (degrees) between ``e_i + e_j + e_k`` and the face normal.")
    residual = _face_quantity("residual", "The face's normality residual of the chosen version (Eq. 7, 7* or 11).")
    asymmetry = _face_quantity("asymmetry", "``|Λ₁₂ − Λ₂₁| / 2`` of the shape operator (zero where Eq. 6* holds).")

    @property
    def n_flipped(self) -> int:
        return 0 if self.flipped is None else int(np.count_nonzero(self.flipped))

    @property
    def displacement(self) -> np.ndarray | None:
        """Per-vertex distance moved by the joint optimisation (file units), ``None`` for fixed vertices."""
        if self.vertices_initial is None:
            return None
        return np.linalg.norm(self.mesh.vertices - self.vertices_initial, axis=1)

    def displacement_stats(self) -> dict | None:
        """``{"max", "rms", "max_edge", "rms_edge"}``: file units and mean input edge lengths."""
        d = self.displacement
        if d is None:
            return None
        h = TriMesh(self.vertices_initial, self.mesh.faces).mean_edge_length
        mx, rms = float(d.max(initial=0.0)), float(np.sqrt(np.mean(d ** 2))) if d.size else 0.0
        return {"max": mx, "rms": rms, "max_edge": mx / h, "rms_edge": rms / h}

    @property
    def normal_turn(self) -> np.ndarray:
        """Per-vertex angle (degrees) between the initial and the optimised normals."""
        d = np.einsum("ij,ij->i", self.normals_initial, self.normals) / np.maximum(
            np.linalg.norm(self.normals_initial, axis=1) * np.linalg.norm(self.normals, axis=1), 1e-300)
        return np.degrees(np.arccos(np.clip(d, -1.0, 1.0)))

    def tradeoff(self) -> dict:
        """What the optimisation did: c, mean/max β and mean/max normal turn, before and after."""
        def finite(x):
            x = np.asarray(x, dtype=float) if x is not None else np.zeros(0)
            return x[np.isfinite(x)]

        b0, b1, t = finite(self.beta_initial), finite(self.beta), finite(self.normal_turn)
        return {
            "residual_c_initial": _finite_or_none(self.residual_c_initial), "residual_c": self.residual_c,
            "beta_mean_initial": float(b0.mean()) if b0.size else None,
            "beta_max_initial": float(b0.max()) if b0.size else None,
            "beta_mean": float(b1.mean()) if b1.size else None,
            "beta_max": float(b1.max()) if b1.size else None,
            "normal_turn_mean": float(t.mean()) if t.size else None,
            "normal_turn_max": float(t.max()) if t.size else None,
        }

    def normality_stats(self) -> dict:
        """Max and median relative normality residual per face (:func:`congviz.core.normality.relative_residuals`
        of the version) and the fraction of faces at most ``NORMAL_TOL`` (the inspector's normal faces)."""
        from congviz.core.focal import NORMAL_TOL
        from congviz.core.normality import relative_residuals

        rel = relative_residuals(self.mesh.vertices / self.mesh.mean_edge_length, self.mesh.faces, self.normals,
                                 self.settings.normality)
        rel = rel[np.isfinite(rel)]
        if rel.size == 0:
            return {"relative_residual_max": None, "relative_residual_median": None, "faces_normal": None}
        return {"relative_residual_max": float(rel.max()), "relative_residual_median": float(np.median(rel)),
                "faces_normal": float(np.mean(rel <= NORMAL_TOL))}

    def quantity(self, name: str) -> np.ndarray:
        """A per-face quantity by name (:data:`QUANTITIES`): ``result.quantity("H") is result.H``."""
        if name not in QUANTITIES:
            raise KeyError(f"unknown quantity {name!r} (choose {', '.join(QUANTITIES)})")
        return getattr(self, name)

    def summary(self) -> dict:
        """The CLI's ``--json`` object."""

        def stats(x):
            x = x[np.isfinite(x)]
            if x.size == 0:
                return {"min": None, "max": None, "mean": None}
            return {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean())}

        b = self.beta[np.isfinite(self.beta)]
        tr = self.tradeoff()
        return {
            "mesh": self.mesh.name,
            "faces": self.mesh.n_faces,
            "vertices": self.mesh.n_vertices,
            "dof": self.mesh.degrees_of_freedom,
            "normality": self.settings.normality,
            "method": self.settings.method,
            "normals": self.settings.normals,
            "regularization": _finite_or_none(self.regularization),
            "regularization_rule": "given" if self.settings.regularization is not None else (
                "exact" if self.settings.exact_normality else "auto"),
            "exact_normality": self.settings.exact_normality,
            "patch": self.patch,
            "noise_level": None if not np.isfinite(self.noise_level) else float(self.noise_level),
            "noise_ratio": _finite_or_none(self.noise_ratio),
            "noise_correlation": _finite_or_none(self.noise_correlation),
            "noisy": is_noisy(self.noise_ratio, self.noise_correlation),
            "free_boundary": self.free_boundary,
            "residual_c_initial": _finite_or_none(self.residual_c_initial),
            "residual_c": self.residual_c,
            "residual_n": self.residual_n,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "converged": self.converged,
            "flipped_normals": self.n_flipped,
            **self.normality_stats(),
            "move_vertices": self.settings.move_vertices,
            "weights": _resolved_weights(self.settings) if self.settings.move_vertices else None,
            "displacement": self.displacement_stats(),
            "beta_max": float(b.max()) if b.size else None,
            "beta_mean": float(b.mean()) if b.size else None,
            "beta_median": float(np.median(b)) if b.size else None,
            "beta_mean_initial": tr["beta_mean_initial"],
            "beta_max_initial": tr["beta_max_initial"],
            "normal_turn_mean": tr["normal_turn_mean"],
            "normal_turn_max": tr["normal_turn_max"],
            "H": stats(self.H),
            "K": stats(self.K),
            "warnings": list(self.warnings),
        }

    # -- files ------------------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        c = self.curvatures
        out = {
            "vertices": self.mesh.vertices,
            "faces": self.mesh.faces,
            "normals": self.normals,
            "normals_initial": self.normals_initial,
            "H": c.H, "K": c.K, "k1": c.k1, "k2": c.k2, "dir1": c.dir1, "dir2": c.dir2,
            "beta": c.beta, "residual": c.residual,
            "beta_initial": np.full(self.mesh.n_faces, np.nan) if self.beta_initial is None else self.beta_initial,
            "normal_turn": self.normal_turn,
            "asymmetry": c.asymmetry, "shape_operator": c.shape_operator, "frame": c.frame,
            "projection_normal": c.normal, "complex_eigen": c.complex_eigen,
            "history": np.asarray(self.history, dtype=float).reshape(-1, 2),
            "flipped": np.zeros(self.mesh.n_vertices, bool) if self.flipped is None else self.flipped,
            "settings_json": np.array(json.dumps(self.settings.to_dict())),
            "summary_json": np.array(json.dumps(self.summary())),
            "source": np.array(self.source),
        }
        if self.vertices_initial is not None:
            out["vertices_initial"] = self.vertices_initial
        return out

    def save(self, path) -> Path:
        """Write ``.npz`` (all arrays) or ``.ply`` (mesh, normals, per-face attributes) atomically."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".ply"):
            raise AnalysisError(f"{path}: unknown output format (use .npz or .ply)")
        if path.is_dir():
            raise AnalysisError(f"{path}: is a directory")
        parent = path.parent if str(path.parent) else Path(".")
        if not parent.is_dir():
            raise AnalysisError(f"{path}: folder {parent} does not exist")
        return atomic_write_encoded(path, self.to_npz_bytes if suffix == ".npz" else self.to_ply_bytes)

    def to_npz_bytes(self) -> bytes:
        """The ``.npz`` file of :meth:`save` as bytes (compressed; every array of :meth:`to_arrays`)."""
        return npz_bytes(self.to_arrays())

    def to_ply_bytes(self) -> bytes:
        """Binary little-endian PLY: vertices with optimised normals, faces with H, K, k1, k2, β, residual."""
        V, F = self.mesh.n_vertices, self.mesh.n_faces
        vdt = np.dtype([("x", "<f8"), ("y", "<f8"), ("z", "<f8"), ("nx", "<f8"), ("ny", "<f8"), ("nz", "<f8")])
        fnames = ["H", "K", "k1", "k2", "beta", "residual"]
        fdt = np.dtype([("n", "u1"), ("i", "<i4", (3,))] + [(n, "<f8") for n in fnames]
                       + [(f"dir1_{a}", "<f8") for a in "xyz"])
        va = np.empty(V, vdt)
        for k, name in enumerate("xyz"):
            va[name] = self.mesh.vertices[:, k]
            va["n" + name] = self.normals[:, k]
        fa = np.empty(F, fdt)
        fa["n"] = 3
        fa["i"] = self.mesh.faces
        for n in fnames:
            fa[n] = getattr(self, n)
        for k, a in enumerate("xyz"):
            fa[f"dir1_{a}"] = self.dir1[:, k]
        header = ["ply", "format binary_little_endian 1.0", "comment congviz " + json.dumps(self.settings.to_dict()),
                  f"element vertex {V}"] + [f"property double {n}" for n in vdt.names]
        header += [f"element face {F}", "property list uchar int vertex_indices"]
        header += [f"property double {n}" for n in fdt.names[2:]]
        header += ["end_header"]
        return ("\n".join(header) + "\n").encode("ascii") + va.tobytes() + fa.tobytes()

    def to_pyvista(self):
        """A ``pyvista.PolyData``: cell data H, K, k1, k2, beta, residual, dir1, dir2; point normals ``e_i``.

        Delegates to :func:`congviz.scene.export.analysis_to_pyvista` (PyVista is imported only here,
        the core stays VTK-free).
        """
        from congviz.scene.export import analysis_to_pyvista

        return analysis_to_pyvista(self)

    def export(self, path) -> Path:
        """Write ``.npz``, ``.ply``, ``.vtp`` or ``.csv`` by suffix (:func:`congviz.core.export.write_result`)."""
        from congviz.core.export import write_result

        return write_result(self, path)

    @classmethod
    def load(cls, path) -> Analysis:
        """Read an ``.npz`` written by :meth:`save` (data only: never unpickles)."""
        from congviz.core.result_file import read_result_file

        path = Path(path)
        d, settings, summary = read_result_file(path)  # arrays, settings and summary validated (AnalysisError)
        diag = {"shape_operator": "shape_operator", "frame": "frame", "projection_normal": "normal",
                "asymmetry": "asymmetry", "complex_eigen": "complex_eigen"}
        if any(k not in d for k in diag):  # an older or trimmed file: recompute them (Eq. 13), never zeros
            try:
                own = face_curvatures(d["vertices"], d["faces"], d["normals"], settings.normality)
            except (ValueError, IndexError) as exc:
                raise AnalysisError(f"{path}: not a congviz result file ({exc})") from None
            for k, attr in diag.items():
                d.setdefault(k, getattr(own, attr))
        curv = FaceCurvatures(
            H=d["H"], K=d["K"], k1=d["k1"], k2=d["k2"], dir1=d["dir1"], dir2=d["dir2"],
            shape_operator=d["shape_operator"], frame=d["frame"], normal=d["projection_normal"],
            asymmetry=d["asymmetry"], complex_eigen=d["complex_eigen"],
            beta=d["beta"], residual=d["residual"], version=settings.normality,
        )
        mesh = TriMesh(d["vertices"], d["faces"], name=summary.get("mesh", path.stem))
        return cls(
            mesh=mesh, settings=settings, normals_initial=d["normals_initial"], normals=d["normals"],
            curvatures=curv, residual_c=float(summary.get("residual_c", np.nan)),
            residual_n=float(summary.get("residual_n", np.nan)), iterations=int(summary.get("iterations", 0)),
            seconds=float(summary.get("seconds", 0.0)), converged=bool(summary.get("converged", True)),
            flipped=d.get("flipped"), history=[tuple(h) for h in d.get("history", np.zeros((0, 2)))],
            warnings=list(summary.get("warnings", [])), source=str(d.get("source", "")),
            vertices_initial=d.get("vertices_initial"),
            residual_c_initial=_float_or_nan(summary.get("residual_c_initial")),
            regularization=_float_or_nan(summary.get("regularization")),
            patch=str(summary.get("patch", "face")),
            noise_level=_float_or_nan(summary.get("noise_level")),
            noise_ratio=_float_or_nan(summary.get("noise_ratio")),
            noise_correlation=_float_or_nan(summary.get("noise_correlation")),
            free_boundary=bool(summary.get("free_boundary", settings.free_boundary)),
            beta_initial=d.get("beta_initial"),
        )


def tradeoff_text(s: dict) -> str:
    """What the optimisation did, in one line, from a :meth:`Analysis.summary` (CLI and app)."""
    def g(x, f=".3g"):
        return "–" if x is None else format(x, f)

    rule = s.get("regularization_rule")
    mu = "moving vertices" if s.get("move_vertices") else f"μ {g(s.get('regularization'))} ({rule})"
    return (f"trade-off: {mu}, patch {s.get('patch')}: c {g(s.get('residual_c_initial'))} → {g(s.get('residual_c'))}, "
            f"mean β {g(s.get('beta_mean_initial'), '.3f')}° → {g(s.get('beta_mean'), '.3f')}°, "
            f"mean normal turn {g(s.get('normal_turn_mean'), '.3f')}°")


def denoise_settings(settings: AnalysisSettings | None = None, weights: str = "") -> AnalysisSettings:
    """``--denoise`` / Analysis ▸ Denoise: move the vertices with the ``denoise`` weights (items of
    ``weights`` override them) and free the boundary normals (they are noisy data too)."""
    settings = settings or AnalysisSettings()
    spec = "denoise" + ("," + weights if weights else "")
    if weights and any(w.strip() in ("paper", "weak-proximity") for w in weights.split(",")):
        spec = weights
    return replace(settings, move_vertices=True, free_boundary=True, weights=parse_weights(spec))


def is_noisy(ratio: float, correlation: float = float("nan")) -> bool:
    """The noise rule: the jet residual is a large part of the height spread, or the vertices'
    offsets from their jets are anti-correlated between neighbours (white noise)."""
    return bool((np.isfinite(ratio) and ratio > NOISE_THRESHOLD)
                or (np.isfinite(correlation) and correlation < NOISE_CORRELATION
                    and ratio > NOISE_CORRELATION_MIN_RATIO))


def noise_estimate(mesh: TriMesh, fit_residual=None) -> tuple[float, float, float]:
    """``(level, ratio, correlation)``: the median RMS height residual of the jet fits in mean edge
    lengths, the median ratio of that residual to the RMS spread of the neighbours' heights, and the
    correlation over vertices of a vertex's signed offset from its jet with the mean offset of its
    edge neighbours (the detector, :func:`is_noisy`).

    Degree-3 jets through 24 nearest neighbours fit a smooth surface to O(h⁴), so on clean meshes
    the residual is a small part of the heights' spread even where the mesh is coarse; vertex noise
    σ adds ≈ 0.7 σ to the residual and little to the spread. Medians keep sharp creases (a minority
    of vertices) from counting as noise.
    """
    if mesh.n_vertices == 0 or mesh.n_faces == 0:
        return 0.0, 0.0, float("nan")
    if fit_residual is None:
        from congviz.core.estimators import jet_fit_curvatures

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
    return float(np.median(res) / mesh.mean_edge_length), float(ratio), corr


def auto_patch(ratio: float, noisy: bool, exact_normality: bool = False, move_vertices: bool = False) -> str:
    """The Steiner patch of ``patch="auto"`` (docs/accuracy.md): the face alone for the paper's set-up,
    the vertex stars on clean meshes, and on noisy ones the 3-ring (ratio < VERY_NOISY_RATIO) or
    4-ring neighbourhoods, whose Steiner ratios average the noise out (telescoping to the boundary);
    3-ring neighbourhoods on the meshes moved by ``move_vertices`` (``--denoise``; docs/accuracy.md)."""
    if exact_normality:
        return "face"
    if move_vertices:
        return "ring3"  # the moved mesh is smooth at the scale of a few edges, not at one
    if not noisy:
        return "vertex"
    return "ring3" if ratio < VERY_NOISY_RATIO else "ring4"


def noise_warning(name: str, level: float, ratio: float, correlation: float = float("nan")) -> str:
    corr = f", neighbour correlation of the offsets {correlation:+.2f}" if np.isfinite(correlation) else ""
    return (f"{name}: the vertices look noisy (jet-fit residual {level:.3f} mean edge lengths, {100 * ratio:.0f} % "
            f"of the local height spread, medians{corr}); "
            f"curvatures are averaged over 3-4 rings, the proximity is weak and boundary normals are free, "
            f"but they stay rough: "
            f"use --denoise (Analysis ▸ Denoise) to move the vertices")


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
    from congviz.core.normals import neighbour_agreement

    fl = np.flatnonzero(flipped)
    righted = (neighbour_agreement(faces, initial)[fl] < 0.0) & (neighbour_agreement(faces, final)[fl] > 0.0)
    return int(len(fl) - np.count_nonzero(righted))


def faired_normals_deviation(mesh: TriMesh, normals) -> float:
    """Median angle (degrees) between ``normals`` and the area-weighted vertex normals of ``mesh``."""
    n = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(n, axis=1)
    cos = np.einsum("ij,ij->i", n, mesh.area_weighted_normals) / np.where(length > 0, length, np.nan)
    return float(np.nanmedian(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))) if len(n) else 0.0


def _congruence_of_moved_mesh(mesh: TriMesh, settings: AnalysisSettings, progress, cancel):
    """The default congruence of a mesh moved by ``--denoise``: jet-fit normals of the moved vertices,
    the μ rule (or the user's μ) and the Steiner patch of its own noise estimate (:func:`analyze`'s default
    run on it).
    Returns ``(report, initial normals, μ, patch)``."""
    from congviz.core.estimators import jet_fit_curvatures
    from congviz.core.normals import _normalize

    jet, fit = jet_fit_curvatures(mesh, with_residual=True, cancel=cancel)
    e = _normalize(np.array(jet.normal), lambda: vertex_normals(mesh, "area"))
    _, ratio, corr = noise_estimate(mesh, fit)
    noisy = is_noisy(ratio, corr)
    if settings.regularization is not None:  # the user's μ
        mu = float(settings.regularization)
    else:
        mu = NOISY_REGULARIZATION if noisy else CLEAN_REGULARIZATION
    rep = optimize_normals(mesh.vertices, mesh.faces, e, version=settings.normality, regularization=mu,
                           free_boundary=settings.free_boundary or noisy, boundary_mask=mesh.boundary_vertex_mask,
                           max_iterations=settings.max_iterations, progress=progress, cancel=cancel, edges=mesh.edges)
    patch = settings.patch if settings.patch != "auto" else auto_patch(ratio, noisy)
    return rep, e, mu, patch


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
    weights="denoise"``) choose the computation.
    ``progress``/``cancel`` are passed to the optimiser (see :func:`optimize_normals`); ``cancel`` is
    also polled in the jet fit and between blocks of faces of the curvatures, and a cancel anywhere
    raises :class:`congviz.core.linalg.Cancelled` (nothing is returned). Raises
    :class:`congviz.core.io.MeshError` for bad mesh files and :class:`AnalysisError` for bad settings.
    """
    settings = settings_with(settings, **overrides)  # weights: "denoise", "paper,proximity=0.5", a dict, pairs
    t0 = time.perf_counter()
    warnings: list[str] = []
    if isinstance(source, TriMesh):
        mesh, src = source, source.name
    elif hasattr(source, "vertices") and hasattr(source, "faces"):  # a trimesh.Trimesh: repaired like a file
        from congviz.core.io import repair_mesh

        mesh, warnings = repair_mesh(source.vertices, source.faces, name=getattr(source, "name", "") or "")
        src = mesh.name
    elif not isinstance(source, (str, PathLike)):
        raise AnalysisError(f"source must be a mesh file path or a TriMesh (or a trimesh.Trimesh), got "
                            f"{type(source).__name__}")
    else:
        from congviz.core.io import load_mesh

        mesh, warnings = load_mesh(source)
        src = str(source)
    s = unit_scale(mesh)  # a huge or tiny mesh: analysed at unit mean edge length, exactly (core/scale.py)
    if s != 1.0:
        problem = size_problem(mesh.vertices, mean_edge_length(mesh))
        if problem:
            from congviz.core.io import MeshError

            raise MeshError(mesh.name or src or "mesh", problem)
        inner = analyze(mesh.transformed(1.0 / s), settings, progress=progress, cancel=cancel)
        return in_file_units(inner, mesh, s).with_source(src, warnings)
    if settings.normals == "file" and mesh.vertex_normals_file is None:
        raise AnalysisError(f"{mesh.name or src}: the file has no vertex normals (use --normals jet)")
    needs_noise = settings.method == "congruence" and not settings.exact_normality and (
        settings.regularization is None or settings.patch == "auto")
    fit_residual = None
    if settings.normals == "jet" or needs_noise:
        from congviz.core.estimators import jet_fit_curvatures

        jet, fit_residual = jet_fit_curvatures(mesh, with_residual=True, cancel=cancel)
    if settings.normals == "jet":
        from congviz.core.normals import _normalize

        e0 = _normalize(np.array(jet.normal), lambda: vertex_normals(mesh, "area"))
    else:
        e0 = vertex_normals(mesh, settings.normals)
    if is_cancelled(cancel):
        raise Cancelled("analysis cancelled")
    mesh.compute_edges(cancel)  # the edge list: a sort in buckets, polling cancel between them
    if is_cancelled(cancel):
        raise Cancelled("analysis cancelled")
    level, ratio, corr = noise_estimate(mesh, fit_residual) if fit_residual is not None else (float("nan"),) * 3
    noisy = is_noisy(ratio, corr)
    if settings.regularization is not None:
        mu = float(settings.regularization)
    else:
        mu = EXACT_REGULARIZATION if settings.exact_normality else (
            NOISY_REGULARIZATION if noisy else CLEAN_REGULARIZATION)
    patch = settings.patch
    if patch == "auto":
        patch = auto_patch(ratio, noisy, settings.exact_normality, settings.move_vertices)
    # noisy data: the boundary normals are noisy too, and fixed they pin the noise (Fig. 11)
    free_boundary = settings.free_boundary or (noisy and settings.regularization is None
                                               and not settings.exact_normality)
    # exact normality: fixed boundary normals leave 2χ − b < 0 d.o.f. (Sect. 5), so the vertices would
    # have to move ~0.25 edge lengths; freed, they reach r = 0 with far less (docs/tradeoff.md)
    free_boundary = free_boundary or (settings.exact_normality and settings.method == "congruence")
    if noisy and settings.method == "congruence" and not settings.move_vertices:
        warnings.append(noise_warning(mesh.name or src, level, ratio, corr))

    if settings.method != "congruence":
        from congviz.core.estimators import face_curvatures_of, vertex_curvatures

        if settings.method == "jet" and fit_residual is not None:
            vc = jet  # the same fit as the initial normals' (default parameters)
        else:  # one fit: its normals are the result's, its face means the curvatures
            vc = vertex_curvatures(mesh, settings.method, **({"cancel": cancel} if settings.method == "jet" else {}))
        curv = face_curvatures_of(vc, mesh)
        c, n = table1_residuals(mesh.vertices, mesh.faces, vc.normal, settings.normality)
        return Analysis(mesh=mesh, settings=settings, normals_initial=e0, normals=vc.normal, curvatures=curv,
                        residual_c=c, residual_n=n, seconds=time.perf_counter() - t0, warnings=warnings, source=src,
                        residual_c_initial=c, regularization=float("nan"), patch="face", noise_level=level,
                        noise_ratio=ratio, noise_correlation=corr,
                        beta_initial=beta_angles(mesh.vertices, mesh.faces, e0))

    vertices_initial = None
    refit_mu = float("nan")  # μ of the congruence re-estimated on a moved mesh (--denoise on real models)
    flip_reference = e0  # the normals the optimiser started from
    if settings.move_vertices:
        from congviz.core.moving import optimize_mesh_and_normals

        rep = optimize_mesh_and_normals(mesh, e0, version=settings.normality, weights=dict(settings.weights),
                                        free_boundary=settings.free_boundary,
                                        max_iterations=settings.max_iterations, progress=progress, cancel=cancel)
        vertices_initial = np.array(mesh.vertices)
        mesh = mesh.with_vertices(rep.vertices)
        faired = dict(settings.weights).get("normal_fairing", 0.0) > 0.0  # the --denoise recipe
        deviation = faired_normals_deviation(mesh, rep.normals) if faired and not rep.cancelled else 0.0
        if deviation > FAIRED_NORMALS_MAX_DEVIATION:
            # the fairing smoothed the normals across features a few edges wide (real models): the
            # moved vertices are good, their normals are not; the congruence comes from the moved mesh
            rep2, flip_reference, mu, patch = _congruence_of_moved_mesh(mesh, settings, progress, cancel)
            warnings.append(
                f"{mesh.name or src}: the denoised normals left the surface (median {deviation:.0f}° from its "
                f"normals: the fairing smoothed features a few edges wide); the congruence is re-estimated from "
                f"the denoised vertices (jet-fit normals, μ {mu:g}, patch {patch})")
            rep.normals, rep.c, rep.n, rep.cancelled = rep2.normals, rep2.c, rep2.n, rep2.cancelled
            rep.flipped = rep2.flipped  # turned > 90° from the re-estimate's own starting normals
            rep.iterations += rep2.iterations
            rep.converged = rep.converged and rep2.converged
            rep.history = list(rep.history) + list(rep2.history)
            refit_mu = mu
    else:
        rep: OptimizeReport = optimize_normals(
            mesh.vertices, mesh.faces, e0, version=settings.normality, regularization=mu,
            free_boundary=free_boundary, boundary_mask=mesh.boundary_vertex_mask,
            max_iterations=settings.max_iterations, progress=progress, cancel=cancel, edges=mesh.edges,
        )
    if settings.exact_normality and not settings.move_vertices and not rep.cancelled:
        # μ → 0: project the proximity solution onto r = 0 (moving the vertices where the normals can't)
        from congviz.core.optimize import exact_normal_congruence

        ex = exact_normal_congruence(mesh.vertices, mesh.faces, rep.normals, version=settings.normality,
                                     free_boundary=free_boundary, boundary_mask=mesh.boundary_vertex_mask,
                                     cancel=cancel, edges=mesh.edges)
        if ex.cancelled:
            raise Cancelled("analysis cancelled")
        if ex.message:
            warnings.append(f"{mesh.name or src}: {ex.message}")
        rep.normals, rep.flipped = ex.normals, np.einsum("ij,ij->i", ex.normals, e0) < 0.0
        if ex.vertices is not None:
            vertices_initial = np.array(mesh.vertices)
            mesh = mesh.with_vertices(ex.vertices)
        rep.c, rep.n = table1_residuals(mesh.vertices, mesh.faces, rep.normals, settings.normality)
    n_wrong = _unexplained_flips(mesh.faces, flip_reference, rep.normals, rep.flipped) if rep.n_flipped else 0
    if n_wrong:
        warnings.append(f"{mesh.name or src}: {n_wrong} optimised normals flipped (turned more than 90° "
                        f"from the initial normals); version {settings.normality} is unreliable on this mesh")
    if rep.cancelled:  # the caller asked to stop: no curvatures are computed (seconds at 1M faces)
        raise Cancelled("analysis cancelled")
    if not rep.converged and settings.max_iterations > 0:
        n_it = settings.max_iterations
        warnings.append(f"{mesh.name or src}: the optimisation stopped at the iteration cap ({n_it} Gauss-Newton "
                        f"step{'s' if n_it != 1 else ''} per solve) before its convergence test passed; the result is "
                        f"its last accepted step (raise the cap: --max-iterations, Analysis ▸ max iterations)")
    # in blocks of faces with cancel polls between them (congviz.core.facewise)
    beta0 = blockwise_beta_angles(mesh.vertices if vertices_initial is None else vertices_initial, mesh.faces, e0,
                                  cancel=cancel)
    curv = blockwise_face_curvatures(mesh.vertices, mesh.faces, rep.normals, settings.normality, patch,
                                     cancel=cancel)
    c_initial = getattr(rep, "c_initial", None)
    if c_initial is None:
        c_initial = table1_residuals(mesh.vertices if vertices_initial is None else vertices_initial, mesh.faces, e0,
                                     settings.normality)[0]
    return Analysis(
        mesh=mesh, settings=settings, normals_initial=e0, normals=rep.normals, curvatures=curv,
        residual_c=rep.c, residual_n=rep.n, iterations=rep.iterations, seconds=time.perf_counter() - t0,
        converged=rep.converged, cancelled=rep.cancelled, flipped=rep.flipped, history=list(rep.history),
        warnings=warnings, source=src, vertices_initial=vertices_initial, residual_c_initial=float(c_initial),
        regularization=mu if not settings.move_vertices else refit_mu, patch=patch, noise_level=level,
        noise_ratio=ratio, noise_correlation=corr,
        free_boundary=bool(settings.free_boundary if settings.move_vertices else free_boundary),
        beta_initial=beta0,
    )
