"""The Python API validates its settings in one place and returns read-only results (issue 16, item 7)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import congviz
from congviz.core.analysis import Analysis, AnalysisError, AnalysisSettings

ICOSPHERE = Path(__file__).resolve().parents[2] / "assets" / "icosphere.obj"


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"normalty": 2}, "did you mean 'normality'"),
        ({"regularization": "1e-3"}, "regularization must be a number"),
        ({"regularization": -1.0}, "regularization must be a finite number >= 0"),
        ({"weights": {"bogus": 1}}, "unknown weight 'bogus'"),  # checked without move_vertices too
        ({"weights": {"bogus": 1}, "move_vertices": True}, "unknown weight 'bogus'"),
        ({"weights": 3}, "weights must be a preset name"),
        ({"normality": True}, "normality version must be 1, 2 or 3"),
        ({"max_iterations": 2.5}, "max_iterations must be an integer"),
        ({"free_boundary": "yes"}, "free_boundary must be True or False"),
    ],
)
def test_bad_settings_are_one_line_analysis_errors(overrides, message):
    with pytest.raises(AnalysisError, match=message) as info:
        congviz.analyze(ICOSPHERE, **overrides)
    assert "\n" not in str(info.value)


def test_weights_in_any_form_give_the_same_hashable_settings():
    pairs = (("normal_fairing", 0.03), ("proximity", 0.5))
    forms = [dict(pairs), list(pairs), pairs, "normal_fairing=0.03,proximity=0.5"]
    settings = [AnalysisSettings(weights=w) for w in forms]
    assert all(s == settings[0] for s in settings) and len({hash(s) for s in settings}) == 1
    assert settings[0].weights == pairs


def test_results_are_read_only_and_asymmetry_is_a_shortcut():
    r = congviz.analyze(ICOSPHERE)
    for a in (r.normals, r.normals_initial, r.H, r.K, r.dir1, r.beta, r.residual, r.asymmetry):
        assert not a.flags.writeable
    with pytest.raises(ValueError):
        r.H[0] = 0.0
    assert r.asymmetry is r.curvatures.asymmetry


def test_load_recomputes_missing_diagnostics_instead_of_zeros(tmp_path):
    r = congviz.analyze(ICOSPHERE, patch="face")
    path = r.save(tmp_path / "r.npz")
    with np.load(path, allow_pickle=False) as z:
        trimmed = {k: z[k] for k in z.files if k not in ("shape_operator", "frame", "asymmetry")}
    np.savez(tmp_path / "trimmed.npz", **trimmed)
    back = Analysis.load(tmp_path / "trimmed.npz")
    np.testing.assert_allclose(back.curvatures.shape_operator, r.curvatures.shape_operator, atol=1e-12)
    np.testing.assert_allclose(back.asymmetry, r.asymmetry, atol=1e-12)
    assert np.abs(back.curvatures.shape_operator).max() > 0.5  # a unit sphere's Λ ≈ I, not zeros
