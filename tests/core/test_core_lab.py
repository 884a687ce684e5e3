"""congviz.core.lab: presets, make-it-normal (exact, minimal, unit), state JSON, lab numbers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from congviz.core import lab
from congviz.core.lab import LabState, LabStateError, make_normal


@pytest.mark.parametrize("name", lab.PRESET_NAMES)
def test_presets_have_their_geometry(name):
    st = LabState.from_preset(name)
    n = lab.lab_numbers(st)
    assert np.allclose(np.linalg.norm(st.e, axis=1), 1.0)
    if name in ("v2-normal", "umbilic", "parabolic"):
        assert abs(n["residuals"]["v2"]) < 1e-12 and n["trihedron_cos"] < 1e-9
    if name == "umbilic":
        assert n["umbilic"] and n["k1"] == pytest.approx(-0.5, rel=1e-12)
    if name == "parabolic":
        assert n["K"] == pytest.approx(0.0, abs=1e-14) and np.isinf(n["prop42"]["expected"][0])
    if name == "hyperbolic":
        assert n["K"] < 0 and n["line_kind"] == "hyperbolic"
    if name == "generic":
        assert abs(n["residuals"]["v2"]) > 1e-3 and n["line_kind"] == "hyperbolic"


@pytest.mark.parametrize("version", [1, 2, 3])
@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_make_normal_exact_unit_and_minimal(version, seed):
    a, e = lab.random_face(seed)
    e = e * np.array([[1.1], [0.9], [1.05]])  # not unit: the result must be
    res = make_normal(a, e, version)
    assert res.converged and res.residual < 1e-13
    assert np.allclose(np.linalg.norm(res.e, axis=1), 1.0, atol=1e-14)
    r = lab.residuals(a, res.e)
    assert abs(r[{1: "v1", 2: "v2", 3: "v3"}[version]]) < 1e-12
    # first-order optimality: no feasible direction decreases |e' − e|² (projected gradient ≈ 0)
    g, J, _ = lab._constraints(a, res.e.ravel(), version)
    grad = (res.e - e).ravel()
    Q, _ = np.linalg.qr(J.T)
    tangential = grad - Q @ (Q.T @ grad)
    assert np.linalg.norm(tangential) < 1e-9 * max(1.0, np.linalg.norm(grad))
    # and nearby feasible points (projected random perturbations) are not closer
    rng = np.random.default_rng(seed)
    for _ in range(5):
        x = res.e.ravel() + 1e-3 * rng.normal(size=9)
        for _ in range(20):
            g, J, _ = lab._constraints(a, x, version)
            x = x - np.linalg.lstsq(J, g, rcond=None)[0]
        assert np.linalg.norm(x - e.ravel()) >= res.change - 1e-9


def test_make_normal_keeps_a_normal_face():
    a, e = lab.preset_face("umbilic")
    for v in (1, 2, 3):
        assert np.allclose(make_normal(a, e, v).e, e, atol=1e-14)


def test_interpolate_vectors_ends():
    a, e = lab.preset_face("generic")
    e1 = make_normal(a, e, 2).e
    assert np.array_equal(lab.interpolate_vectors(e, e1, 0.0), e)
    assert np.array_equal(lab.interpolate_vectors(e, e1, 1.0), e1)
    mid = lab.interpolate_vectors(e, e1, 0.5)
    assert np.allclose(np.linalg.norm(mid, axis=1), 1.0)


def test_state_roundtrip(tmp_path):
    st = LabState.from_preset("hyperbolic", lam=0.7, visible=("planes_P", "monge_cone"),
                              camera={"position": [1, 2, 3], "focal_point": [0, 0, 0], "view_up": [0, 0, 1]})
    p = tmp_path / "s.json"
    lab.save_state(st, p)
    st2 = lab.load_state(p)
    assert np.array_equal(st2.a, st.a) and np.array_equal(st2.e, st.e)
    assert st2.lam == 0.7 and set(st2.visible) == {"planes_P", "monge_cone"} and st2.camera == st.camera
    # a preset alone is enough
    p.write_text(json.dumps({"preset": "random", "seed": 4}))
    assert np.array_equal(lab.load_state(p).a, lab.random_face(4)[0])


@pytest.mark.parametrize("content, message", [
    ("{", "not a JSON file"),
    ('{"preset": "nope"}', "unknown preset"),
    ('{"a": [[0,0,0],[1,0,0],[2,0,0]], "e": [[0,0,1],[0,0,1],[0,0,1]]}', "degenerate"),
    ('{"preset": "generic", "visible": ["planes_P", "x"]}', "unknown visible"),
    ('{"preset": "generic", "normality": 4}', "normality must be"),
    ('{"preset": "generic", "colour": 1}', "unknown key"),
    ('{"a": [[0,0,0]], "e": [[0,0,1]]}', "3×3"),
    ("[]", "not a JSON object"),
])
def test_bad_states_one_line_naming_the_file(tmp_path, content, message):
    p = tmp_path / "bad.json"
    p.write_text(content)
    with pytest.raises(LabStateError) as exc:
        lab.load_state(p)
    text = str(exc.value)
    assert str(p) in text and message in text and "\n" not in text
