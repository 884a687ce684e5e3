"""Property test: a valid session file mutated at random (values replaced by other JSON values,
huge and non-finite numbers, keys dropped or added, objects nested) gives ``congviz render
--session`` exit 0, or exit 2 with one line on stderr: never a traceback, never a hang."""

from __future__ import annotations

import copy
import json
import time

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from congviz.cli import main

#: No single example may take longer than this (seconds; an 80-face mesh, 64×48 pixels).
LIMIT = 30.0


def base_session(mesh_path: str) -> dict:
    return {
        "format": "congviz-session", "version": 1,
        "mesh": {"path": mesh_path, "relative": None, "sha256": None},
        "settings": {"normality": 2, "normals": "area", "regularization": 1e-3, "free_boundary": False,
                     "method": "congruence", "max_iterations": 10, "move_vertices": False, "weights": {}},
        "quantity": "H",
        "cmaps": {"H": "coolwarm"}, "symmetric": {"H": True},
        "user_ranges": {"K": [-1.0, 2.0]}, "locked_ranges": {},
        "overlays": {"edges": True, "normals": False, "crosses": False, "offset": False, "t_slider": 100,
                     "lines": "principal", "density": 10},
        "inspector": {"face": 3, "lambda": 0.1, "diagnostics": ["lines", "focal_points"], "extent": 0.0,
                      "see_through": False},
        "compare": {"enabled": False, "variants": ["v1", "v2"]},
        "camera": {"position": [5.0, 5.0, 5.0], "focal_point": [0.0, 0.0, 0.0], "view_up": [0.0, 0.0, 1.0],
                   "view_angle": 30.0},
        "viewport_size": [64, 48], "window_size": [800, 600],
    }


def _paths(d, prefix=()):
    yield prefix
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _paths(v, (*prefix, i))


_numbers = st.one_of(
    st.integers(-(2**70), 2**70), st.sampled_from([0, -1, 1, 2**31, 2**63, 10**400, -5, 200, 201, 1000, 1001]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 1e-320, 1e150, 0.0, -0.0]),
)
#: Values at and just beyond the schema's bounds (valid ones reach the code that applies them).
_edges = st.sampled_from([1000, -1000, 1001, 5, 4, 200, 201, 1e300, -1e300, 1e-300, 16, 16384, 15, 0.5, 179.999,
                          180, 2**31 - 1, 0, 1, 2, 3, 999, 1e12])
_json = st.recursive(
    st.one_of(st.none(), st.booleans(), _numbers, st.text(max_size=12),
              st.sampled_from(["H", "K", "principal", "v1", "jet", "coolwarm", "bogus", "", "area"])),
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=8,
)
_mutation = st.tuples(st.sampled_from(["replace", "delete", "add", "wrap", "edge", "edge"]), st.integers(0, 10**6),
                      st.one_of(_json, _edges), st.text(max_size=8))


def _get(d, path):
    for k in path:
        d = d[k]
    return d


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def mutate(d: dict, steps) -> dict:
    d = copy.deepcopy(d)
    for kind, pick, value, key in steps:
        paths = [p for p in _paths(d) if p]
        if kind == "edge":  # only numeric leaves, and only bound values
            paths = [p for p in paths if _is_number(_get(d, p))]
            value = value if _is_number(value) else 0
            kind = "replace"
        if not paths:
            break
        path = paths[pick % len(paths)]
        parent = d
        for k in path[:-1]:
            parent = parent[k]
        last = path[-1]
        if kind == "replace":
            parent[last] = value
        elif kind == "delete":
            del parent[last]
        elif kind == "add" and isinstance(parent[last], dict):
            parent[last][key] = value
        elif kind == "wrap":
            parent[last] = [parent[last]] if pick % 2 else {"x": parent[last]}
    return d


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory):
    from app_helpers import write_obj

    from congviz.core.surfaces import icosphere_mesh

    return write_obj(tmp_path_factory.mktemp("fuzz") / "ico.obj", icosphere_mesh(1))


def _render(path, out, capsys) -> tuple[int, str]:
    t0 = time.perf_counter()
    code = main(["render", "--session", str(path), "--out", str(out), "--size", "64x48", "--quiet"])
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert elapsed < LIMIT, f"took {elapsed:.1f} s"
    return code, err


def test_the_base_session_renders(mesh_file, tmp_path, capsys):
    p = tmp_path / "s.json"
    p.write_text(json.dumps(base_session(mesh_file)))
    code, err = _render(p, tmp_path / "s.png", capsys)
    assert code == 0, err


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                   HealthCheck.too_slow])
@pytest.mark.slow
@given(steps=st.lists(_mutation, min_size=1, max_size=4))
def test_mutated_session_exit_0_or_one_line_exit_2(mesh_file, tmp_path, capsys, steps):
    data = mutate(base_session(mesh_file), steps)
    p = tmp_path / "s.json"
    try:
        p.write_text(json.dumps(data))
    except (ValueError, RecursionError):  # not representable as JSON at all
        return
    code, err = _render(p, tmp_path / "s.png", capsys)
    errors = [ln for ln in err.strip().splitlines() if not ln.startswith("warning:")]
    event(f"exit {code}")
    assert "Traceback" not in err
    if code == 0:
        assert errors == [], err
    else:
        assert code == 2 and len(errors) == 1 and errors[0].startswith("congviz: error:"), (code, err, data)


@pytest.mark.gui
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                  HealthCheck.too_slow])
@pytest.mark.slow
@given(steps=st.lists(_mutation, min_size=1, max_size=3))
def test_mutated_session_in_the_app(qtbot, window, dialogs, mesh_file, tmp_path, steps):
    """The same mutations opened in the window (File ▸ Open session): a one-line error dialog or
    the session on screen; no exception in any slot (pytest-qt fails the test on one), no hang."""
    data = mutate(base_session(mesh_file), steps)
    p = tmp_path / "s.json"
    try:
        p.write_text(json.dumps(data))
    except (ValueError, RecursionError):
        return
    n = len(dialogs)
    t0 = time.perf_counter()
    ok = window.files.open_session(p)
    qtbot.waitUntil(lambda: not window.busy, timeout=int(LIMIT * 1000))
    assert time.perf_counter() - t0 < LIMIT
    if not ok:
        assert len(dialogs) == n + 1 and "\n" not in dialogs[-1][1]
    event("opened" if ok else "refused")
