"""The window's state without its widgets (:mod:`congviz.app.state`) and what it keeps in the saved
settings (:class:`congviz.app.settings.WindowPreferences`)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from congviz.app.sources import Source


@pytest.fixture
def state(qapp):
    from congviz.app.state import WindowState

    return WindowState()


def _analysis(settings="s"):
    return SimpleNamespace(settings=settings)


def test_results_lines_and_the_last_result(state):
    a, b = Source(key=("file", "a"), label="a"), Source(key=("file", "b"), label="b")
    state.open(a)
    assert state.result_key() is None
    r1 = _analysis("s1")
    assert state.show_result(r1, a.key)  # another mesh than the one shown: the camera is reset
    assert state.result_key() == (a.key, "s1") and state.last == (r1, a, a.key)
    state.lines = "lines of r1"
    assert not state.show_result(r1, a.key) and state.lines == "lines of r1"  # the same result: lines kept
    r2 = _analysis("s2")
    assert not state.show_result(r2, a.key) and state.lines is None  # a new result of the same mesh
    state.open(b)
    assert not state.back_to_last() and state.source is a  # b failed: a's source again, r2 still shown
    state.show_bare_mesh(b.key)
    state.open(b)
    assert state.analysis is None and state.back_to_last()  # nothing on screen: r2 is drawn again
    assert state.analysis is r2 and state.shown_key == a.key and state.source is a


def test_pending_session_dropped_when_another_mesh_opens(state):
    a, b = Source(key=("file", "a"), label="a"), Source(key=("file", "b"), label="b")
    state.pending_session = {"source_key": a.key}
    state.open(a)
    assert state.pending_session is not None and state.busy
    state.open(b)
    assert state.pending_session is None and not state.busy


def test_recent_meshes_kept_newest_first(state):
    from congviz.app.state import MAX_MESHES

    for k in range(MAX_MESHES + 2):
        assert state.remember_mesh(k, f"mesh {k}", [])
    assert not state.remember_mesh(MAX_MESHES + 1, "again", [])
    assert list(state.meshes) == list(range(2, MAX_MESHES + 2))
    assert state.cached_mesh(0) is None and state.cached_mesh(MAX_MESHES + 1) == ("again", [])


def test_selection(state):
    assert not state.clear_selection()
    state.select(7, "report")
    assert state.selected_face == 7 and state.report == "report"
    assert state.clear_selection() and state.selected_face is None and state.report is None


def test_up_axis_choices_per_file(qapp, tmp_path):
    from congviz.app import settings as st

    store = st.SettingsStore(tmp_path / "s.ini")
    prefs = st.WindowPreferences(SimpleNamespace(), store, persist=True)
    assert prefs.up_choice("/m/a.obj") is None
    prefs.remember_up("/m/a.obj", "z")
    prefs.remember_up("/m/b.obj", "x")
    prefs.remember_up("/m/c.obj", "w")  # not an axis: ignored
    again = st.WindowPreferences(SimpleNamespace(), st.SettingsStore(tmp_path / "s.ini"), persist=True)
    assert again.up_choice("/m/a.obj") == "z" and again.up_choice("/m/b.obj") == "x"
    assert again.up_choice("/m/c.obj") is None and again.up_choice(None) is None
    off = st.WindowPreferences(SimpleNamespace(), store, persist=False)
    assert off.up_choice("/m/a.obj") is None  # screenshot runs ignore the user's choices
    store.setValue("up_axes", "not json")
    assert prefs.up_choice("/m/a.obj") is None  # a damaged entry: the file's rule applies


def test_up_axis_choices_are_bounded(qapp, tmp_path, monkeypatch):
    from congviz.app import settings as st

    monkeypatch.setattr(st, "MAX_UP_CHOICES", 3)
    prefs = st.WindowPreferences(SimpleNamespace(), st.SettingsStore(tmp_path / "s.ini"), persist=True)
    for k in range(5):
        prefs.remember_up(f"/m/{k}.obj", "z")
    prefs.remember_up("/m/2.obj", "x")  # chosen again: the newest
    assert [prefs.up_choice(f"/m/{k}.obj") for k in range(5)] == [None, None, "x", "z", "z"]
    prefs.remember_up("/m/5.obj", "z")
    assert prefs.up_choice("/m/3.obj") is None and prefs.up_choice("/m/2.obj") == "x"
