"""Compare mode without Qt: the variants, their analyses and one shared colour range.

The variants (:data:`VARIANTS`) are the paper's two normality versions and the two classical
estimators of Fig. 9/10: ``v1`` (Eq. 7), ``v2`` (Eq. 7*), ``jet`` (jet fitting), ``normal-cycles``.
:func:`compare_job` computes them in the app's worker thread (numpy only), one after the other;
``congviz render --session`` uses the same functions to tile a saved comparison.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from congviz.core.analysis import AnalysisSettings, analyze
from congviz.scene.mesh import auto_range, display_quantity

VARIANTS = (("v1", "version 1 (Eq. 7)"), ("v2", "version 2 (Eq. 7*)"), ("jet", "jet fitting"),
            ("normal-cycles", "normal cycles"))
VARIANT_LABELS = dict(VARIANTS)
DEFAULT_VARIANTS = ("v1", "v2", "jet", "normal-cycles")
MAX_VIEWS = 4


def grid_shape(n: int) -> tuple[int, int]:
    """``(columns, rows)`` of ``n`` compare views: 2×2 for four, else one row."""
    cols = 2 if n == 4 else max(n, 1)
    return cols, max(-(-n // cols), 1)


def variant_settings(base: AnalysisSettings, variant: str) -> AnalysisSettings:
    """``base`` with the method / normality version of ``variant``."""
    if variant in ("v1", "v2", "v3"):
        return replace(base, method="congruence", normality=int(variant[1]))
    if variant in ("jet", "normal-cycles"):
        return replace(base, method=variant, move_vertices=False, weights=())
    raise KeyError(f"unknown compare variant {variant!r} (choose {', '.join(VARIANT_LABELS)})")


def compare_job(source, base: AnalysisSettings, variants, loaded=None, known=None):
    """The worker's callable: the analyses of ``variants`` (a list, same order); numpy only.

    ``loaded`` = (mesh, warnings) if the mesh is already loaded; ``known`` maps settings to
    analyses already computed (the window's cache), which are reused.
    """
    known = dict(known or {})

    def run(progress, cancel):
        mesh, warnings = loaded if loaded is not None else source.load()
        out = []
        for i, v in enumerate(variants):
            if cancel.is_set():
                return None
            s = variant_settings(base, v)
            a = known.get(s)
            if a is None:
                progress(("variant", i, len(variants), v))
                a = analyze(mesh, s, cancel=cancel)
                if a.cancelled:
                    return None
                a = a.with_source(source.path or source.label, warnings)
            out.append(a)
        return CompareResult(tuple(variants), tuple(out))

    return run


class CompareResult:
    """The analyses of one comparison (``variants[i]`` ↔ ``analyses[i]``)."""

    cancelled = False

    def __init__(self, variants, analyses):
        self.variants = tuple(variants)
        self.analyses = tuple(analyses)


def compare_options(options, clim) -> list:
    """The views' SceneOptions with the one shared ``clim``; the colour bar says it is shared
    (the view's label above names the method)."""
    return [replace(o, clim=tuple(clim), colorbar_title=f"{o.show}  (shared range)") for o in options]


def shared_range(analyses, q: str, symmetric: bool) -> tuple[float, float]:
    """One colour range for ``q`` over all ``analyses`` (Fig. 9: one scale for every method)."""
    values = [np.asarray(display_quantity(a, q), dtype=float).ravel() for a in analyses]
    values = np.concatenate(values) if values else np.zeros(0)
    return auto_range(values, symmetric=symmetric)
