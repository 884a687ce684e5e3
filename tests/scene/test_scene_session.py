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
