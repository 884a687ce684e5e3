"""The app never dies and never loses a file: the global exception hook, the app's
writers under injected disk-full / permission failures, bad sessions, failed opens not remembered,
cancel right after a change, line-tracing status after a cancel, the byte-bounded result cache."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from app_helpers import wait_analysis, write_obj
from faults import assert_untouched

pytestmark = pytest.mark.gui
OLD = b"an old file the user cares about\n"
SHOTS = Path(os.environ.get("CONGVIZ_TEST_SHOTS", "/tmp/congviz_test_shots"))


@pytest.fixture
def hook(tmp_path, monkeypatch):
    from congviz.app.errors import install_exception_hook, uninstall_exception_hook

    monkeypatch.setenv("CONGVIZ_LOG", str(tmp_path / "congviz.log"))
    h = install_exception_hook()
    yield h
    if h.dialog is not None:
        h.dialog.close()
    uninstall_exception_hook()


@pytest.mark.qt_no_exception_capture
def test_exception_in_a_slot_shows_a_dialog_and_the_window_survives(qtbot, window, torus_obj, hook, tmp_path):
    from qtpy.QtCore import QTimer
    from qtpy.QtWidgets import QApplication

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    before = window.shown_clim
    hist = window.display_panel.histogram
    real = hist.set_data
    calls = {"n": 0}

    def broken(*args, **kwargs):  # a bug in a slot, once
        calls["n"] += 1
        if calls["n"] == 1:
            raise ValueError("supplied range of [-inf, inf] is not finite")
        return real(*args, **kwargs)

    hist.set_data = broken
    window.display_panel.rangeEdited.emit(-0.5, 0.75)  # a real signal → MainWindow.set_user_range
    qtbot.waitUntil(lambda: hook.dialog is not None and hook.dialog.isVisible(), timeout=5000)
    assert window.isVisible() and not window.viewport.closed
    assert hook.errors == ["ValueError: supplied range of [-inf, inf] is not finite"]
    # back to the last good state: the range before the failed change, redrawn
    assert window.shown_clim == before and "H" not in window.colours.user
    details = hook.dialog.copy_details()
    assert "Traceback" in details and "set_user_range" in details
    assert QApplication.clipboard().text() == details
    log = (tmp_path / "congviz.log").read_text()
    assert "supplied range" in log and "Traceback" in log
    SHOTS.mkdir(parents=True, exist_ok=True)
    qtbot.wait(100)
    hook.dialog.grab().save(str(SHOTS / "error_dialog.png"))
    assert not hook.dialog.details.isVisible()
    hook.dialog._toggle()
    qtbot.wait(100)
    assert hook.dialog.details.isVisible()
    hook.dialog.grab().save(str(SHOTS / "error_dialog_details.png"))
    # the app goes on: more changes work, a timer-driven error is caught as well
    window.set_user_range(-0.25, 0.25)
    assert window.shown_clim == (-0.25, 0.25)
    QTimer.singleShot(0, lambda: 1 / 0)
    qtbot.waitUntil(lambda: len(hook.errors) == 2, timeout=5000)
    assert hook.dialog.count == 2 and "2 errors" in hook.dialog.message.text()
    window.set_quantity("K")
    assert window.quantity() == "K" and window.analysis is not None


def test_reported_crashes_are_handled(qtbot, window, tmp_path, dialogs):
    """Inputs that once crashed the app: a range 0 … 1e308 typed in the Display panel, λ = 1e308."""
    from congviz.core.surfaces import icosphere_mesh

    window.open_path(write_obj(tmp_path / "ico.obj", icosphere_mesh(2)))
    wait_analysis(qtbot, window)
    shown = window.shown_clim
    dp = window.display_panel
    dp.lo.setText("0")
    dp.hi.setText("1e308")
    dp._typed()
    assert window.shown_clim == shown and "not used" in window.statusBar().currentMessage()
    window.set_user_range(-1e308, 1e308)
    window._range_dragged(-1e308, 1e308)
    assert window.shown_clim == shown
    assert window.select_face(3)
    window.inspector_panel.set_lam(1e308)
    assert window.inspector_panel.lam() == pytest.approx(window.report.lam_max)
    window.inspector_panel.set_lam(float("-inf"))
    window.inspector_panel.set_lam(float("nan"))
    assert not dialogs


# ------------------------------------------------------------------------------------ writers
def _shot_writer(win, path):
    return win.files.save_window_screenshot(path)


@pytest.mark.parametrize("fault", ["ENOSPC", "EACCES"])
def test_app_writers_keep_the_old_file(qtbot, window, torus_obj, tmp_path, dialogs, write_fault, fault):
    from congviz.core.atomic import OutputError

    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.overlay_panel.set_lines_kind("principal")
    qtbot.waitUntil(lambda: window.lines is not None and not window.busy, timeout=60000)
    out = tmp_path / "out"
    out.mkdir()
    writers = {
        "r.npz": window.files.save_results, "r.ply": window.files.save_results, "l.vtp": window.files.export_lines,
        "s.png": lambda p: window.files.export_screenshot(p, (200, 150)), "s.congviz.json": window.files.save_session,
    }
    write_fault.inject(fault)
    for name, write in writers.items():
        target = out / name
        target.write_bytes(OLD)
        n = len(dialogs)
        assert write(target) is False
        assert len(dialogs) == n + 1
        msg = dialogs[-1][1]
        assert msg.startswith(f"{target}: cannot write:") and fault in msg and "\n" not in msg, msg
        assert_untouched(out, target, OLD)
    target = out / "w.png"
    target.write_bytes(OLD)
    with pytest.raises(OutputError, match=fault):
        window.files.save_window_screenshot(target)
    assert_untouched(out, target, OLD)


def test_app_writers_write(qtbot, window, torus_obj, tmp_path):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    for name, write in (("r.npz", window.files.save_results), ("s.png", window.files.export_screenshot),
                        ("s.json", window.files.save_session), ("w.png", window.files.save_window_screenshot)):
        target = tmp_path / name
        target.write_bytes(OLD)
        assert write(target)
        assert target.read_bytes() != OLD and target.stat().st_size > 100
        assert_untouched(tmp_path, target, target.read_bytes())


# ------------------------------------------------------------------------------------ sessions
BAD_SESSIONS = [
    ({"user_ranges": {"H": [-1e308, 1e308]}}, "user_ranges.H"),
    ({"locked_ranges": {"K": [-1e308, 1e308]}}, "locked_ranges.K"),
    ({"inspector": {"face": 3, "lambda": 1e308}}, "inspector.lambda"),
    ({"overlays": {"density": 0}}, "overlays.density"),
    ({"overlays": {"density": -5}}, "overlays.density"),
    ({"overlays": {"density": 2**31}}, "overlays.density"),
    ({"overlays": {"t_slider": 2**31}}, "overlays.t_slider"),
    ({"settings": {"move_vertices": True, "weights": {"no_such_weight": 1.0}}}, "settings.weights"),
]


def _session(tmp_path, mesh, extra) -> Path:
    d = {"format": "congviz-session", "version": 1, "mesh": {"path": str(mesh)}, **extra}
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    return p


@pytest.mark.parametrize("extra, where", BAD_SESSIONS)
def test_bad_session_values_are_one_line_errors(qtbot, window, torus_obj, tmp_path, dialogs, extra, where):
    p = _session(tmp_path, torus_obj, extra)
    assert not window.files.open_session(p)
    assert dialogs and dialogs[-1][1].startswith(f"{p}: {where}") and "\n" not in dialogs[-1][1]
    assert window.source is None and not window.busy


def test_huge_numbers_and_deep_nesting(tmp_path):
    from congviz.scene.session import SessionError, read_session

    p = tmp_path / "s.json"
    for text, words in (
        ('{"format": "congviz-session", "version": 1, "mesh": {"sample": "torus"}, "overlays": {"t_slider": 1'
         + "0" * 400 + "}}", "overlays.t_slider"),
        ("[" * 200000 + "]" * 200000, "nested 200000 deep"),
        ('{"a": "' + "[" * 100 + '", "format": 1}', "not a congviz session"),  # brackets in strings do not count
        ('{"format": "congviz-session", "version": 1, "mesh": {"sample": "torus"}, "inspector": {"lambda": NaN}}',
         "NaN"),
    ):
        p.write_text(text)
        with pytest.raises(SessionError, match=words):
            read_session(p)
    p.write_bytes(b" " * (5 * 1024 * 1024))
    with pytest.raises(SessionError, match="too big"):
        read_session(p)
    os.mkfifo(tmp_path / "fifo.json")
    with pytest.raises(SessionError, match="not a regular file"):  # no hang on a pipe
        read_session(tmp_path / "fifo.json")


@pytest.mark.slow
@pytest.mark.parametrize("extra", [e for e, _ in BAD_SESSIONS[:1]] + [BAD_SESSIONS[-1][0]])
def test_view_and_render_bad_session_exit_2_no_hang(tmp_path, torus_obj, extra):
    if not os.environ.get("DISPLAY"):
        pytest.skip("no DISPLAY (pytest-xvfb not active)")
    p = _session(tmp_path, torus_obj, extra)
    for args in (["view", "--session", str(p), "--screenshot", str(tmp_path / "v.png")],
                 ["render", "--session", str(p), "--out", str(tmp_path / "r.png")]):
        r = subprocess.run([sys.executable, "-m", "congviz", *args], capture_output=True, text=True, timeout=60,
                           env=dict(os.environ, CONGVIZ_SCREENSHOT_TIMEOUT="50"))
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 2 and len(lines) == 1 and "bad.json" in lines[0], r.stderr
        assert "Traceback" not in r.stderr


@pytest.mark.slow
def test_screenshot_error_before_the_event_loop_does_not_hang(tmp_path, monkeypatch):
    """A failure while the session is applied (before ``app.exec_()``) still ends the run, exit 2."""
    if not os.environ.get("DISPLAY"):
        pytest.skip("no DISPLAY (pytest-xvfb not active)")
    script = (
        "import sys; from congviz.app.window import MainWindow as W\n"
        "def boom(self, path): raise RuntimeError('broken while opening')\n"
        "W.open_path = boom\n"
        "from congviz.cli import main; sys.exit(main(sys.argv[1:]))\n"
    )
    mesh = Path(__file__).resolve().parents[2] / "assets" / "icosphere.obj"
    env = dict(os.environ, CONGVIZ_SCREENSHOT_TIMEOUT="50")
    r = subprocess.run([sys.executable, "-c", script, "view", str(mesh), "--screenshot", str(tmp_path / "x.png")],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 2, r.stderr
    err = [ln for ln in r.stderr.strip().splitlines() if ln.startswith("congviz: error")]
    assert err == ["congviz: error: unexpected error: RuntimeError: broken while opening"], r.stderr


# ------------------------------------------------------------------------------------ opening
def test_failed_open_is_not_remembered(qtbot, window, qsettings, torus_obj, tmp_path, dialogs):
    bad = tmp_path / "garbage.obj"
    bad.write_text("this is not a mesh\n")
    window.open_path(bad)
    qtbot.waitUntil(lambda: not window.busy and bool(dialogs), timeout=30000)
    assert "garbage.obj" in dialogs[-1][1]
    assert str(bad) not in window.prefs.recent() and window.qsettings.value("last_mesh", "") != str(bad)
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    assert window.prefs.recent()[0] == torus_obj and window.qsettings.value("last_mesh") == torus_obj
    from congviz.app.settings import SettingsStore

    assert SettingsStore(qsettings.fileName()).value("last_mesh") == torus_obj  # on disk already (a crash keeps it)
    window.open_path(bad)
    qtbot.waitUntil(lambda: not window.busy and len(dialogs) == 2, timeout=30000)
    assert window.qsettings.value("last_mesh") == torus_obj and str(bad) not in window.prefs.recent()
    assert window.source.path is not None and Path(window.source.path).name == "torus.obj"  # the last good one
    from congviz.core.surfaces import icosphere_mesh

    other = write_obj(tmp_path / "other.obj", icosphere_mesh(1))
    window.open_path(other)
    wait_analysis(qtbot, window)
    assert window.prefs.recent()[:2] == [other, torus_obj]
    window.open_path(torus_obj)  # loaded before: back to the top at once
    assert window.prefs.recent()[:2] == [torus_obj, other]


# ------------------------------------------------------------------------------------ small items
def test_cancel_right_after_a_change_stops_the_pending_run(qtbot, window, torus_obj):
    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    started = []
    window.jobs.started.connect(started.append)
    sp = window.settings_panel
    sp.max_iterations.setValue(sp.max_iterations.value() + 1)  # debounced run, 150 ms
    assert window._debounce.isActive()
    window.cancel()
    qtbot.wait(400)
    assert started == [] and window.analysis is a and not window.busy
    assert sp.status.text() == "cancelled; the previous result is kept"


def test_cancel_without_an_earlier_result_says_so(qtbot, window, slow_obj):
    from congviz.core.analysis import AnalysisSettings

    window.settings_panel.set_settings(AnalysisSettings(normality=1, regularization=0.0, max_iterations=200))
    window.open_path(slow_obj)
    qtbot.waitUntil(lambda: window.jobs.busy, timeout=10000)
    window.cancel()
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)
    assert window.settings_panel.status.text() == "cancelled"


@pytest.mark.slow
def test_lines_status_after_cancelling_tracing(qtbot, window, slow_obj):
    window.open_path(slow_obj)
    wait_analysis(qtbot, window, timeout=120000)
    window.overlay_panel.density.setValue(200)
    window.overlay_panel.set_lines_kind("principal")
    assert window.overlay_panel.lines_status.text() == "tracing lines…"
    window.cancel()
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)
    assert window.overlay_panel.lines_status.text() in ("lines cancelled",) or window.lines is not None
    assert window.overlay_panel.lines_status.text() != "tracing lines…"


def test_result_cache_is_bounded_in_bytes(qtbot):
    from congviz.app.worker import JobQueue, result_nbytes

    class R:
        def __init__(self, mb):
            self.a = np.zeros(mb * 1024 * 1024 // 8)
            self.view = self.a[::2]  # a view: counted once
            self.meta = {"b": np.zeros(1024, np.uint8)}

    assert result_nbytes(R(1)) == 1024 * 1024 + 1024
    q = JobQueue(cache_size=16, cache_bytes=10 * 1024 * 1024)
    for i in range(8):
        with qtbot.waitSignal(q.finished, timeout=10000):
            q.submit(i, lambda p, c: R(3))
        qtbot.waitUntil(lambda: not q.busy, timeout=5000)
    assert len(q._cache) == 3 and q.cache_nbytes <= 10 * 1024 * 1024  # 3 × 3 MiB, not 8
    assert list(q._cache) == [5, 6, 7]
    with qtbot.waitSignal(q.finished, timeout=10000):
        q.submit("big", lambda p, c: R(40))  # bigger than the budget: kept alone
    qtbot.waitUntil(lambda: not q.busy, timeout=5000)
    assert list(q._cache) == ["big"]
    q.shutdown()


@pytest.mark.slow
def test_huge_coordinates_in_compare_mode(qtbot, window, tmp_path, dialogs):
    """A sphere scaled by 1e150 (LinAlgError in a compare-mode slot before): no exception escapes."""
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import icosphere_mesh

    m = icosphere_mesh(2)
    window.open_path(write_obj(tmp_path / "huge.obj", TriMesh(m.vertices * 1e150, m.faces)))
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)
    if window.analysis is None:  # refused with a message: fine too
        assert dialogs
        return
    window.select_face(3)
    window.set_compare_mode(True)
    qtbot.waitUntil(lambda: not window.busy, timeout=120000)
    window.select_face(4)
    window.set_quantity("K")
    window.set_compare_mode(False)
    assert window.isVisible()


@pytest.mark.parametrize("values, clim", [
    (np.full(100, 1e3), (1e3 - 1e-12, 1e3 + 1e-12)),  # numpy cannot make 64 bins in this range (found by the monkey)
    (np.full(100, 0.0), (-1e-300, 1e-300)),
    (np.array([]), (0.0, 1.0)),
    (np.full(100, 1e300), (1e300, 1e300)),
    (np.array([0.0, 1.0]), (-1e308, 1e308)),
])
def test_histogram_never_raises(qtbot, values, clim):
    from congviz.app.histogram import HistogramWidget

    h = HistogramWidget()
    qtbot.addWidget(h)
    h.set_data(values, clim, "coolwarm", symmetric=False)
    a, b = h._axis
    assert np.isfinite([a, b]).all() and b > a and h._counts.sum() in (0, values.size)
    h.resize(260, 100)
    h.repaint()


def test_invalid_panel_settings_do_not_escape(qtbot, window, torus_obj, tmp_path, dialogs):
    """Found by the monkey: Save session and Denoise with a regularisation that is not a number."""
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.settings_panel.regularization.setText("abc")
    target = tmp_path / "s.json"
    assert window.files.save_session(target) is False and not target.exists()
    assert "not saved" in dialogs[-1][1] and "not a number" in dialogs[-1][1]
    window.denoise()
    assert "not a number" in dialogs[-1][1]


def test_histogram_reuses_its_spread_and_counts_for_the_same_values(qtbot, monkeypatch):
    """A colour-map change or a range inside the values' spread re-uses the percentiles and the counts
    (~25 ms at 225k faces each); new values, or a range that widens the axis, recompute them."""
    from congviz.app import histogram as hmod

    calls = {"percentile": 0, "histogram": 0}
    real_p, real_h = np.percentile, np.histogram

    def counting(name, real):
        def f(*a, **k):
            calls[name] += 1
            return real(*a, **k)
        return f

    monkeypatch.setattr(hmod.np, "percentile", counting("percentile", real_p))
    monkeypatch.setattr(hmod.np, "histogram", counting("histogram", real_h))
    h = hmod.HistogramWidget()
    qtbot.addWidget(h)
    v = np.random.default_rng(0).normal(size=5000)
    h.set_data(v, (-1.0, 1.0), "coolwarm")
    counts = h._counts.copy()
    assert calls == {"percentile": 1, "histogram": 1}
    h.set_data(v, (-1.0, 1.0), "viridis")  # another colour map
    h.set_data(v, (-1.5, 1.5), "viridis")  # a range inside the 0.5-99.5 % spread: the same axis
    assert calls == {"percentile": 1, "histogram": 1} and np.array_equal(h._counts, counts)
    h.set_data(v, (-10.0, 10.0), "viridis")  # a wider range: a wider axis, new counts
    assert calls == {"percentile": 1, "histogram": 2} and h._counts.sum() == v.size
    w = v * 2.0
    h.set_data(w, (-10.0, 10.0), "viridis")  # new values
    assert calls == {"percentile": 2, "histogram": 3}
    lo, hi = real_p(w, [0.5, 99.5])
    assert h._axis[0] < lo and h._axis[1] > hi and h._counts.sum() == w.size
