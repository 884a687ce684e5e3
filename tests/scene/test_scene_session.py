"""A session error names the path to the bad value on one line, whatever the keys contain."""

from __future__ import annotations

import pytest

from congviz.scene.session import SessionError, validate_schema


@pytest.mark.parametrize("key", ["\r", "a\nb", "x" * 500])
def test_error_path_with_odd_keys_is_one_short_line(key):
    d = {"version": 1, "mesh": {"sample": "torus"}, "settings": {"weights": {key: None}}}
    with pytest.raises(SessionError) as info:
        validate_schema(d)
    msg = str(info.value)
    assert "\n" not in msg and "\r" not in msg
    assert msg.startswith("settings.weights.")
    assert len(msg) < 300


def _session(**parts):
    return {"format": "congviz-session", "version": 1, "mesh": {"sample": "torus"}, **parts}


@pytest.mark.parametrize("parts, words", [
    ({"mesh": {}}, "mesh: expected a path or a sample"),
    ({"user_ranges": {"H": [1, 1]}}, "user_ranges.H: high must be above low"),
    ({"locked_ranges": {"K": [-1e300, 1e300]}}, "locked_ranges.K: the range is wider"),
    ({"camera": {"position": [1, 2, 3], "focal_point": [1, 2, 3], "view_up": [0, 0, 1]}}, "coincide"),
    ({"camera": {"position": [1, 0, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 0]}}, "view_up: must not"),
    ({"viewport_size": [8192, 8192]}, "viewport_size:"),
])
def test_rules_across_fields(parts, words):
    """What the schema cannot say (one field against another) is checked after it."""
    from congviz.scene.session import check_session

    validate_schema(_session(**parts))  # each of these passes the schema
    with pytest.raises(SessionError, match=words):
        check_session(_session(**parts))


def test_defaults_are_filled_in():
    from congviz.scene.session import check_session

    d = check_session(_session(overlays={"edges": True}, inspector={"face": 2}))
    assert d["overlays"] == {"edges": True, "normals": False, "crosses": False, "offset": False,
                             "t_slider": 100, "lines": "", "density": 30}
    assert d["inspector"]["face"] == 2 and d["inspector"]["lambda"] == 0.0 and d["quantity"] == "H"
    assert d["compare"]["variants"] == ["v1", "v2", "jet", "normal-cycles"]


@pytest.mark.parametrize("text, words", [
    ('{"position": [1, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 1]}', "camera.position"),
    ('{"position": [1, 0, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 1], "view_angle": 180}',
     "camera.view_angle"),
    ('{"position": [1, 0, 0], "focal_point": [0, 0, 0]}', "view_up"),
])
def test_pasted_camera_is_checked_by_the_same_schema(text, words):
    from congviz.scene.session import camera_from_text

    with pytest.raises(SessionError, match=words):
        camera_from_text(text)
