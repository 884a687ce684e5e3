"""The desktop app driven through a real window (pytest-qt under Xvfb)."""

from __future__ import annotations

import numpy as np
import pytest
from app_helpers import wait_analysis, write_obj

pytestmark = pytest.mark.gui


def _png_colors(path) -> int:
    from qtpy.QtGui import QImage

    img = QImage(str(path))
    assert not img.isNull()
    img = img.convertToFormat(QImage.Format.Format_RGB32)
    ptr = img.constBits()
    if hasattr(ptr, "setsize"):  # PyQt5: a sip.voidptr; PySide6: already a memoryview
        ptr.setsize(img.sizeInBytes())
    arr = np.frombuffer(bytes(ptr), np.uint8).reshape(img.height(), img.bytesPerLine() // 4, 4)
    return len(np.unique(arr[:, : img.width(), :3].reshape(-1, 3), axis=0))


def test_open_run_and_status(qtbot, window, sphere_obj, dialogs):
    window.open_path(sphere_obj)
    a = wait_analysis(qtbot, window)
    assert a.mesh.n_faces == 1280
    # paper's sign: outward normals, sphere of radius 2 has H = -1/2
    assert np.nanmedian(a.H) == pytest.approx(-0.5, rel=1e-2)
    assert "1280 faces" in window.status.mesh.text()
    assert "2χ−b = 4" in window.status.dof.text()  # sphere: χ = 2, b = 0
    assert "c = " in window.status.res.text() and "last run" in window.status.time.text()
    assert window.viewport.plotter.actors.get("surface") is not None
    assert window.first_frame_seconds is not None and window.first_frame_seconds < 10
    assert "sphere H = -1/R" in window.display_panel.legend.text()
    assert not dialogs


def test_switch_quantities_and_cache(qtbot, window, torus_obj):
    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    for q in ("K", "k1", "k2", "beta", "residual", "H"):
        window.set_quantity(q)
        assert window.quantity() == q
        mapper = window.viewport.plotter.actors["surface"].mapper
        assert mapper.array_name == q
        lo, hi = window.shown_clim
        if q in ("H", "K", "k1", "k2", "residual"):
            assert lo == pytest.approx(-hi)  # diverging, symmetric about 0
    # a setting change runs again; switching back is answered from the cache (same object)
    window.settings_panel.normality.setCurrentIndex(window.settings_panel.normality.findData(3))
    qtbot.waitUntil(lambda: window.analysis is not a and not window.busy, timeout=60000)
    assert window.analysis.settings.normality == 3
    window.settings_panel.normality.setCurrentIndex(window.settings_panel.normality.findData(2))
    qtbot.waitUntil(lambda: window.analysis is a, timeout=60000)


def test_user_range_and_lock(qtbot, window, torus_obj, sphere_obj):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    window.set_quantity("K")
    window.set_user_range(-2.0, 3.0)
    assert window.shown_clim == (-2.0, 3.0)
    assert tuple(window.viewport.plotter.actors["surface"].mapper.scalar_range) == (-2.0, 3.0)
    window.display_panel.lock.setChecked(True)
    # another mesh keeps the locked range (one scale for several meshes, Fig. 9)
    window.open_path(sphere_obj)
    qtbot.waitUntil(lambda: window.analysis is not None and window.analysis.mesh.n_faces == 1280
                    and not window.busy, timeout=60000)
    assert window.shown_clim == (-2.0, 3.0)
    window.set_quantity("H")
    assert window.shown_clim != (-2.0, 3.0)
    window.set_quantity("K")
    assert window.display_panel.lock.isChecked()
    window.display_panel.lock.setChecked(False)
    lo, hi = window.shown_clim
    assert lo == pytest.approx(-hi) and hi == pytest.approx(0.25, rel=0.05)  # sphere R = 2: K = 1/4


@pytest.mark.slow
def test_overlays_and_export(qtbot, window, torus_obj, tmp_path):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    op = window.overlay_panel
    op.edges.setChecked(True)
    op.normals.setChecked(True)
    op.crosses.setChecked(True)
    op.offset.setChecked(True)
    op.t_slider.setValue(300)
    for name in ("edges", "normals", "crosses", "offset"):
        assert window.viewport.visible(name)
    op.set_lines_kind("principal")
    qtbot.waitUntil(lambda: window.lines is not None and not window.busy, timeout=60000)
    assert window.lines.n_lines > 0 and window.viewport.visible("lines")
    op.edges.setChecked(False)
    assert not window.viewport.visible("edges")
    edges_actor = window.viewport.plotter.actors["edges"]
    op.edges.setChecked(True)
    assert window.viewport.visible("edges") and window.viewport.plotter.actors["edges"] is edges_actor

    out = tmp_path / "shot.png"
    assert window.files.export_screenshot(out, size=(640, 480))
    from qtpy.QtGui import QImage

    img = QImage(str(out))
    assert (img.width(), img.height()) == (640, 480)
    assert _png_colors(out) > 200
    out2 = tmp_path / "shot_t.png"
    assert window.files.export_screenshot(out2, size=(320, 240), transparent=True)
    assert QImage(str(out2)).hasAlphaChannel()
    whole = tmp_path / "window.png"
    assert window.files.save_window_screenshot(whole)
    assert _png_colors(whole) > 200


def test_save_results(qtbot, window, torus_obj, tmp_path):
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    assert window.files.save_results(tmp_path / "r.npz")
    from congviz.core.analysis import Analysis

    back = Analysis.load(tmp_path / "r.npz")
    assert back.mesh.n_faces == window.analysis.mesh.n_faces
    assert window.files.save_results(tmp_path / "r.ply")


def test_error_dialog_keeps_previous_result(qtbot, window, torus_obj, tmp_path, dialogs):
    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    window.open_path(bad)
    qtbot.waitUntil(lambda: bool(dialogs), timeout=60000)
    title, text = dialogs[-1]
    assert "bad.obj" in text and "\n" not in text
    assert window.analysis is a and window.source.label == "torus.obj"
    assert "surface" in window.viewport.plotter.actors
    # a setting the core rejects is reported too, the result stays
    window.settings_panel.move_vertices.setChecked(True)
    window.settings_panel.weights.setText("proximity=oops")
    window.run()
    assert "weights" in dialogs[-1][1]
    assert window.analysis is a


@pytest.mark.slow
def test_cancel_long_run(qtbot, window, torus_obj, tmp_path):
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import torus_mesh

    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    m = torus_mesh(100, 50)
    rng = np.random.default_rng(0)
    noisy = write_obj(tmp_path / "noisy.obj",
                      TriMesh(m.vertices + rng.normal(scale=0.3 * m.mean_edge_length, size=m.vertices.shape), m.faces))
    sp = window.settings_panel
    sp.auto_run.setChecked(False)
    sp.normality.setCurrentIndex(sp.normality.findData(1))
    sp.regularization.setText("0")
    sp.max_iterations.setValue(500)
    window.open_path(noisy)
    qtbot.waitUntil(lambda: len(sp.plot.history) >= 1, timeout=30000)
    assert window.busy and sp.cancel_button.isEnabled()
    noisy_key = (window.source.key, sp.settings())
    sp.cancel_button.click()
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)
    assert window.analysis is a  # the previous result is back
    assert "cancelled" in sp.status.text()
    assert window.jobs.cached(noisy_key) is None  # a cancelled run is never cached
    assert sp.settings() == a.settings  # the panel shows the settings of what is on screen


@pytest.mark.slow
def test_settings_change_during_run_never_races(qtbot, window, slow_obj):
    sp = window.settings_panel
    sp.normality.setCurrentIndex(sp.normality.findData(1))
    sp.regularization.setText("0")
    sp.regularization.editingFinished.emit()
    window.open_path(slow_obj)
    qtbot.waitUntil(lambda: window.jobs.busy, timeout=60000)
    shown = []
    window.analysisShown.connect(shown.append)
    sp.method.setCurrentIndex(sp.method.findData("jet"))  # queued: the slow run is cancelled
    qtbot.waitUntil(lambda: bool(shown) and not window.busy, timeout=60000)
    assert [r.settings.method for r in shown] == ["jet"]


def test_close_during_run(qtbot, qsettings, dialogs, slow_obj):
    from congviz.app.window import MainWindow

    win = MainWindow(qsettings=qsettings)
    qtbot.addWidget(win)
    win.show()
    sp = win.settings_panel
    sp.normality.setCurrentIndex(sp.normality.findData(1))
    sp.regularization.setText("0")
    win.open_path(slow_obj)
    qtbot.waitUntil(lambda: win.jobs.busy, timeout=60000)
    th = win.jobs._thread
    win.close()
    assert win.viewport.closed and not win.jobs.busy
    assert th.isFinished()
    assert not dialogs


@pytest.mark.slow
def test_settings_persist(qtbot, qsettings, dialogs, torus_obj):
    from congviz.app.window import MainWindow

    win = MainWindow(qsettings=qsettings)
    qtbot.addWidget(win)
    win.show()
    win.open_path(torus_obj)
    wait_analysis(qtbot, win)
    win.set_quantity("K")
    win.overlay_panel.edges.setChecked(True)
    sp = win.settings_panel
    sp.normals.setCurrentIndex(sp.normals.findData("angle"))
    win.close()

    win2 = MainWindow(qsettings=qsettings)
    qtbot.addWidget(win2)
    assert win2.quantity() == "K"
    assert win2.overlay_panel.edges.isChecked()
    assert win2.current_settings().normals == "angle"
    assert win2.prefs.recent()[0].endswith("torus.obj")
    win2.open_initial()
    assert win2.source.label == "torus.obj"
    win2.close()


def test_drop_and_samples(qtbot, window, torus_obj):
    from qtpy.QtCore import QMimeData, QPoint, Qt, QUrl
    from qtpy.QtGui import QDropEvent

    mime = QMimeData()
    mime.setUrls([QUrl.fromLocalFile(torus_obj)])
    ev = QDropEvent(QPoint(10, 10), Qt.DropAction.CopyAction, mime, Qt.MouseButton.LeftButton,
                    Qt.KeyboardModifier.NoModifier)
    window.dropEvent(ev)
    wait_analysis(qtbot, window)
    assert window.source.label == "torus.obj"
    labels = [a.text() for a in window.samples_menu.actions()]
    assert any("torus" in t for t in labels) and any("saddle" in t for t in labels)
    saddle = next(a for a in window.samples_menu.actions() if "saddle" in a.text())
    saddle.trigger()
    qtbot.waitUntil(lambda: window.analysis is not None and "saddle" in window.analysis.mesh.name
                    and not window.busy, timeout=60000)
    window.set_quantity("K")
    assert window.shown_clim[0] < 0  # saddle: K < 0


def test_antialiasing_choice():
    from congviz.app.viewport import choose_antialiasing

    assert choose_antialiasing("OpenGL renderer string:  llvmpipe (LLVM 15.0.6, 256 bits)") == "fxaa"
    assert choose_antialiasing("OpenGL renderer string:  NVIDIA GeForce RTX 3080/PCIe/SSE2") == "msaa"
    assert choose_antialiasing("llvmpipe", "msaa") == "msaa"
    assert choose_antialiasing("", "None") == "none"
    with pytest.raises(ValueError, match="CONGVIZ_ANTIALIASING"):
        choose_antialiasing("", "smaa")


def test_viewport_antialiasing_follows_the_renderer(qtbot, window, sphere_obj):
    window.open_path(sphere_obj)
    wait_analysis(qtbot, window)
    vp = window.viewport
    assert vp.renderer_name  # read from the live OpenGL context
    assert vp.antialiasing in ("msaa", "fxaa")
    ren_win = vp.plotter.ren_win
    if vp.antialiasing == "fxaa":
        assert ren_win.GetMultiSamples() == 0 and vp.plotter.renderer.GetUseFXAA()
    else:
        assert not vp.plotter.renderer.GetUseFXAA()
    assert (vp.antialiasing == "fxaa") == any(s in vp.renderer_name.lower() for s in ("llvmpipe", "softpipe", "swrast"))


def test_analysis_waits_for_the_first_frame(sphere_obj):
    """A freshly loaded mesh's analysis starts only once the GUI has drawn it (or on cancel)."""
    import threading
    import time

    from congviz.app.jobs import FIRST_FRAME_WAIT, analysis_job
    from congviz.app.sources import file_source
    from congviz.core.analysis import AnalysisSettings

    handed = []
    job = analysis_job(file_source(sphere_obj), AnalysisSettings())
    out = {}
    cancel = threading.Event()
    t = threading.Thread(target=lambda: out.setdefault("r", job(handed.append, cancel)))
    t.start()
    t_end = time.perf_counter() + 10
    while not handed and time.perf_counter() < t_end:
        time.sleep(0.005)
    kind, _source, mesh, _warnings, drawn, preview = handed[0]
    assert kind == "mesh" and mesh.n_faces == 1280 and preview is None  # small: drawn in full
    time.sleep(0.3)
    assert t.is_alive() and len(handed) == 1  # no optimisation progress before the frame is drawn
    drawn.set()
    t.join(30)
    assert out["r"].mesh.n_faces == 1280 and len(handed) > 1
    # cancelled while waiting: returns None at once, not after FIRST_FRAME_WAIT
    cancel = threading.Event()
    job = analysis_job(file_source(sphere_obj), AnalysisSettings())
    handed.clear()
    t = threading.Thread(target=lambda: out.__setitem__("c", job(handed.append, cancel)))
    t.start()
    while not handed:
        time.sleep(0.005)
    t0 = time.perf_counter()
    cancel.set()
    t.join(10)
    assert out["c"] is None and time.perf_counter() - t0 < FIRST_FRAME_WAIT / 2


def test_a_cancel_stops_the_load_of_a_big_file():
    """The worker's load is polled: a cancel while a file is still being parsed ends the job within
    a few polls, not after the parse."""
    import threading
    import time

    from congviz.app.jobs import analysis_job
    from congviz.app.sources import Source
    from congviz.core.analysis import AnalysisSettings
    from congviz.core.linalg import Cancelled
    from congviz.core.surfaces import icosphere_mesh

    parsing, parsed = threading.Event(), threading.Event()

    def slow_parse():  # a parse of several seconds (a big file)
        parsing.set()
        time.sleep(3.0)
        parsed.set()
        return icosphere_mesh(1)

    job = analysis_job(Source(key=("slow",), label="slow", factory=slow_parse), AnalysisSettings())
    cancel, out = threading.Event(), {}

    def run():
        try:
            out["r"] = job(lambda *_: None, cancel)
        except Cancelled:
            out["cancelled"] = parsed.is_set()

    t = threading.Thread(target=run)
    t.start()
    assert parsing.wait(10)
    cancel.set()
    t.join(10)
    assert out == {"cancelled": False}  # cancelled while the parse was still running


def test_worker_thread_runs_at_lower_priority(qtbot):
    """The GUI thread keeps the cores first: jobs run niced (Linux) below the GUI thread."""
    import os
    import threading

    from congviz.app.worker import WORKER_NICENESS, JobQueue

    if not hasattr(os, "setpriority"):
        pytest.skip("no per-thread priorities on this platform")
    q = JobQueue()
    seen = {}
    q.finished.connect(lambda key, result: seen.setdefault(key, result))

    def job(progress, cancel):
        return os.getpriority(os.PRIO_PROCESS, threading.get_native_id())

    q.submit("nice", job)
    qtbot.waitUntil(lambda: "nice" in seen, timeout=10000)
    gui = os.getpriority(os.PRIO_PROCESS, threading.get_native_id())
    assert seen["nice"] == min(gui + WORKER_NICENESS, 19) > gui
    qtbot.waitUntil(lambda: not q.busy, timeout=10000)


@pytest.mark.slow
def test_moving_vertices_with_a_weight_preset(qtbot, window, tmp_path):
    """Move vertices with the 'denoise' preset on a noisy cylinder: the run reports the displacement,
    and the panel shows the preset again when the settings come back (sessions, QSettings)."""
    from congviz.core.analysis import AnalysisSettings, parse_weights
    from congviz.core.noise import add_noise
    from congviz.core.surfaces import cylinder_mesh

    noisy, _ = add_noise(cylinder_mesh(24, 8), vertex_sigma=0.1, normal_sigma=0.0, seed=1)
    path = write_obj(tmp_path / "noisy_cylinder.obj", noisy)
    sp = window.settings_panel
    sp.auto_run.setChecked(False)
    window.open_path(path)
    first = wait_analysis(qtbot, window)
    assert first.vertices_initial is None and not sp.weight_preset.isEnabled()
    sp.move_vertices.setChecked(True)
    assert sp.weight_preset.isEnabled() and sp.weights.isEnabled()
    sp.weight_preset.setCurrentIndex(sp.weight_preset.findData("denoise"))
    sp.free_boundary.setChecked(True)
    sp.weights.setText("proximity=0.5")
    s = window.current_settings()
    assert dict(s.weights) == dict(parse_weights("denoise,proximity=0.5"))
    window.run()
    qtbot.waitUntil(lambda: window.analysis is not None and window.analysis is not first and not window.busy,
                    timeout=120000)
    a = window.analysis
    assert a.settings.move_vertices and a.vertices_initial is not None
    d = a.displacement_stats()
    assert 0 < d["max_edge"] < 1.0
    assert "vertices moved" in sp.status.text()
    # the preset survives a round trip through the settings
    sp.set_settings(AnalysisSettings())
    assert sp.weight_preset.currentData() == "paper" and sp.weights.text() == ""
    sp.set_settings(s)
    assert sp.weight_preset.currentData() == "denoise" and sp.weights.text() == "proximity=0.5"
    assert window.current_settings() == s


def _view_up(win) -> np.ndarray:
    return np.array(win.viewport.camera_state()["view_up"])


@pytest.mark.slow
def test_up_axis_from_the_file_and_remembered_per_file(qtbot, qsettings, dialogs, tmp_path):
    """A mesh opens +Y up (the OBJ convention), an STL +Z up, a file declaring its axis in a header
    comment with that axis; View ▸ Up axis turns the chosen axis up and is remembered for that file only,
    also by the next window."""
    import shutil

    import trimesh

    from congviz.app.window import MainWindow
    from congviz.core.surfaces import icosphere_mesh

    sphere_obj = write_obj(tmp_path / "sphere.obj", icosphere_mesh(3, radius=2.0), up=None)  # no declaration
    win = MainWindow(qsettings=qsettings)
    qtbot.addWidget(win)
    win.show()

    def open_and_wait(path):
        win.open_path(path)
        wait_analysis(qtbot, win)

    open_and_wait(sphere_obj)
    assert win.camera.up_axis() == "y" and win.up_actions["y"].isChecked() and _view_up(win)[1] > 0.8
    assert win.status.up.text() == "+Y up" and "OBJ" in win.status.up.toolTip()
    win.up_actions["z"].trigger()
    assert win.camera.up_axis() == "z" and _view_up(win)[2] > 0.8
    other = tmp_path / "other.obj"
    shutil.copy(sphere_obj, other)
    open_and_wait(other)
    assert win.camera.up_axis() == "y" and _view_up(win)[1] > 0.8  # the choice was for sphere.obj only
    stl = tmp_path / "sphere.stl"
    trimesh.load(sphere_obj, process=False).export(stl)
    open_and_wait(stl)
    assert win.camera.up_axis() == "z" and win.up_actions["z"].isChecked() and _view_up(win)[2] > 0.8
    declared = tmp_path / "declared.obj"
    write_obj(declared, icosphere_mesh(3, radius=2.0), up="x")
    open_and_wait(declared)
    assert win.camera.up_axis() == "x" and _view_up(win)[0] > 0.8
    win.close()

    win2 = MainWindow(qsettings=qsettings)
    qtbot.addWidget(win2)
    win2.show()
    win2.open_path(sphere_obj)
    wait_analysis(qtbot, win2)
    assert win2.camera.up_axis() == "z" and win2.up_actions["z"].isChecked() and _view_up(win2)[2] > 0.8
    assert "your choice" in win2.status.up.toolTip()
    win2.close()


def test_forced_up_axis_and_generated_samples(qtbot, window, sphere_obj):
    """``congviz view --up`` (``forced_up``) wins over the file's axis; the generated samples are +Z up."""
    from congviz.app.sources import sample_sources

    window.forced_up = "x"
    window.open_path(sphere_obj)
    wait_analysis(qtbot, window)
    assert window.camera.up_axis() == "x" and _view_up(window)[0] > 0.8
    window.forced_up = None
    sample = next(s for s in sample_sources() if s.factory is not None and s.label.startswith("sphere"))
    window.open_source(sample)
    wait_analysis(qtbot, window)
    assert window.camera.up_axis() == "z" and _view_up(window)[2] > 0.8


@pytest.mark.slow
def test_denoise_action_repairs_a_noisy_cylinder(qtbot, window, tmp_path):
    """Analysis ▸ Denoise: one step from a noisy open cylinder to H close to the truth."""
    from congviz.core.analysis import parse_weights
    from congviz.core.noise import add_noise
    from congviz.core.surfaces import cylinder_mesh

    clean = cylinder_mesh(32, 12)
    r = float(np.median(np.hypot(clean.vertices[:, 0], clean.vertices[:, 1])))
    noisy, _ = add_noise(clean, vertex_sigma=0.1, normal_sigma=0.0, seed=4)
    window.settings_panel.auto_run.setChecked(False)
    window.open_path(write_obj(tmp_path / "noisy.obj", noisy))
    before = wait_analysis(qtbot, window)
    window.denoise()
    qtbot.waitUntil(lambda: window.analysis is not before and not window.busy, timeout=120000)
    a = window.analysis
    s = a.settings
    assert s.move_vertices and s.free_boundary and dict(s.weights) == dict(parse_weights("denoise"))
    sp = window.settings_panel
    assert sp.move_vertices.isChecked() and sp.free_boundary.isChecked()
    assert sp.weight_preset.currentData() == "denoise"

    def h_err(x):
        return float(np.sqrt(np.nanmean((x.H + 0.5 / r) ** 2)) * 2 * r)

    print(f"\nnoisy cylinder H error: fixed vertices {h_err(before):.3f}, denoised {h_err(a):.3f}")
    # the default run already notices the noise (weak proximity, 4-ring patch, free boundary normals:
    # 0.108); Denoise removes a seventh more (0.092: its Bregman step costs a little accuracy where H is
    # constant, docs/accuracy.md)
    assert before.summary()["noisy"] and any("--denoise" in w for w in before.warnings)
    assert h_err(a) < 0.9 * h_err(before) and h_err(a) < 0.12


def _denoise_then_cancel(qtbot, window, tmp_path):
    """Open a noisy torus (4k points), start Analysis ▸ Denoise, wait for two Gauss-Newton steps in
    the plot and click Cancel. Returns the analysis before, the mesh and the milliseconds to idle."""
    import time

    from congviz.core.noise import add_noise
    from congviz.core.surfaces import irregular_torus_mesh

    noisy, _ = add_noise(irregular_torus_mesh(4000), vertex_sigma=0.1, normal_sigma=0.0, seed=2)
    sp = window.settings_panel
    sp.auto_run.setChecked(False)
    window.open_path(write_obj(tmp_path / "noisy.obj", noisy))
    before = wait_analysis(qtbot, window)
    window.denoise()
    qtbot.waitUntil(lambda: len(sp.plot.history) >= 2, timeout=120000)
    assert window.busy and sp.cancel_button.isEnabled() and sp.settings().move_vertices
    t0 = time.perf_counter()
    sp.cancel_button.click()
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)
    return before, noisy, 1000 * (time.perf_counter() - t0)


def test_denoise_shows_progress_and_cancels(qtbot, window, torus_obj, tmp_path):
    """Analysis ▸ Denoise on a mesh solved with the factor-preconditioned CG (above the direct solver's
    size): the plot receives the Gauss-Newton steps, and Cancel stops the run mid-way."""
    from congviz.core import moving

    window.open_path(torus_obj)
    a = wait_analysis(qtbot, window)
    before, noisy, ms = _denoise_then_cancel(qtbot, window, tmp_path)
    assert 6 * noisy.n_vertices > moving.DIRECT_SOLVER_MAX_UNKNOWNS
    assert noisy.n_vertices <= moving.CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES  # in this process
    print(f"\nDenoise cancelled {ms:.0f} ms after the click ({noisy.n_faces} faces)")
    assert window.analysis is before and window.analysis is not a
    assert "cancelled" in window.settings_panel.status.text()


def test_denoise_in_the_worker_process_shows_progress_and_cancels(qtbot, window, tmp_path, monkeypatch):
    """Analysis ▸ Denoise on a mesh above the in-process factor's size (lowered here) runs in the
    worker process (congviz.core.moving_worker): its steps reach the plot and Cancel stops it (the
    worker's result against the in-process engine: tests/core/test_moving.py)."""
    from congviz.core import moving

    monkeypatch.setattr(moving, "CANCELLABLE_NORMAL_FACTOR_MAX_VERTICES", 1000)
    before, noisy, ms = _denoise_then_cancel(qtbot, window, tmp_path)
    print(f"\nDenoise (worker process) cancelled {ms:.0f} ms after the click ({noisy.n_faces} faces)")
    assert window.analysis is before and "cancelled" in window.settings_panel.status.text()


@pytest.mark.slow
def test_tradeoff_noise_warning_and_exact_normality(qtbot, window, tmp_path):
    """The status shows what the optimisation did, warns about noise naming --denoise,
    and exact normality (the paper's normal congruence) is one check box away."""
    from congviz.core.analysis import EXACT_REGULARIZATION
    from congviz.core.noise import add_noise
    from congviz.core.surfaces import irregular_ellipsoid_mesh

    clean = irregular_ellipsoid_mesh(600, seed=1)
    sp = window.settings_panel
    assert sp.regularization.text() == "" and sp.regularization.placeholderText() == "auto"
    assert sp.normals.currentData() == "jet"
    window.open_path(write_obj(tmp_path / "clean.obj", clean))
    a = wait_analysis(qtbot, window)
    text = sp.status.text()
    assert "trade-off: μ 100 (auto), patch curved" in text and "mean normal turn" in text
    assert "--denoise" not in text and not window.status.noise.isVisible()

    sp.exact_normality.setChecked(True)  # auto-run: a new analysis
    qtbot.waitUntil(lambda: window.analysis is not a and not window.busy, timeout=60000)
    x = window.analysis
    assert x.settings.exact_normality and x.regularization == EXACT_REGULARIZATION and x.patch == "face"
    assert f"μ {EXACT_REGULARIZATION:g} (exact), patch face" in sp.status.text()
    assert x.residual_c < 0.1 * a.residual_c
    sp.exact_normality.setChecked(False)
    qtbot.waitUntil(lambda: not window.busy, timeout=60000)

    noisy, _ = add_noise(clean, vertex_sigma=0.1, normal_sigma=0.0, seed=2)
    window.open_path(write_obj(tmp_path / "noisy.obj", noisy))
    qtbot.waitUntil(lambda: window.analysis is not None and window.analysis.mesh.name == "noisy.obj"
                    and not window.busy, timeout=60000)
    text = sp.status.text()
    assert "look noisy" in text and "--denoise" in text and "(auto), patch ring" in text
    assert a.regularization == 100.0 and window.analysis.regularization < 0.005  # the inverse-variance μ
    assert window.status.noise.isVisible() and "Denoise" in window.status.noise.text()
    assert "--denoise" in window.status.noise.toolTip()
    window.grab().save(str(tmp_path / "noisy_status.png"))  # looked at: the red status-bar hint
    window.denoise()
    qtbot.waitUntil(lambda: window.analysis.settings.move_vertices and not window.busy, timeout=120000)
    assert not window.status.noise.isVisible()


def test_big_meshes_are_drawn_without_fxaa(qtbot, window, sphere_obj, monkeypatch):
    """Above BIG_MESH_FACES faces the automatic FXAA is off (a cheaper frame on llvmpipe), and back
    on for a small mesh."""
    import congviz.app.viewport as vpmod

    window.open_path(sphere_obj)
    wait_analysis(qtbot, window)
    vp = window.viewport
    if vp.antialiasing != "fxaa":
        pytest.skip("FXAA is chosen on software renderers only (this one is a GPU)")
    assert vp.plotter.renderer.GetUseFXAA() and vp.fxaa_on
    monkeypatch.setattr(vpmod, "BIG_MESH_FACES", window.analysis.mesh.n_faces - 1)
    window.refresh()
    assert not vp.plotter.renderer.GetUseFXAA() and not vp.fxaa_on
    monkeypatch.setattr(vpmod, "BIG_MESH_FACES", window.analysis.mesh.n_faces)
    window.refresh()
    assert vp.plotter.renderer.GetUseFXAA() and vp.fxaa_on


def _front_pixels(vp) -> np.ndarray:
    """The frame on screen (VTK's display framebuffer), H×W×3."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkCommonCore import vtkUnsignedCharArray

    rw = vp.plotter.ren_win
    w, h = rw.GetSize()
    arr = vtkUnsignedCharArray()
    rw.GetPixelData(0, 0, w - 1, h - 1, 1, arr, 0)
    return vtk_to_numpy(arr).reshape(h, w, 3).copy()


def _progressive_window(qtbot, window, torus_obj, monkeypatch, pass_faces=500, antialiasing="none"):
    import congviz.app.progressive as progressive

    vp = window.viewport
    monkeypatch.setenv("CONGVIZ_ANTIALIASING", antialiasing)  # passes need a frame without MSAA
    if vp.fxaa_on:  # chosen when the window was shown: choose again
        vp.plotter.renderer.disable_anti_aliasing()
        vp.fxaa_on = False
    vp.antialiasing = None
    vp.init_antialiasing()
    assert vp.antialiasing == antialiasing
    monkeypatch.setattr(progressive, "PASS_FACES", pass_faces)
    monkeypatch.setattr(progressive, "PROGRESSIVE_FACES", 2 * pass_faces)
    window.open_path(torus_obj)
    wait_analysis(qtbot, window)
    qtbot.waitUntil(lambda: not vp.drawing, timeout=20000)
    return vp


@pytest.mark.parametrize("antialiasing", ["none", "fxaa"])
def test_big_surface_is_drawn_in_passes_and_looks_the_same(qtbot, window, torus_obj, monkeypatch, antialiasing):
    """The frame of a big surface is drawn in passes of at most PASS_FACES faces,
    one per event-loop turn; the screen keeps the previous frame until the final pass, and the
    finished frame is pixel for pixel the one the single render of the same change draws (quantity,
    colour map, range; with an overlay; with FXAA, which filters the whole frame in the final pass)."""
    vp = _progressive_window(qtbot, window, torus_obj, monkeypatch, antialiasing=antialiasing)
    assert vp.fxaa_on == (antialiasing == "fxaa")
    n = window.analysis.mesh.n_faces  # 2304: 5 pieces of <= 500 faces, then the final pass
    assert vp.last_passes[0] == 6 and 5 * 500 >= n and vp.last_passes[1] <= 500
    window.overlay_panel.edges.setChecked(True)  # an overlay, drawn in the final pass
    qtbot.waitUntil(lambda: not vp.drawing, timeout=20000)
    dp = window.display_panel
    steps = (  # (change, the change undone, done again: how the single-render frame is drawn)
        (lambda: window.set_quantity("K"), lambda: window.set_quantity("H")),
        (lambda: dp.cmap.setCurrentIndex(dp.cmap.findData("RdBu_r")),
         lambda: dp.cmap.setCurrentIndex(dp.cmap.findData("coolwarm"))),
        (lambda: window.set_user_range(-0.3, 0.5), lambda: window.set_user_range(-0.2, 0.4)),
    )
    before = _front_pixels(vp)
    for change, undo in steps:
        renders = vp.frames.renders
        change()
        assert vp.drawing  # nothing rendered inside the slot: the passes come in the next turns
        assert vp.frames.renders == renders
        while vp.drawing:
            qtbot.wait(1)
            if vp.drawing and vp.frames.renders > renders:
                # a pass was drawn and it is not the last: the screen still shows the previous frame
                assert np.array_equal(_front_pixels(vp), before)
        assert vp.frames.renders - renders == 6  # five pieces and the final pass, one render each
        # the histogram was updated in a turn of its own, with the range and map on the mesh
        hist = dp.histogram
        assert hist.clim == window.shown_clim and hist.cmap == window.colours.cmap(window.quantity())
        assert window._histogram_pending is None
        progressive = _front_pixels(vp)
        assert not np.array_equal(progressive, before)  # the new colours are shown
        vp.progressive = False  # the same change drawn by one render (as before the passes)
        undo()
        change()
        vp.progressive = True
        assert not vp.drawing
        single = _front_pixels(vp)
        assert np.array_equal(progressive, single)
        before = single
    assert vp.visible("edges") and vp.visible("surface")
    # the pieces' renderers draw only in their passes; the one surface actor stays (picking, opacity)
    assert all(r is not None and not r.GetDraw() for r in vp.frames.piece_renderers)
    assert vp.plotter.actors["surface"].GetVisibility()


def test_a_render_during_the_passes_ends_them(qtbot, window, torus_obj, monkeypatch):
    """A render that is not a pass (the user turning the view, a screenshot) draws the whole scene,
    so the remaining passes are dropped; a camera moved between passes (without a render) starts
    them over, so no piece is drawn from another viewpoint."""
    import congviz.app.progressive as progressive

    vp = _progressive_window(qtbot, window, torus_obj, monkeypatch)
    # passes 100 ms apart: the waits below (polling every few ms) see the frame between two passes,
    # however fast the passes themselves draw
    monkeypatch.setattr(progressive, "RENDER_DELAY_MS", 100)
    window.set_quantity("K")
    qtbot.waitUntil(lambda: (vp.frames.next_pass or 0) >= 2, timeout=20000)
    vp.plotter.render()  # e.g. a rotation: the whole scene at once
    full = _front_pixels(vp)
    renders = vp.frames.renders
    qtbot.waitUntil(lambda: not vp.drawing, timeout=20000)
    assert vp.frames.renders == renders  # no pass after it
    assert np.array_equal(_front_pixels(vp), full)

    window.set_quantity("H")
    qtbot.waitUntil(lambda: (vp.frames.next_pass or 0) >= 2, timeout=20000)
    cam = vp._camera()
    cam.Azimuth(30.0)  # moved, not rendered
    renders = vp.frames.renders
    qtbot.waitUntil(lambda: not vp.drawing, timeout=20000)
    assert vp.frames.renders - renders == 6  # started over: all five pieces again, then the final pass
    progressive = _front_pixels(vp)
    vp.plotter.render()
    assert np.array_equal(progressive, _front_pixels(vp))


def test_progressive_passes_are_off_for_small_or_see_through_surfaces(qtbot, window, torus_obj, monkeypatch):
    """One render (inside the call, as before) for a surface of at most PROGRESSIVE_FACES faces, a
    see-through surface, or CONGVIZ_PROGRESSIVE=0."""
    vp = _progressive_window(qtbot, window, torus_obj, monkeypatch, pass_faces=2304)  # the torus' faces
    renders = vp.frames.renders
    window.set_quantity("K")
    assert not vp.drawing and vp.frames.renders == renders + 1
    import congviz.app.progressive as progressive

    monkeypatch.setattr(progressive, "PASS_FACES", 500)
    monkeypatch.setattr(progressive, "PROGRESSIVE_FACES", 1000)
    vp.set_surface_opacity(0.5, render=False)
    window.set_quantity("H")
    assert not vp.drawing and vp.frames.renders == renders + 2
    vp.set_surface_opacity(1.0, render=False)
    vp.progressive = False
    window.set_quantity("K")
    assert not vp.drawing and vp.frames.renders == renders + 3
