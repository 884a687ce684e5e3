"""The main window: wires user actions to the core (through the worker) and to the viewport.

State kept here: the current mesh :class:`~congviz.app.sources.Source`, the analysis on screen,
the traced lines on screen, the colour ranges (automatic, user-set, locked per quantity). The
numerics run in :class:`~congviz.app.worker.JobQueue` workers; drawing is in
:class:`~congviz.app.viewport.Viewport`.
"""

from __future__ import annotations

import gc
import json
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

from qtpy.QtCore import QSettings, Qt, QTimer, Signal
from qtpy.QtWidgets import (
    QAction,
    QActionGroup,
    QApplication,
    QCheckBox,
    QDialog,
    QDialogButtonBox,
    QDockWidget,
    QFileDialog,
    QFormLayout,
    QLabel,
    QMainWindow,
    QMessageBox,
    QScrollArea,
    QSpinBox,
    QStackedWidget,
)

from congviz.app.inspector import InspectorPanel, face_report, face_view, inspector_scene
from congviz.app.panels import DisplayPanel, OverlayPanel, SettingsPanel
from congviz.app.sources import Source, default_sample, file_source, sample_sources
from congviz.app.viewport import VIEWS, Viewport
from congviz.app.worker import JobQueue
from congviz.core.analysis import AnalysisError, AnalysisSettings, analyze, denoise_settings, tradeoff_text
from congviz.core.io import SUPPORTED_EXTENSIONS
from congviz.core.optimize import Progress
from congviz.scene.mesh import (
    MAX_RANGE,
    QUANTITIES,
    SceneOptions,
    auto_range,
    default_cmap,
    default_line_spacing,
    display_quantity,
    is_signed,
    offset_range,
    quantity_title,
    trace_overlay_lines,
    valid_range,
)

MAX_RECENT = 10
MESH_FILTER = "Meshes ({});;All files (*)".format(" ".join("*" + e for e in SUPPORTED_EXTENSIONS))


#: How long a freshly loaded mesh's analysis waits for the GUI to draw the bare mesh (seconds).
FIRST_FRAME_WAIT = 3.0


def analysis_job(source: Source, settings: AnalysisSettings, loaded=None):
    """The worker's callable for one analysis (numpy only); ``loaded`` = (mesh, warnings) if known.

    After loading, the job hands the mesh to the GUI and waits (at most :data:`FIRST_FRAME_WAIT`)
    until the bare mesh is drawn: the first frame then does not compete with the optimisation for
    the interpreter, and the analysis does not run while the GUI thread is busy drawing.
    """

    def run(progress, cancel):
        mesh, warnings = loaded if loaded is not None else source.load()
        _precompute_mesh(mesh)
        drawn = threading.Event()
        progress(("mesh", source, mesh, list(warnings), drawn))
        if loaded is None:
            t_end = time.perf_counter() + FIRST_FRAME_WAIT
            while not drawn.wait(0.02) and not cancel.is_set() and time.perf_counter() < t_end:
                pass
        if cancel.is_set():
            return None
        result = analyze(mesh, settings, progress=progress, cancel=cancel)
        result = result.with_source(source.path or source.label, warnings)
        if not result.cancelled:
            _precompute_display(result)
        return result

    return run


def _precompute_mesh(mesh) -> None:
    """Compute (in the worker; numpy only, cached on the mesh) what the GUI thread asks of a new
    mesh: the status bar's d.o.f. (an edge map: ~0.2 s at 225k faces) and the mean edge length."""
    try:
        _ = mesh.degrees_of_freedom, mesh.mean_edge_length  # cached properties: computed here, once
    except Exception:  # noqa: BLE001 - the GUI computes (and reports) it again if it must
        pass


def _precompute_display(result) -> None:
    """The displayed curvatures (round-off set to 0, memoised on the result), in the worker."""
    from congviz.scene.mesh import display_curvatures

    try:
        _precompute_mesh(result.mesh)
        display_curvatures(result)
    except Exception:  # noqa: BLE001 - computed on the GUI thread when first drawn instead
        pass


def lines_job(analysis, kind: str, spacing: float):
    def run(progress, cancel):
        return trace_overlay_lines(analysis, kind, spacing, cancel=cancel)

    return run


def compare_lines_job(analyses, kind: str, spacing: float):
    """Lines of every compare view's analysis (a tuple, same order); ``None`` when cancelled."""

    def run(progress, cancel):
        out = []
        for a in analyses:
            if cancel.is_set():
                return None
            out.append(trace_overlay_lines(a, kind, spacing, cancel=cancel))
        return tuple(out)

    return run


def _output_message(path, exc: BaseException) -> str:
    """One line for a failed output: :class:`~congviz.core.atomic.OutputError` already names the target."""
    from congviz.core.atomic import OutputError, output_error

    if isinstance(exc, OutputError) or not isinstance(exc, OSError):
        return str(exc)
    return str(output_error(path, exc))


class ExportDialog(QDialog):
    """Screenshot export options: resolution and transparent background."""

    def __init__(self, parent, size):
        super().__init__(parent)
        self.setWindowTitle("Export screenshot")
        self.width_box, self.height_box = QSpinBox(), QSpinBox()
        for b, v in ((self.width_box, size[0]), (self.height_box, size[1])):
            b.setRange(64, 8192)
            b.setValue(int(v))
        self.transparent = QCheckBox("transparent background")
        form = QFormLayout(self)
        form.addRow("width", self.width_box)
        form.addRow("height", self.height_box)
        form.addRow(self.transparent)
        bb = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        bb.accepted.connect(self.accept)
        bb.rejected.connect(self.reject)
        form.addRow(bb)


class MainWindow(QMainWindow):
    """The congviz viewer. ``persist=False`` neither reads nor writes the user's QSettings."""

    analysisShown = Signal(object)
    linesShown = Signal(object)
    meshShown = Signal(object)
    faceSelected = Signal(int)  # -1: selection cleared
    compareShown = Signal(object)
    compareLinesShown = Signal(object)
    runFailed = Signal(str)
    idle = Signal()

    def __init__(self, qsettings: QSettings | None = None, persist: bool = True, parent=None):
        super().__init__(parent)
        self.setWindowTitle("congviz")
        self.setAcceptDrops(True)
        self.persist = persist
        self.qsettings = qsettings if qsettings is not None else QSettings("congviz", "congviz")
        self.source: Source | None = None
        self.analysis = None
        self.lines = None
        self.lines_error = ""
        self.first_frame_seconds: float | None = None
        self._open_t0 = 0.0
        self._user_clim: dict[str, tuple[float, float]] = {}
        self._locked: dict[str, tuple[float, float]] = {}
        self._symmetric: dict[str, bool] = {}
        self._cmap: dict[str, str] = {}
        self.shown_clim: tuple[float, float] | None = None
        self.errors: list[str] = []
        self._meshes: dict = {}  # source key -> (TriMesh, loader warnings), a few recent ones
        self._shown_key = None  # source key of the mesh on screen
        self._new_mesh_pending = False
        self._last = None  # (analysis, source, source key) last shown: restored when a run fails
        self.selected_face: int | None = None
        self.report = None  # FaceReport of the selected face (main analysis)
        self.compare_mode = False
        self.compare_page = None  # created on first use (four more GL contexts)
        self.compare_result = None
        self.compare_reports: list = []
        self._compare_variants = None
        self._pending_session: dict | None = None
        self.warnings: list[str] = []

        self.viewport = Viewport(self)
        self.viewport.pick_callbacks.append(self.select_face)
        self.stack = QStackedWidget(self)
        self.stack.addWidget(self.viewport.widget)
        self.setCentralWidget(self.stack)
        self.stack.setMinimumWidth(400)  # the 3D view keeps room when the window is small
        self.jobs = JobQueue(self)
        self.line_jobs = JobQueue(self)
        self.compare_line_jobs = JobQueue(self, cache_size=4)
        self.compare_lines = None  # per-view Polylines of compare_result, or None
        self.compare_jobs = JobQueue(self, cache_size=4)

        self.settings_panel = SettingsPanel()
        self.display_panel = DisplayPanel()
        self.overlay_panel = OverlayPanel()
        self.inspector_panel = InspectorPanel()
        self._docks = []
        for title, panel, area in (("Analysis", self.settings_panel, Qt.DockWidgetArea.LeftDockWidgetArea),
                                   ("Display", self.display_panel, Qt.DockWidgetArea.RightDockWidgetArea),
                                   ("Overlays", self.overlay_panel, Qt.DockWidgetArea.RightDockWidgetArea),
                                   ("Inspector", self.inspector_panel, Qt.DockWidgetArea.LeftDockWidgetArea)):
            dock = QDockWidget(title, self)
            dock.setObjectName(f"dock_{title}")
            scroll = QScrollArea()
            scroll.setWidget(panel)
            scroll.setWidgetResizable(True)
            scroll.setFrameShape(QScrollArea.Shape.NoFrame)
            dock.setWidget(scroll)
            dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                             | QDockWidget.DockWidgetFeature.DockWidgetFloatable
                             | QDockWidget.DockWidgetFeature.DockWidgetClosable)
            self.addDockWidget(area, dock)
            self._docks.append(dock)
        self.inspector_dock = self._docks[-1]
        self.tabifyDockWidget(self._docks[0], self.inspector_dock)
        self._docks[0].raise_()
        self.resizeDocks([self._docks[0], self._docks[1]], [360, 440], Qt.Orientation.Horizontal)

        self._build_status_bar()
        self._build_menus()
        self._connect()
        self._debounce = QTimer(self)
        self._debounce.setSingleShot(True)
        self._debounce.setInterval(150)
        self._debounce.timeout.connect(self.run)
        if self.persist:
            self._restore()
        self.resize(1400, 900)
        if self.persist and self.qsettings.value("geometry") is not None:
            self.restoreGeometry(self.qsettings.value("geometry"))

    # ================================================================== construction
    def _build_status_bar(self) -> None:
        sb = self.statusBar()
        # shown only when the run found the vertices noisy (issue 12): points at Analysis ▸ Denoise
        self.status_noise = QLabel("")
        self.status_noise.setStyleSheet("color: #b00000; font-weight: bold")
        self.status_noise.setVisible(False)
        sb.addPermanentWidget(self.status_noise)
        self.status_mesh = QLabel("no mesh")
        self.status_dof = QLabel("")
        self.status_res = QLabel("")
        self.status_time = QLabel("")
        for w in (self.status_mesh, self.status_dof, self.status_res, self.status_time):
            w.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
            sb.addPermanentWidget(w)

    def _build_menus(self) -> None:
        mb = self.menuBar()
        m = mb.addMenu("&File")
        self.act_open = m.addAction("&Open…", self.open_dialog, "Ctrl+O")
        self.recent_menu = m.addMenu("Open &Recent")
        self.samples_menu = m.addMenu("&Samples")
        for s in sample_sources():
            self.samples_menu.addAction(s.label, lambda s=s: self.open_source(s))
        m.addSeparator()
        self.act_save = m.addAction("&Save results…", self.save_dialog, "Ctrl+S")
        self.act_export = m.addAction("&Export screenshot…", self.export_dialog, "Ctrl+E")
        self.act_export_lines = m.addAction("Export &lines (.vtp)…", self.export_lines_dialog)
        self.act_export_data = m.addAction("Export &data for ParaView / tables (.vtp, .csv)…", self.export_data_dialog)
        m.addSeparator()
        m.addAction("Open se&ssion…", self.open_session_dialog, "Ctrl+Shift+O")
        m.addAction("Save sess&ion…", self.save_session_dialog, "Ctrl+Shift+S")
        m.addSeparator()
        m.addAction("&Quit", self.close, "Ctrl+Q")
        self._update_recent_menu()

        m = mb.addMenu("&Analysis")
        m.addAction("&Run", self.run, "F5")
        m.addAction("&Cancel", self.cancel, "Esc")
        m.addSeparator()
        act = m.addAction("&Denoise: move vertices with the 'denoise' weights (Fig. 11)", self.denoise)
        act.setToolTip("sets move vertices, the 'denoise' weight preset and free boundary normals, then runs")

        m = mb.addMenu("&View")
        m.addAction("&Reset camera", self.reset_camera, "R")
        views = m.addMenu("Standard &views")
        for name, label in VIEWS:
            views.addAction(label, lambda n=name: self.standard_view(n))
        up = m.addMenu("&Up axis")
        self._up_group = QActionGroup(self)
        self.up_actions = {}
        for axis, label in (("z", "+Z up (default)"), ("y", "+Y up (scans, e.g. the bunny)"), ("x", "+X up")):
            act = QAction(label, self, checkable=True)
            act.setChecked(axis == "z")
            act.triggered.connect(lambda _=False, a=axis: self.set_up_axis(a))
            self._up_group.addAction(act)
            up.addAction(act)
            self.up_actions[axis] = act
        m.addAction("&Zoom to the selected face", self.zoom_to_face, "Z")
        m.addAction("&Copy camera", self.copy_camera, "Ctrl+Shift+C")
        m.addAction("&Paste camera", self.paste_camera, "Ctrl+Shift+V")
        m.addSeparator()
        self.act_compare = QAction("Co&mpare mode (linked views)", self, checkable=True)
        self.act_compare.setShortcut("Ctrl+M")
        self.act_compare.toggled.connect(self.set_compare_mode)
        m.addAction(self.act_compare)
        m.addSeparator()
        qm = m.addMenu("&Quantity")
        group = QActionGroup(self)
        self.quantity_actions = {}
        for i, q in enumerate(QUANTITIES):
            a = QAction(q, self, checkable=True)
            a.setShortcut(f"Ctrl+{i + 1}")
            a.triggered.connect(lambda _=False, q=q: self.set_quantity(q))
            group.addAction(a)
            qm.addAction(a)
            self.quantity_actions[q] = a
        self.quantity_actions["H"].setChecked(True)
        m.addSeparator()
        for dock in self._docks:
            m.addAction(dock.toggleViewAction())

        m = mb.addMenu("&Tools")
        self.act_lab = m.addAction("Face &lab (Sect. 2-3 by hand)…", self.open_lab, "Ctrl+L")

        m = mb.addMenu("&Help")
        m.addAction("Sign &conventions", self._show_conventions)
        m.addAction("&About congviz", self._show_about)

    def open_lab(self):
        """Tools ▸ Face lab / the inspector's "Open in lab": a lab window on the selected face (its
        a_i and e_i), or on the generic preset when no face is selected."""
        from congviz.app.lab import face_from_analysis, open_lab

        face = None
        if self.report is not None and self.analysis is not None:
            face = face_from_analysis(self.analysis, self.report.face)
        version = self.analysis.settings.normality if self.analysis is not None else 2
        win = open_lab(None, face=face, version=version)
        self.lab_windows = [w for w in getattr(self, "lab_windows", []) if not w.closed] + [win]
        return win

    def _connect(self) -> None:
        sp, dp, op = self.settings_panel, self.display_panel, self.overlay_panel
        sp.settingsChanged.connect(self._settings_changed)
        sp.runRequested.connect(self.run)
        sp.cancelRequested.connect(self.cancel)
        dp.quantityChanged.connect(self.set_quantity)
        dp.cmapChanged.connect(self._cmap_changed)
        dp.symmetricChanged.connect(self._symmetric_changed)
        dp.rangeEdited.connect(self.set_user_range)
        dp.autoRangeRequested.connect(self.auto_range)
        dp.lockChanged.connect(self.set_lock)
        dp.histogram.rangeEdited.connect(self._range_dragged)
        op.changed.connect(self.refresh)
        op.linesChanged.connect(self.request_lines)
        op.linesChanged.connect(self.request_compare_lines)
        ip = self.inspector_panel
        ip.faceRequested.connect(lambda f: self.select_face(f if f >= 0 else None))
        ip.zoomRequested.connect(self.zoom_to_face)
        ip.labRequested.connect(self.open_lab)
        ip.diagnosticsChanged.connect(self.update_inspector_view)
        ip.lamChanged.connect(lambda _lam: self.update_inspector_view())
        self.analysisShown.connect(self._session_shown)

        self.jobs.started.connect(self._job_started)
        self.jobs.progress.connect(self._job_progress)
        self.jobs.finished.connect(self._job_finished)
        self.jobs.failed.connect(self._job_failed)
        self.jobs.cancelled.connect(self._job_cancelled)
        self.jobs.busyChanged.connect(self._busy_changed)
        self.line_jobs.finished.connect(self._lines_finished)
        self.line_jobs.failed.connect(self._lines_failed)
        self.line_jobs.busyChanged.connect(self._lines_busy)
        self.line_jobs.cancelled.connect(self._lines_cancelled)
        self.compare_line_jobs.cancelled.connect(self._compare_lines_cancelled)
        self.compare_jobs.cancelled.connect(self._compare_cancelled)
        self.compare_line_jobs.finished.connect(self._compare_lines_finished)
        self.compare_line_jobs.failed.connect(self._lines_failed)
        self.compare_line_jobs.busyChanged.connect(self._lines_busy)
        self.compare_jobs.progress.connect(self._compare_progress)
        self.compare_jobs.finished.connect(self._compare_finished)
        self.compare_jobs.failed.connect(self._compare_failed)
        self.compare_jobs.busyChanged.connect(self._lines_busy)

    # ================================================================== opening
    def open_path(self, path) -> None:
        p = Path(path)
        self.open_source(file_source(p))

    def open_source(self, source: Source) -> None:
        """Open a mesh: shown as soon as it is loaded, coloured when its analysis is done."""
        if self._pending_session is not None and self._pending_session["source_key"] != source.key:
            self._pending_session = None  # another mesh was opened before the session's was shown
        self.source = source
        self._open_t0 = time.perf_counter()
        self.first_frame_seconds = None
        self._new_mesh_pending = True
        self.setWindowTitle(f"congviz — {source.label}")
        if source.path and source.key in self._meshes:
            self._add_recent(str(source.path))  # it opened before (unchanged file): to the top of Recent
        self.run()  # otherwise Recent and last_mesh are recorded once the mesh has loaded (_mesh_loaded)

    def open_dialog(self) -> None:
        start = str(Path(self.source.path).parent) if self.source is not None and self.source.path else ""
        path, _ = QFileDialog.getOpenFileName(self, "Open mesh", start, MESH_FILTER)
        if path:
            self.open_path(path)

    def _add_recent(self, path: str) -> None:
        recent = [p for p in self._recent() if p != path]
        recent.insert(0, path)
        self._recent_list = recent[:MAX_RECENT]
        if self.persist:
            self.qsettings.setValue("recent", self._recent_list)
            self.qsettings.setValue("last_mesh", path)
        self._update_recent_menu()

    def _recent(self) -> list[str]:
        if not hasattr(self, "_recent_list"):
            value = self.qsettings.value("recent", []) if self.persist else []
            if isinstance(value, str):
                value = [value]
            self._recent_list = [str(v) for v in (value or [])]
        return list(self._recent_list)

    def _update_recent_menu(self) -> None:
        self.recent_menu.clear()
        recent = self._recent()
        for p in recent:
            self.recent_menu.addAction(p, lambda p=p: self.open_path(p))
        self.recent_menu.setEnabled(bool(recent))

    def open_initial(self) -> None:
        """What ``congviz`` opens without arguments: the last mesh if it still exists, else a sample."""
        last = self.qsettings.value("last_mesh", "") if self.persist else ""
        if last and Path(str(last)).is_file():
            self.open_path(str(last))
        else:
            self.open_source(default_sample())

    # drag and drop -----------------------------------------------------------
    def dragEnterEvent(self, event):
        urls = event.mimeData().urls() if event.mimeData().hasUrls() else []
        if any(u.isLocalFile() for u in urls):
            event.acceptProposedAction()
        else:
            event.ignore()

    def dropEvent(self, event):
        for u in event.mimeData().urls():
            if u.isLocalFile():
                self.open_path(u.toLocalFile())
                event.acceptProposedAction()
                return
        event.ignore()

    # ================================================================== running
    def current_settings(self) -> AnalysisSettings:
        return self.settings_panel.settings()

    def _settings_changed(self) -> None:
        if self.settings_panel.auto_run.isChecked() and self.source is not None:
            self._debounce.start()

    def run(self) -> None:
        """Analyse the current mesh with the panel's settings (cached; cancels/queues a running job)."""
        self._debounce.stop()
        if self.source is None:
            return
        try:
            settings = self.current_settings()
        except AnalysisError as exc:
            self._error(str(exc))
            return
        key = (self.source.key, settings)
        if self.jobs.cached(key) is None:
            self.settings_panel.plot.clear(settings.max_iterations)
        self.jobs.submit(key, analysis_job(self.source, settings, self._meshes.get(self.source.key)))

    def denoise(self) -> None:
        """Analysis ▸ Denoise: the Fig. 11 repair in one step. Moves the vertices with the
        ``denoise`` weights and frees the boundary normals (they are noisy data too); the panel
        shows these settings, so the user sees and can change what was done."""
        sp = self.settings_panel
        try:
            s = denoise_settings(replace(self.current_settings(), method="congruence"))
        except AnalysisError as exc:  # e.g. a regularisation that is not a number
            self._error(str(exc))
            return
        sp.set_settings(s)
        self.run()

    def cancel(self) -> None:
        pending = self._debounce.isActive()
        self._debounce.stop()  # a setting changed < 150 ms ago: its run must not start after Cancel
        if pending and not self.jobs.busy:
            self._restore_last()  # the panel goes back to the settings of the result on screen
            self.settings_panel.status.setText(self._cancelled_text())
        self.jobs.cancel()
        self.line_jobs.cancel()
        self.compare_jobs.cancel()
        self.compare_line_jobs.cancel()

    @property
    def busy(self) -> bool:
        return (self.jobs.busy or self.line_jobs.busy or self.compare_jobs.busy or self.compare_line_jobs.busy
                or self._debounce.isActive()
                or self._pending_session is not None)

    def _job_started(self, key) -> None:
        self.settings_panel.status.setText("running…")

    def _job_progress(self, key, payload) -> None:
        if isinstance(payload, tuple) and payload and payload[0] == "mesh":
            _, source, mesh, warnings, drawn = payload
            try:
                if key == self.jobs.running_key:
                    self._mesh_loaded(source, mesh, warnings)
            finally:
                # release the worker once the queued paint events of the first frame are handled
                QTimer.singleShot(0, drawn.set)
            return
        if key != self.jobs.running_key:
            return
        if isinstance(payload, Progress):
            self.settings_panel.show_progress(payload.iteration, payload.max_iterations, payload.c, payload.n)
            self.status_res.setText(f"c = {payload.c:.3e}  n = {payload.n:.3e}")

    def _mesh_loaded(self, source, mesh, warnings) -> None:
        if source.path and source.key not in self._meshes:
            self._add_recent(str(source.path))  # only meshes that opened (a failed open is not remembered)
        self._meshes[source.key] = (mesh, warnings)
        while len(self._meshes) > 4:
            self._meshes.pop(next(iter(self._meshes)))
        if self.source is not None and source.key == self.source.key and source.key != self._shown_key:
            self._show_bare_mesh(source.key, mesh)
        self.settings_panel.progress.setFormat("optimising…")

    def _show_bare_mesh(self, key, mesh) -> None:
        """Show the mesh as soon as it is loaded (first frame), uncoloured until its analysis is done."""
        self._shown_key = key
        self.analysis = None
        self.lines = None
        self._clear_selection(render=False)  # one frame only, rendered in the next turn of the loop
        self.viewport.show_mesh(mesh, render=False)
        self.viewport.render_soon()
        self._set_mesh_status(mesh)
        self._first_frame()
        self.meshShown.emit(mesh)

    def _first_frame(self) -> None:
        if self.first_frame_seconds is None:
            self.first_frame_seconds = time.perf_counter() - self._open_t0

    def _job_finished(self, key, analysis) -> None:
        source_key = key[0]
        reset_camera = source_key != self._shown_key
        self._shown_key = source_key
        self._new_mesh_pending = False
        if self.analysis is not analysis:
            self.lines = None
            self._user_clim.clear()  # a user range lasts for one result; a locked one for all
        if reset_camera:
            self._clear_selection(render=False)  # refresh() below renders the frame
        self.analysis = analysis
        if self.source is not None and self.source.key == source_key:
            self._last = (analysis, self.source, source_key)
        self.overlay_panel.set_t_max(offset_range(analysis.mesh))
        self.settings_panel.plot.set_history(analysis.history, analysis.settings.max_iterations)
        self.settings_panel.status.setText(self._run_text(analysis))
        self._set_mesh_status(analysis.mesh)
        self.status_res.setText(f"c = {analysis.residual_c:.3e}  n = {analysis.residual_n:.3e}")
        self._set_noise_status(analysis)
        self.status_time.setText(f"last run {analysis.seconds:.2f} s")
        self.refresh(reset_camera=reset_camera, render_soon=True)  # the new colours: their own event
        self._first_frame()
        for w in analysis.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if self.selected_face is not None:
            self.select_face(self.selected_face)  # the same face of the new result
        self.analysisShown.emit(analysis)
        self.request_lines()
        self.request_compare()
        self._maybe_idle()

    def _set_noise_status(self, analysis) -> None:
        """The red status-bar hint when the run found the vertices noisy (the warning as tooltip)."""
        noisy = bool(analysis.summary()["noisy"]) and not analysis.settings.move_vertices
        self.status_noise.setText("noisy vertices: try Analysis ▸ Denoise" if noisy else "")
        self.status_noise.setToolTip(next((w for w in analysis.warnings if "--denoise" in w), ""))
        self.status_noise.setVisible(noisy)

    @staticmethod
    def _run_text(a) -> str:
        s = a.settings
        if s.method != "congruence":
            return f"{s.method}: {a.seconds:.2f} s"
        its = f"{a.iterations} iteration" + ("" if a.iterations == 1 else "s")
        text = f"v{s.normality}: c = {a.residual_c:.3e}, n = {a.residual_n:.3e}, {its}, {a.seconds:.2f} s"
        if not a.converged:
            text += " (not converged)"
        text += "\n" + tradeoff_text(a.summary())
        d = a.displacement_stats()
        if d is not None:
            text += f"\nvertices moved: max {d['max_edge']:.3f}, RMS {d['rms_edge']:.3f} edge lengths"
        if a.warnings:
            text += "\n" + "\n".join(a.warnings)
        return text

    def _job_failed(self, key, message) -> None:
        self._new_mesh_pending = False
        self._pending_session = None
        self._restore_last()
        self.settings_panel.status.setText(f"failed: {message}")
        self._error(message)
        self._maybe_idle()

    def _job_cancelled(self, key) -> None:
        if self.jobs.pending_key is None:
            self._pending_session = None
            self._restore_last()
            self.settings_panel.status.setText(self._cancelled_text())
        self._maybe_idle()

    def _cancelled_text(self) -> str:
        return "cancelled; the previous result is kept" if self._last is not None else "cancelled"

    def _restore_last(self) -> None:
        """Back to the last result shown (after a failed or cancelled run): nothing the user had is lost."""
        if self._last is None:
            return
        analysis, source, key = self._last
        self.source = source
        self.settings_panel.set_settings(analysis.settings)
        self.setWindowTitle(f"congviz — {source.label}")
        if self.analysis is None:
            self.analysis = analysis
            self._shown_key = key
            self._set_mesh_status(analysis.mesh)
            self.status_res.setText(f"c = {analysis.residual_c:.3e}  n = {analysis.residual_n:.3e}")
            self._set_noise_status(analysis)
            self.settings_panel.plot.set_history(analysis.history, analysis.settings.max_iterations)
            self.refresh(reset_camera=True)

    def _busy_changed(self, busy: bool) -> None:
        self.settings_panel.set_running(busy)
        if not busy:
            self._maybe_idle()

    def _error(self, message: str) -> None:
        self.errors.append(message)
        self.runFailed.emit(message)
        QMessageBox.critical(self, "congviz", message)

    def _maybe_idle(self) -> None:
        if not self.busy:
            QTimer.singleShot(0, self._emit_idle)

    def _emit_idle(self) -> None:
        if not self.busy:
            self.idle.emit()

    # ================================================================== lines
    def lines_spacing(self) -> float | None:
        if self.analysis is None:
            return None
        return self.analysis.mesh.bounding_box_diagonal / self.overlay_panel.density.value()

    def request_lines(self) -> None:
        kind = self.overlay_panel.lines_kind()
        if self.analysis is None or not kind:
            self.line_jobs.cancel()
            if self.lines is not None:
                self.lines = None
                self.refresh()
            self.overlay_panel.lines_status.setText("")
            return
        spacing = self.lines_spacing() or default_line_spacing(self.analysis.mesh)
        key = (id(self.analysis), kind, round(spacing, 12))
        self._lines_for = self.analysis
        self._keep_key_owner("_line_key_owners", self.analysis, 16)  # = the line cache size
        self.overlay_panel.lines_status.setText("tracing lines…")
        self.line_jobs.submit(key, lines_job(self.analysis, kind, spacing))

    def _keep_key_owner(self, attr: str, obj, n: int) -> None:
        """Cached line results are keyed by ``id(obj)``: keep the last ``n`` keyed objects alive so
        their ids cannot be reused by a new object (which would get stale lines)."""
        owners = [x for x in getattr(self, attr, []) if x is not obj]
        setattr(self, attr, (owners + [obj])[-n:])

    def _lines_finished(self, key, polylines) -> None:
        if self.analysis is None or key[0] != id(self.analysis):
            return
        self.lines = polylines
        self.overlay_panel.lines_status.setText(f"{polylines.n_lines} lines")
        self.refresh()
        self.linesShown.emit(polylines)
        self._maybe_idle()

    def _lines_failed(self, key, message) -> None:
        self.lines_error = message
        self.overlay_panel.lines_status.setText(f"lines failed: {message}")
        self._maybe_idle()

    def _lines_cancelled(self, key) -> None:
        if self.line_jobs.pending_key is None:  # not replaced by a newer request
            self.overlay_panel.lines_status.setText(
                f"{self.lines.n_lines} lines" if self.lines is not None else "lines cancelled")
        self._maybe_idle()

    def _compare_lines_cancelled(self, key) -> None:
        if self.compare_page is not None and self.compare_line_jobs.pending_key is None:
            self.compare_page.status.setText("lines cancelled")
        self._maybe_idle()

    def _compare_cancelled(self, key) -> None:
        if self.compare_page is not None and self.compare_jobs.pending_key is None:
            self.compare_page.status.setText("cancelled")
        self._maybe_idle()

    def _lines_busy(self, busy: bool) -> None:
        if not busy:
            self._maybe_idle()

    # ================================================================== display
    def quantity(self) -> str:
        return self.display_panel.current_quantity()

    def set_quantity(self, q: str) -> None:
        if q not in QUANTITIES:
            raise KeyError(q)
        if self.display_panel.current_quantity() != q:
            self.display_panel.set_quantity(q)  # re-enters through quantityChanged
            return
        self.quantity_actions[q].setChecked(True)
        self.display_panel.set_lock(q in self._locked)
        self.display_panel.set_symmetric(self._symmetric.get(q, is_signed(q)))
        self.refresh()

    def _cmap_changed(self, name: str) -> None:
        q = self.quantity()
        if name:
            self._cmap[q] = name
        else:
            self._cmap.pop(q, None)
        self.refresh()

    def _symmetric_changed(self, on: bool) -> None:
        self._symmetric[self.quantity()] = on
        self.refresh()

    def clim_for(self, q: str) -> tuple[float, float] | None:
        """The colour range of ``q``: locked, else user-set, else automatic."""
        if q in self._locked:
            return self._locked[q]
        if q in self._user_clim:
            return self._user_clim[q]
        if self.analysis is None:
            return None
        return auto_range(display_quantity(self.analysis, q), symmetric=self._symmetric.get(q, is_signed(q)))

    def set_user_range(self, lo: float, hi: float) -> None:
        if not valid_range(lo, hi):
            self.statusBar().showMessage(f"colour range {lo:g} … {hi:g} not used: it must be finite, "
                                         f"low below high, and not wider than {MAX_RANGE:g}", 8000)
            if self.shown_clim is not None:
                self.display_panel.show_range(*self.shown_clim)
            return
        q = self.quantity()
        self._user_clim[q] = (float(lo), float(hi))
        if q in self._locked:
            self._locked[q] = (float(lo), float(hi))
        self.refresh()

    def _range_dragged(self, lo: float, hi: float) -> None:
        """Live update while a histogram handle is dragged (lookup table only)."""
        if self.analysis is None or not valid_range(lo, hi):
            return
        self.viewport.show_analysis(self.analysis, self.scene_options(clim=(lo, hi)), self.lines)
        self.display_panel.show_range(lo, hi)

    def auto_range(self) -> None:
        q = self.quantity()
        self._user_clim.pop(q, None)
        self._locked.pop(q, None)
        self.display_panel.set_lock(False)
        self.refresh()

    def set_lock(self, locked: bool) -> None:
        q = self.quantity()
        if locked:
            clim = self.clim_for(q)
            if clim is not None:
                self._locked[q] = clim
        else:
            self._locked.pop(q, None)
        self.display_panel.set_lock(locked)
        self.refresh()

    def scene_options(self, clim=None) -> SceneOptions:
        q = self.quantity()
        op = self.overlay_panel
        return SceneOptions(
            show=q, cmap=self._cmap.get(q) or default_cmap(q), clim=clim or self.clim_for(q),
            symmetric=self._symmetric.get(q, is_signed(q)), edges=op.edges.isChecked(),
            normals=op.normals.isChecked(), crosses=op.crosses.isChecked(), offset=op.offset.isChecked(),
            t=op.t(),
        )

    def refresh(self, reset_camera: bool = False, render_soon: bool = False) -> None:
        """Redraw the current analysis with the current display options (``render_soon``: the
        frame is rendered in the next turn of the event loop, not inside this call)."""
        a = self.analysis
        if a is None or self.viewport.closed:
            return
        opt = self.scene_options().resolved(a)
        self.shown_clim = opt.clim
        self.viewport.show_analysis(a, opt, self.lines, reset_camera=reset_camera, render=not render_soon)
        if render_soon:
            self.viewport.render_soon()
        dp = self.display_panel
        dp.show_range(*opt.clim)
        dp.histogram.set_data(display_quantity(a, opt.show), opt.clim, opt.cmap, bool(opt.symmetric))
        dp.legend.setText(quantity_title(opt.show, a.settings.normality, a.settings.method))
        self._update_cmap_combo(opt.cmap)
        if self.compare_mode:
            self.refresh_compare()
        self._good_display = self._display_state()

    def _display_state(self) -> tuple:
        return (dict(self._user_clim), dict(self._locked), dict(self._symmetric), dict(self._cmap))

    def recover_from_error(self) -> None:
        """Called by the exception hook (:mod:`congviz.app.errors`) after an unexpected error in a
        slot: back to the display state of the last successful redraw; an unfinished session is
        dropped (so nothing waits for it). The analysis, lines and mesh on screen are kept."""
        self._pending_session = None
        good = getattr(self, "_good_display", None)
        if good is not None and good != self._display_state():
            self._user_clim, self._locked, self._symmetric, self._cmap = (dict(x) for x in good)
            q = self.quantity()
            self.display_panel.set_lock(q in self._locked)
            self.display_panel.set_symmetric(self._symmetric.get(q, is_signed(q)))
            try:
                self.refresh()
            except Exception:  # noqa: BLE001 - the last resort: automatic ranges
                self._user_clim.clear()
                self._locked.clear()
                self.refresh()
        self._maybe_idle()

    def _update_cmap_combo(self, cmap: str) -> None:
        combo = self.display_panel.cmap
        want = self._cmap.get(self.quantity(), "")
        i = combo.findData(want)
        if i >= 0 and combo.currentIndex() != i:
            combo.blockSignals(True)
            combo.setCurrentIndex(i)
            combo.blockSignals(False)

    def _set_mesh_status(self, mesh) -> None:
        self.status_mesh.setText(f"{mesh.name or 'mesh'}: {mesh.n_faces} faces, {mesh.n_vertices} vertices")
        try:
            dof = mesh.degrees_of_freedom
        except Exception:  # noqa: BLE001 - a status label must never break the window
            dof = "?"
        self.status_dof.setText(f"d.o.f. 2χ−b = {dof}")

    # ================================================================== face inspector
    def select_face(self, face: int | None, zoom: bool = False) -> bool:
        """Select ``face`` (None clears) in every view: inspector numbers, highlight, diagnostics."""
        if face is None or self.analysis is None:
            self._clear_selection()
            return face is None
        try:
            self.report = face_report(self.analysis, int(face))
        except (IndexError, ValueError) as exc:  # out of range, or FaceReportError
            self._error(str(exc))
            return False
        self.selected_face = int(face)
        self.inspector_panel.show_report(self.report)
        self.inspector_dock.show()
        self.inspector_dock.raise_()
        self._update_compare_reports()
        self.update_inspector_view()
        if zoom:
            self.zoom_to_face()
        self.statusBar().showMessage(f"face {face}: H = {self.report.values['H']:.6g}, "
                                     f"K = {self.report.values['K']:.6g}", 5000)
        self.faceSelected.emit(int(face))
        return True

    def _clear_selection(self, render: bool = True) -> None:
        had = self.selected_face is not None
        self.selected_face = None
        self.report = None
        self.compare_reports = []
        self.inspector_panel.show_report(None)
        self.viewport.set_surface_opacity(1.0, render=False)
        self.viewport.show_extra({}, render=render)
        if self.compare_page is not None:
            self.compare_page.view.show_extra([{} for _ in self.compare_page.view.active_views()])
        if had:
            self.faceSelected.emit(-1)

    def inspector_objects(self, report=None) -> dict:
        """The inspector's PyVista objects for ``report`` (default: the selected face)."""
        rep = self.report if report is None else report
        if rep is None:
            return {}
        ip = self.inspector_panel
        return inspector_scene(rep, ip.lam(), ip.diagnostics(), ip.extent_faces())

    def update_inspector_view(self) -> None:
        """Redraw the inspector's objects (after a selection, a toggle or a move of the λ slider)."""
        from congviz.scene.session import SEE_THROUGH_OPACITY

        see = self.report is not None and self.inspector_panel.see_through.isChecked()
        opacity = SEE_THROUGH_OPACITY if see else 1.0
        self.viewport.set_surface_opacity(opacity, render=False)
        self.viewport.show_extra(self.inspector_objects())
        if self.compare_page is not None:
            for vp in self.compare_page.view.views:
                vp.set_surface_opacity(opacity, render=False)
            if self.compare_mode:
                self.compare_page.view.show_extra([self.inspector_objects(r) for r in self.compare_reports])

    def zoom_to_face(self) -> None:
        if self.report is None:
            return
        if self.compare_mode and self.compare_page is not None:
            cv = self.compare_page.view
            cv.views[0].zoom_to(face_view(self.report, cv.views[0].view_direction(),
                                          self.inspector_panel.extent_faces()), render=False)
            cv.render_all()
        else:
            self.viewport.zoom_to(face_view(self.report, self.viewport.view_direction(),
                                            self.inspector_panel.extent_faces()))

    # ================================================================== compare mode
    def compare_variants(self) -> tuple:
        if self.compare_page is not None:
            return self.compare_page.chooser.variants()
        from congviz.app.compare import DEFAULT_VARIANTS

        return tuple(self._compare_variants or DEFAULT_VARIANTS)

    def set_compare_variants(self, variants) -> None:
        self._compare_variants = tuple(variants)
        if self.compare_page is not None:
            self.compare_page.chooser.set_variants(variants)

    def _ensure_compare_page(self):
        if self.compare_page is None:
            from congviz.app.compare import ComparePage

            self.compare_page = ComparePage(self)
            for vp in self.compare_page.view.views:
                vp.up = self.viewport.up
            if self._compare_variants:
                self.compare_page.chooser.set_variants(self._compare_variants)
            self.compare_page.view.facePicked.connect(self.select_face)
            self.compare_page.chooser.changed.connect(self.request_compare)
            self.stack.addWidget(self.compare_page)
        return self.compare_page

    def set_compare_mode(self, on: bool) -> None:
        """Two to four linked views side by side (View ▸ Compare mode)."""
        on = bool(on)
        if self.act_compare.isChecked() != on:
            self.act_compare.setChecked(on)  # re-enters through toggled
            return
        if on == self.compare_mode:
            return
        cam = self.camera_state()
        self.compare_mode = on
        if on:
            page = self._ensure_compare_page()
            self.stack.setCurrentWidget(page)
            page.view.set_camera_state(cam)
            self.request_compare()
        else:
            self.compare_jobs.cancel()
            self.stack.setCurrentWidget(self.viewport.widget)
            self.viewport.set_camera_state(cam)
            self._maybe_idle()

    def request_compare(self) -> None:
        if not self.compare_mode or self.analysis is None or self.source is None:
            return
        from congviz.app.compare import compare_job, variant_settings

        variants = self.compare_variants()
        base = self.analysis.settings
        key = (self.source.key, base, variants)
        known = {}
        for v in variants:
            s = variant_settings(base, v)
            hit = self.analysis if s == base else self.jobs.cached((self.source.key, s))
            if hit is not None:
                known[s] = hit
        self.compare_page.status.setText("computing…")
        self.compare_jobs.submit(key, compare_job(self.source, base, variants,
                                                  self._meshes.get(self.source.key), known))

    def _compare_progress(self, key, payload) -> None:
        if self.compare_page is not None and isinstance(payload, tuple) and payload and payload[0] == "variant":
            _, i, n, v = payload
            self.compare_page.status.setText(f"computing {v} ({i + 1}/{n})…")

    def _compare_finished(self, key, result) -> None:
        if (self.compare_page is None or self.source is None or key[0] != self.source.key
                or tuple(result.variants) != tuple(self.compare_variants())):
            return
        if self.compare_result is not result:
            self.compare_lines = None
        self.compare_result = result
        self.compare_page.status.setText("")
        self._update_compare_reports()
        self.refresh_compare()
        self.request_compare_lines()
        self.update_inspector_view()
        self.compareShown.emit(result)
        self._maybe_idle()

    def request_compare_lines(self) -> None:
        """Trace the overlay lines of every compare view (one job for all views, newest wins)."""
        r = self.compare_result
        kind = self.overlay_panel.lines_kind()
        if not self.compare_mode or r is None or self.analysis is None:
            return
        if not kind:
            self.compare_line_jobs.cancel()
            if self.compare_lines is not None:
                self.compare_lines = None
                self.refresh_compare()
            return
        spacing = self.lines_spacing() or default_line_spacing(self.analysis.mesh)
        key = (id(r), kind, round(spacing, 12))
        self._keep_key_owner("_compare_line_owners", r, 4)  # = the cache size
        self.compare_page.status.setText("tracing lines…")
        self.compare_line_jobs.submit(key, compare_lines_job(r.analyses, kind, spacing))

    def _compare_lines_finished(self, key, lines) -> None:
        if self.compare_result is None or key[0] != id(self.compare_result) or lines is None:
            return
        self.compare_lines = lines
        if self.compare_page is not None:
            self.compare_page.status.setText("/".join(str(pl.n_lines) for pl in lines) + " lines")
        self.refresh_compare()
        self.compareLinesShown.emit(lines)
        self._maybe_idle()

    def _compare_failed(self, key, message) -> None:
        if self.compare_page is not None:
            self.compare_page.status.setText(f"failed: {message}")
        self._error(message)
        self._maybe_idle()

    def _update_compare_reports(self) -> None:
        r = self.compare_result
        self.compare_reports = []
        if r is None or self.selected_face is None:
            return
        try:
            self.compare_reports = [face_report(a, self.selected_face) for a in r.analyses]
        except (IndexError, ValueError):  # out of range, or FaceReportError: no inspector objects there
            self.compare_reports = []

    def compare_clim(self) -> tuple[float, float] | None:
        """The one colour range of every compare view: locked/user range, else over all variants."""
        from congviz.app.compare import shared_range

        q = self.quantity()
        if q in self._locked:
            return self._locked[q]
        if q in self._user_clim:
            return self._user_clim[q]
        if self.compare_result is None:
            return None
        return shared_range(self.compare_result.analyses, q, self._symmetric.get(q, is_signed(q)))

    def refresh_compare(self) -> None:
        r = self.compare_result
        if not self.compare_mode or r is None or self.compare_page is None or not r.analyses:
            return
        if tuple(r.variants) != tuple(self.compare_variants()):
            return
        from congviz.app.compare import compare_options

        clim = self.compare_clim()
        opts = [self.scene_options(clim=clim).resolved(a) for a in r.analyses]
        opts = compare_options(opts, opts[0].clim)
        self.compare_clim_shown = opts[0].clim
        kind = self.overlay_panel.lines_kind()
        lines = self.compare_lines if kind else None
        self.compare_page.view.show_result(r, opts, lines)
        if self.analysis is not None:  # the panel shows the one range of the compare views
            dp, o = self.display_panel, opts[0]
            dp.show_range(*o.clim)
            dp.histogram.set_data(display_quantity(self.analysis, o.show), o.clim, o.cmap, bool(o.symmetric))

    # ================================================================== camera
    def current_viewport_widget(self):
        if self.compare_mode and self.compare_page is not None:
            return self.compare_page.view.views[0].widget
        return self.viewport.widget

    def camera_state(self) -> dict:
        if self.compare_mode and self.compare_page is not None:
            return self.compare_page.view.camera_state()
        return self.viewport.camera_state()

    def set_camera_state(self, state: dict) -> None:
        if self.compare_mode and self.compare_page is not None:
            self.compare_page.view.set_camera_state(state)
        else:
            self.viewport.set_camera_state(state)

    def reset_camera(self) -> None:
        self.standard_view("iso")

    def up_axis(self) -> str:
        return self.viewport.up

    def set_up_axis(self, axis: str) -> None:
        """The axis pointing up in the isometric view (View ▸ Up axis); resets the camera to it."""
        from congviz.scene.mesh import UP_AXES

        if axis not in UP_AXES:
            return
        self.viewport.up = axis
        if self.compare_page is not None:
            for vp in self.compare_page.view.views:
                vp.up = axis
        act = self.up_actions.get(axis)
        if act is not None and not act.isChecked():
            act.setChecked(True)
        if self.persist:
            self.qsettings.setValue("up_axis", axis)
        self.reset_camera()

    def standard_view(self, name: str) -> None:
        if self.compare_mode and self.compare_page is not None:
            self.compare_page.view.views[0].view(name)
            self.compare_page.view.render_all()
        else:
            self.viewport.view(name)

    def copy_camera(self) -> str:
        from congviz.scene.session import camera_to_text

        text = camera_to_text(self.camera_state())
        QApplication.clipboard().setText(text)
        self.statusBar().showMessage("camera copied", 3000)
        return text

    def paste_camera(self, text: str | None = None) -> bool:
        from congviz.scene.session import SessionError, camera_from_text

        if text is None:
            text = QApplication.clipboard().text()
        try:
            state = camera_from_text(text)
        except SessionError as exc:
            self._error(str(exc))
            return False
        self.set_camera_state(state)
        return True

    # ================================================================== sessions
    def save_session_dialog(self) -> None:
        if self.source is None:
            self._error("nothing to save: no mesh is open")
            return
        stem = Path(self.source.label).stem
        path, _ = QFileDialog.getSaveFileName(self, "Save session", f"{stem}.congviz.json",
                                              "congviz sessions (*.json)")
        if path:
            self.save_session(path)

    def save_session(self, path) -> bool:
        from congviz.app.session import session_from_window
        from congviz.scene.session import SessionError, write_session

        try:
            write_session(session_from_window(self, path), path)
        except AnalysisError as exc:  # the panel holds an invalid setting: nothing is written
            self._error(f"{path}: not saved: {exc}")
            return False
        except (SessionError, OSError) as exc:
            self._error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    def open_session_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open session", "", "congviz sessions (*.json);;All files (*)")
        if path:
            self.open_session(path)

    def open_session(self, path) -> bool:
        """Reopen a session file; a changed mesh opens with a warning, a bad file is an error."""
        from congviz.app.session import apply_to_window
        from congviz.scene.session import SessionError, read_session

        try:
            data = read_session(path)
            warnings = apply_to_window(self, data, path)
        except SessionError as exc:
            self._error(str(exc))
            return False
        for w in warnings:
            self._warn(w)
        return True

    def _session_shown(self, analysis) -> None:
        """Finish opening a session once its analysis is on screen: ranges, face, λ, camera, compare."""
        data = self._pending_session
        if data is None or self.source is None or self.source.key != data["source_key"]:
            return
        self._pending_session = None
        q = data["quantity"]
        self._user_clim.update({k: tuple(v) for k, v in data["user_ranges"].items()})
        self.set_quantity(q)
        self.display_panel.set_lock(q in self._locked)
        self.display_panel.set_symmetric(self._symmetric.get(q, is_signed(q)))
        ins = data["inspector"]
        if ins["face"] is not None:
            if self.select_face(ins["face"]):
                self.inspector_panel.set_lam(ins["lambda"])
        self.refresh()
        if data["camera"] is not None:
            self.viewport.set_camera_state(data["camera"])
        if data["compare"]["enabled"]:
            self.set_compare_mode(True)
        elif self.compare_mode:
            self.set_compare_mode(False)
        self._maybe_idle()

    def _warn(self, message: str) -> None:
        self.warnings.append(message)
        print(f"warning: {message}", file=sys.stderr)
        QMessageBox.warning(self, "congviz", message)

    def export_lines_dialog(self) -> None:
        if self.lines is None or self.lines.n_lines == 0:
            self._error("no lines to export: choose principal or asymptotic lines in the Overlays panel")
            return
        stem = Path(self.analysis.mesh.name or "lines").stem
        path, _ = QFileDialog.getSaveFileName(self, "Export lines", f"{stem}_{self.overlay_panel.lines_kind()}.vtp",
                                              "VTK poly data (*.vtp)")
        if path:
            self.export_lines(path)

    def export_lines(self, path) -> bool:
        from congviz.scene.lines import save_vtp

        if self.lines is None:
            self._error("no lines to export")
            return False
        path = Path(path)
        if path.suffix.lower() != ".vtp":
            path = path.with_suffix(".vtp")
        try:
            save_vtp(self.lines, path)
        except OSError as exc:
            self._error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    # ================================================================== output
    def save_dialog(self) -> None:
        if self.analysis is None:
            self._error("nothing to save: no analysis yet")
            return
        stem = Path(self.analysis.mesh.name or "result").stem
        path, _ = QFileDialog.getSaveFileName(self, "Save results", f"{stem}.npz",
                                              "congviz results (*.npz);;PLY with face attributes (*.ply)")
        if path:
            self.save_results(path)

    def save_results(self, path) -> bool:
        if self.analysis is None:
            self._error("nothing to save: no analysis yet")
            return False
        try:
            self.analysis.save(path)
        except (AnalysisError, OSError) as exc:
            self._error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    #: File ▸ Export data: file dialog filters and their suffixes (the formats of ``analyze --out``).
    DATA_FILTERS = {"VTK poly data, cell data and point normals, for ParaView (*.vtp)": ".vtp",
                    "CSV, one row per face (*.csv)": ".csv"}

    def export_data_dialog(self) -> None:
        if self.analysis is None:
            self._error("nothing to export: no analysis yet")
            return
        stem = Path(self.analysis.mesh.name or "result").stem
        path, chosen = QFileDialog.getSaveFileName(self, "Export data", f"{stem}.vtp", ";;".join(self.DATA_FILTERS))
        if path:
            if Path(path).suffix.lower() not in self.DATA_FILTERS.values():
                path = str(Path(path).with_suffix(self.DATA_FILTERS.get(chosen, ".vtp")))
            self.export_data(path)

    def export_data(self, path) -> bool:
        """Write the analysis on screen as ``.vtp`` or ``.csv`` (:func:`congviz.core.export.write_result`)."""
        from congviz.core.export import write_result

        if self.analysis is None:
            self._error("nothing to export: no analysis yet")
            return False
        try:
            write_result(self.analysis, path)
        except (AnalysisError, OSError) as exc:
            self._error(str(exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    def export_dialog(self) -> None:
        if self.analysis is None:
            self._error("nothing to export: no analysis yet")
            return
        w = self.viewport.widget
        dlg = ExportDialog(self, (w.width(), w.height()))
        if dlg.exec() != QDialog.DialogCode.Accepted:
            return
        stem = Path(self.analysis.mesh.name or "congviz").stem
        path, _ = QFileDialog.getSaveFileName(self, "Export screenshot", f"{stem}_{self.quantity()}.png",
                                              "PNG images (*.png)")
        if path:
            self.export_screenshot(path, (dlg.width_box.value(), dlg.height_box.value()),
                                   dlg.transparent.isChecked())

    def export_screenshot(self, path, size=None, transparent: bool = False) -> bool:
        """The viewport (current camera and overlays) rendered off-screen at ``size`` to a PNG."""
        from congviz.scene.render import render_analysis

        if self.analysis is None:
            return False
        if size is None:
            size = (self.viewport.widget.width(), self.viewport.widget.height())
        path = Path(path)
        if path.suffix.lower() != ".png":
            path = path.with_suffix(".png")
        opt = self.scene_options().resolved(self.analysis)
        try:
            if self.report is None:
                render_analysis(self.analysis, opt.show, out=path, size=size, clim=opt.clim,
                                camera=self.viewport.camera_position(), lines=self.lines, options=opt,
                                transparent=transparent)
            else:
                from congviz.scene.session import render_view

                render_view(self.analysis, opt, self.lines, self.inspector_objects(), self.viewport.camera_state(),
                            size, path, transparent=transparent, surface_opacity=self.viewport.surface_opacity)
        except OSError as exc:
            self._error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    def save_window_screenshot(self, path) -> bool:
        """The whole window (panels included) as a PNG, written atomically; raises
        :class:`~congviz.core.atomic.OutputError` naming ``path`` and the reason."""
        from qtpy.QtCore import QBuffer, QByteArray, QIODevice

        from congviz.core.atomic import OutputError, atomic_write_bytes

        self.viewport.plotter.render()
        data = QByteArray()
        buf = QBuffer(data)
        buf.open(QIODevice.WriteOnly)
        ok = self.grab().save(buf, "PNG")
        buf.close()
        if not ok or data.size() == 0:
            raise OutputError(f"{path}: cannot write: Qt could not encode the window as PNG")
        atomic_write_bytes(path, bytes(data))
        return True

    # ================================================================== persistence
    def _restore(self) -> None:
        q = self.qsettings
        try:
            s = AnalysisSettings.from_dict(json.loads(str(q.value("analysis_settings", "{}"))))
            self.settings_panel.set_settings(replace(s, move_vertices=False))
        except (AnalysisError, ValueError, TypeError):
            pass
        quantity = str(q.value("quantity", "H"))
        if quantity in QUANTITIES:
            self.display_panel.set_quantity(quantity)
        try:
            self._cmap = {k: str(v) for k, v in json.loads(str(q.value("cmaps", "{}"))).items()}
        except (ValueError, AttributeError):
            self._cmap = {}
        op = self.overlay_panel
        for name in ("edges", "normals", "crosses"):
            getattr(op, name).setChecked(str(q.value(f"overlay_{name}", "false")).lower() == "true")
        op.set_lines_kind(str(q.value("lines", "")))
        up = str(q.value("up_axis", "z"))
        if up in self.up_actions and up != "z":
            self.viewport.up = up
            self.up_actions[up].setChecked(True)
        if q.value("state") is not None:
            self.restoreState(q.value("state"))

    def _save(self) -> None:
        q = self.qsettings
        try:
            q.setValue("analysis_settings", json.dumps(self.current_settings().to_dict()))
        except AnalysisError:
            pass
        q.setValue("quantity", self.quantity())
        q.setValue("cmaps", json.dumps(self._cmap))
        op = self.overlay_panel
        for name in ("edges", "normals", "crosses"):
            q.setValue(f"overlay_{name}", "true" if getattr(op, name).isChecked() else "false")
        q.setValue("lines", op.lines_kind())
        q.setValue("geometry", self.saveGeometry())
        q.setValue("state", self.saveState())
        q.sync()

    def showEvent(self, event):
        super().showEvent(event)
        # query the OpenGL capabilities (~60 ms) while the window is idle, not inside the first frame
        QTimer.singleShot(0, lambda: None if self.viewport.closed else self.viewport._choose_antialiasing())

    # ================================================================== closing
    def closeEvent(self, event):
        if self.persist:
            self._save()
        self._debounce.stop()
        self.jobs.shutdown(15000)
        self.line_jobs.shutdown(15000)
        self.compare_line_jobs.shutdown(15000)
        self.compare_jobs.shutdown(15000)
        self.viewport.close()
        for lab_window in getattr(self, "lab_windows", []):
            lab_window.close()
        if self.compare_page is not None:
            self.compare_page.view.close_views()
        gc.collect()  # VTK/Qt garbage is destroyed here, on the GUI thread
        super().closeEvent(event)

    # ================================================================== help
    def _show_conventions(self) -> None:
        QMessageBox.information(
            self, "Sign conventions",
            "Normals point outward on closed meshes (along the face winding on open ones).\n"
            "With the paper's Steiner formula dA^t/dA^0 = 1 − 2tH + t²K, a sphere of radius R has\n"
            "H = −1/R and K = 1/R²; k1 ≥ k2, k1 + k2 = 2H, k1·k2 = K.\n"
            "Residuals c and n are at unit average edge length; curvatures in the mesh's units.")

    def _show_about(self) -> None:
        from congviz import __version__

        QMessageBox.about(self, "About congviz",
                          f"congviz {__version__}\nDiscrete normal congruences and face curvatures of triangle "
                          "meshes (Sun, Jiang, Wallner, Pottmann).")
