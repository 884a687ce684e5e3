"""Analysis settings: every choice that determines a result, what each accepts (:data:`SETTINGS`, the one
declaration the API, the session schema, the app and the CLI use) and their checks."""

from __future__ import annotations

import difflib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace

import numpy as np

from congviz.core.curvature import PATCHES
from congviz.core.normals import METHODS as NORMAL_METHODS

CURVATURE_METHODS = ("congruence", "jet", "normal-cycles")
PATCH_CHOICES = ("auto",) + PATCHES


class AnalysisError(Exception):
    """A problem with the analysis request or a result file (one line, user-facing)."""


def resolved_weights(settings) -> dict[str, float]:
    """The joint optimisation's weights of ``settings``, every weight named (the presets' defaults filled in)."""
    # moving (SciPy's sparse solvers) loads where weights are read, here and below: the settings
    # themselves stay light, the CLI builds its options from SETTINGS before it knows the command's needs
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
class SettingSpec:
    """What one setting of :class:`AnalysisSettings` accepts: the one declaration the API's checks,
    the session schema, the app's widgets and the CLI's options are built from."""

    kind: str  # "bool", "int", "float", "choice" or "weights"
    help: str
    choices: tuple = ()
    minimum: float | None = None
    maximum: float | None = None
    #: ``None`` is a value (the rule decides): only ``regularization``
    nullable: bool = False

    #: how messages name the setting (default: its name)
    label: str = ""

    def check(self, name: str, value):
        """``value`` if it fits (:class:`AnalysisError` naming the setting otherwise)."""
        label = self.label or name
        if value is None and self.nullable:
            return value
        if self.kind == "bool":
            if not isinstance(value, (bool, np.bool_)):
                raise AnalysisError(f"{label} must be True or False, got {value!r}")
        elif self.kind == "choice" and isinstance(self.choices[0], str):
            if not isinstance(value, str):
                raise AnalysisError(f"{label} must be a string, got {value!r}")
            if value not in self.choices:
                raise AnalysisError(f"unknown {label} {value!r} (choose {', '.join(self.choices)})")
        elif self.kind == "choice":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value not in self.choices:
                *first, last = map(str, self.choices)
                raise AnalysisError(f"{label} must be {', '.join(first)} or {last}, got {value!r}")
        elif self.kind == "int":
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not (
                    self.minimum <= value <= self.maximum):
                raise AnalysisError(f"{label} must be an integer from {self.minimum:g} to {self.maximum:g}, "
                                    f"got {value!r}")
        elif self.kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float, np.number)):
                raise AnalysisError(f"{label} must be a number{' (or None for the rule)' if self.nullable else ''}, "
                                    f"got {value!r}")
            if not (np.isfinite(value) and value >= self.minimum):
                raise AnalysisError(f"{label} must be a finite number >= {self.minimum:g}, got {value!r}")
        return value  # weights: checked by _weight_pairs

    def json_schema(self) -> dict:
        """The JSON-schema fragment of the setting (session files; ``weights`` are the caller's)."""
        if self.kind == "bool":
            schema = {"type": "boolean"}
        elif self.kind == "choice":
            schema = {"enum": list(self.choices)}
        elif self.kind == "int":
            schema = {"type": "integer", "minimum": self.minimum, "maximum": self.maximum}
        elif self.kind == "float":
            schema = {"type": "number", "minimum": self.minimum}
        else:
            schema = {"type": "object"}
        return {"anyOf": [schema, {"type": "null"}]} if self.nullable else schema


#: Every setting's kind, range or choices and one line of help, in field order.
SETTINGS = {
    "normality": SettingSpec("choice", "normality version: 1 (Eq. 7), 2 (Eq. 7*) or 3 (Eq. 11)", choices=(1, 2, 3),
                             label="normality version"),
    "normals": SettingSpec("choice", "initial vertex normals", choices=NORMAL_METHODS),
    "regularization": SettingSpec("float", "proximity weight μ at unit mean edge length (None: the noise rule)",
                                  minimum=0.0, nullable=True),
    "free_boundary": SettingSpec("bool", "optimise the boundary normals too"),
    "method": SettingSpec("choice", "curvature method", choices=CURVATURE_METHODS),
    "max_iterations": SettingSpec("int", "Gauss-Newton steps per solve (0: the initial normals as they are)",
                                  minimum=0, maximum=1000),
    "move_vertices": SettingSpec("bool", "optimise the vertices with the normals (Sect. 5)"),
    "weights": SettingSpec("weights", "weights of the joint optimisation (a preset and NAME=VALUE items)"),
    "patch": SettingSpec("choice", "Steiner patch of the face curvatures", choices=PATCH_CHOICES),
    "exact_normality": SettingSpec("bool", "the paper's normal congruence (μ → 0, patch face)"),
}


@dataclass(frozen=True)
class AnalysisSettings:
    """Everything that determines a result (hashable: the app caches results by it). What each
    setting accepts is :data:`SETTINGS`."""

    normality: int = 2
    normals: str = "jet"
    #: proximity μ at unit mean edge length; ``None``: the noise rule (:mod:`congviz.core.policy`)
    regularization: float | None = None
    free_boundary: bool = False
    method: str = "congruence"
    max_iterations: int = 30
    move_vertices: bool = False
    weights: tuple[tuple[str, float], ...] = ()
    #: Steiner patch of the face curvatures: "face" (Eq. 13 per face), "edges", "star", "vertex", "curved", or
    #: "ring2"-"ring4", or "auto" (:func:`congviz.core.policy.default_treatment`: by the noise level,
    #: "ring3" with moving vertices, "face" with exact_normality)
    patch: str = "auto"
    #: the paper's normal congruence: μ = EXACT_REGULARIZATION (unless regularization is given), patch "face"
    exact_normality: bool = False

    def __post_init__(self):
        """Check every field against :data:`SETTINGS` (one-line :class:`AnalysisError`) and normalise
        ``weights`` (a preset string, a mapping or ``(name, value)`` pairs) to sorted pairs."""
        for name, spec in SETTINGS.items():
            spec.check(name, getattr(self, name))
        object.__setattr__(self, "weights", _weight_pairs(self.weights))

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


def denoise_settings(settings: AnalysisSettings | None = None, weights: str = "") -> AnalysisSettings:
    """``--denoise`` / Analysis ▸ Denoise: move the vertices with the ``denoise`` weights (items of
    ``weights`` override them) and free the boundary normals (they are noisy data too)."""
    settings = settings or AnalysisSettings()
    spec = "denoise" + ("," + weights if weights else "")
    if weights and any(w.strip() in ("paper", "weak-proximity") for w in weights.split(",")):
        spec = weights
    return replace(settings, move_vertices=True, free_boundary=True, weights=parse_weights(spec))
