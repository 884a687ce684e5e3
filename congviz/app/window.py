"""The main window: wires user actions to the core (through the worker) and to the viewport.

The window's state (the mesh :class:`~congviz.app.sources.Source`, the analysis and lines on
screen, the selected face, the job queues) is :class:`~congviz.app.state.WindowState`
(:attr:`MainWindow.state`); the numerics run in :class:`~congviz.app.worker.JobQueue` workers;
drawing is in :class:`~congviz.app.viewport.Viewport`. The rest lives in its own module: the colour
ranges and maps (:mod:`congviz.app.colours`, :attr:`MainWindow.colours`), compare mode
(:class:`congviz.app.compare.CompareController`), the File-menu actions
(:class:`congviz.app.file_actions.FileActions`, :attr:`MainWindow.files`), the menus
(:mod:`congviz.app.menus`) and the saved settings (:class:`congviz.app.settings.WindowPreferences`,
:attr:`MainWindow.prefs`).

Errors and warnings go to ``error_handler`` / ``warning_handler`` (constructor arguments, or
:meth:`MainWindow.set_error_handler`); by default a message box.
"""

from __future__ import annotations

import gc
import sys
import time
from dataclasses import replace
from pathlib import Path

from qtpy.QtCore import QSettings, Qt, QTimer, Signal
from qtpy.QtWidgets import QFileDialog, QMainWindow, QMessageBox, QStackedWidget

from congviz.app.camera import CameraControl
from congviz.app.colours import ColourState
from congviz.app.compare import CompareController
from congviz.app.file_actions import FileActions
from congviz.app.inspector import InspectorPanel, face_report, face_view, inspector_scene
from congviz.app.jobs import analysis_job
from congviz.app.lab import face_from_analysis
from congviz.app.lab import open_lab as open_lab_window
from congviz.app.line_overlay import LineOverlay
from congviz.app.menus import build_menus
from congviz.app.panels import DisplayPanel, OverlayPanel, SettingsPanel
from congviz.app.qtutil import add_dock
from congviz.app.settings import SettingsStore, WindowPreferences, default_settings_path
from congviz.app.sources import Source, default_sample, file_source
from congviz.app.state import WindowState
from congviz.app.status import StatusBar
from congviz.app.vertex_values import vertex_values_for
from congviz.app.viewport import Viewport
from congviz.core.analysis import AnalysisError, AnalysisSettings, denoise_settings
from congviz.core.io import SUPPORTED_EXTENSIONS
from congviz.core.optimize import Progress
from congviz.core.report import report_lines
from congviz.scene.mesh import (
    MAX_RANGE,
    QUANTITIES,
    SceneOptions,
    analysis_auto_range,
    analysis_summary,
    offset_range,
    quantity_title,
    shown_values,
    valid_range,
)
from congviz.scene.session import SEE_THROUGH_OPACITY

MESH_FILTER = "Meshes ({});;All files (*)".format(" ".join("*" + e for e in SUPPORTED_EXTENSIONS))


def _state_attribute(name: str, doc: str) -> property:
    """A read-only window attribute that is :attr:`MainWindow.state`'s ``name``."""
    return property(lambda self: getattr(self.state, name), doc=doc)


class MainWindow(QMainWindow):
    """The congviz viewer. ``persist=False`` neither reads nor writes the user's saved settings.

    ``error_handler(message)`` / ``warning_handler(message)`` receive every error and warning
    (default: a message box; ``congviz view --screenshot`` prints them instead).
    """

    analysisShown = Signal(object)
    linesShown = Signal(object)
    meshShown = Signal(object)
    faceSelected = Signal(int)  # -1: selection cleared
    compareShown = Signal(object)
    compareLinesShown = Signal(object)
    runFailed = Signal(str)
    idle = Signal()

    source = _state_attribute("source", "the mesh :class:`~congviz.app.sources.Source` open (or opening)")
    analysis = _state_attribute("analysis", "the :class:`~congviz.core.analysis.Analysis` on screen, or None")
    lines = _state_attribute("lines", "the traced lines on screen, or None")
    lines_error = _state_attribute("lines_error", "why the last line tracing failed (empty: it did not)")
    selected_face = _state_attribute("selected_face", "the selected face, or None")
    report = _state_attribute("report", "the inspector's FaceReport of the selected face, or None")
    jobs = _state_attribute("jobs", "the analyses' JobQueue")
    line_jobs = _state_attribute("line_jobs", "the line tracings' JobQueue")
    pending_session = _state_attribute("pending_session", "a session being opened, finished once its "
                                                          "analysis is on screen (else None)")

    def __init__(self, qsettings: QSettings | SettingsStore | None = None, persist: bool = True, parent=None,
                 *, error_handler=None, warning_handler=None):
        super().__init__(parent)
        self._error_handler = error_handler
        self._warning_handler = warning_handler
        self.setWindowTitle("congviz")
        self.setAcceptDrops(True)
        self.persist = persist
        #: the saved settings, written atomically when the window closes (:mod:`congviz.app.settings`)
        if isinstance(qsettings, QSettings):
            qsettings = SettingsStore.from_qsettings(qsettings)
        self.qsettings = qsettings if qsettings is not None else SettingsStore(default_settings_path())
        #: what the window keeps in :attr:`qsettings` (:class:`~congviz.app.settings.WindowPreferences`)
        self.prefs = WindowPreferences(self, self.qsettings, persist)
        #: the source, analysis, lines, selection and jobs (:class:`~congviz.app.state.WindowState`)
        self.state = WindowState(self)
        #: the up axis every mesh opens with (``congviz view --up``) instead of the file's
        self.forced_up: str | None = None
        self.first_frame_seconds: float | None = None
        self._open_t0 = 0.0
        #: the colour maps and ranges of every quantity (the public view state; :mod:`congviz.app.colours`)
        self.colours = ColourState()
        self.shown_clim: tuple[float, float] | None = None
        self.errors: list[str] = []
        self._histogram_pending = None  # histogram data waiting for its own event-loop turn (refresh)
        self.warnings: list[str] = []

        self.viewport = Viewport(self, progressive=True)
        self.viewport.pick_callbacks.append(self.select_face)
        self.stack = QStackedWidget(self)
        self.stack.addWidget(self.viewport.widget)
        self.setCentralWidget(self.stack)
        self.stack.setMinimumWidth(400)  # the 3D view keeps room when the window is small
        #: the traced lines over the view (:class:`~congviz.app.line_overlay.LineOverlay`)
        self.line_overlay = LineOverlay(self)
        #: compare mode: its page, variants, jobs and result (:class:`~congviz.app.compare.CompareController`)
        self.compare = CompareController(self)
        #: the camera and up axis of the view on screen (:class:`~congviz.app.camera.CameraControl`)
        self.camera = CameraControl(self)

        self.settings_panel = SettingsPanel()
        self.display_panel = DisplayPanel()
        self.overlay_panel = OverlayPanel()
        self.inspector_panel = InspectorPanel()
        left, right = Qt.DockWidgetArea.LeftDockWidgetArea, Qt.DockWidgetArea.RightDockWidgetArea
        self.docks = [add_dock(self, title, panel, area)
                      for title, panel, area in (("Analysis", self.settings_panel, left),
                                                 ("Display", self.display_panel, right),
                                                 ("Overlays", self.overlay_panel, right),
                                                 ("Inspector", self.inspector_panel, left))]
        self.inspector_dock = self.docks[-1]
        self.tabifyDockWidget(self.docks[0], self.inspector_dock)
        self.docks[0].raise_()
        self.resizeDocks([self.docks[0], self.docks[1]], [360, 440], Qt.Orientation.Horizontal)

        #: the status bar's labels (:class:`~congviz.app.status.StatusBar`)
        self.status = StatusBar(self.statusBar())
        #: the File-menu actions: sessions, saves and exports (:class:`~congviz.app.file_actions.FileActions`)
        self.files = FileActions(self)
        build_menus(self)
        self._connect()
        self._debounce = QTimer(self)
        self._debounce.setSingleShot(True)
        self._debounce.setInterval(150)
        self._debounce.timeout.connect(self.run)
        if self.persist:
            self.prefs.restore()
        self.resize(1400, 900)
        if self.persist and self.qsettings.value("geometry") is not None:
            self.restoreGeometry(self.qsettings.value("geometry"))

    # ================================================================== construction
    def open_lab(self):
        """Tools ▸ Face lab / the inspector's "Open in lab": a lab window on the selected face (its
        a_i and e_i), or on the generic preset when no face is selected."""
        face = None
        if self.report is not None and self.analysis is not None:
            face = face_from_analysis(self.analysis, self.report.face)
        version = self.analysis.settings.normality if self.analysis is not None else 2
        win = open_lab_window(None, face=face, version=version)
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
        dp.atChanged.connect(lambda _at: self.refresh())
        dp.histogram.rangeEdited.connect(self._range_dragged)
        op.changed.connect(self.refresh)
        op.linesChanged.connect(self.line_overlay.request)
        ip = self.inspector_panel
        ip.faceRequested.connect(lambda f: self.select_face(f if f >= 0 else None))
        ip.zoomRequested.connect(self.zoom_to_face)
        ip.labRequested.connect(self.open_lab)
        ip.diagnosticsChanged.connect(self.update_inspector_view)
        ip.lamChanged.connect(lambda _lam: self.update_inspector_view())
        op.linesChanged.connect(self.compare.request_lines)

        self.jobs.started.connect(self._job_started)
        self.jobs.progress.connect(self._job_progress)
        self.jobs.finished.connect(self._job_finished)
        self.jobs.failed.connect(self._job_failed)
        self.jobs.cancelled.connect(self._job_cancelled)
        self.jobs.busyChanged.connect(self._busy_changed)

    # ================================================================== opening
    def open_path(self, path) -> None:
        p = Path(path)
        self.open_source(file_source(p))

    def open_source(self, source: Source) -> None:
        """Open a mesh: shown as soon as it is loaded, coloured when its analysis is done."""
        self.state.open(source)
        self._open_t0 = time.perf_counter()
        self.first_frame_seconds = None
        self.setWindowTitle(f"congviz — {source.label}")
        self.camera.open_with_up(source)
        if source.path and source.key in self.state.meshes:
            self.prefs.add_recent(str(source.path))  # it opened before (unchanged file): to the top of Recent
        self.run()  # otherwise Recent and last_mesh are recorded once the mesh has loaded (_mesh_loaded)

    def open_dialog(self) -> None:
        start = str(Path(self.source.path).parent) if self.source is not None and self.source.path else ""
        path, _ = QFileDialog.getOpenFileName(self, "Open mesh", start, MESH_FILTER)
        if path:
            self.open_path(path)

    def open_initial(self) -> None:
        """What ``congviz`` opens without arguments: the last mesh if it still exists, else a sample."""
        last = self.prefs.last_mesh()
        if last and Path(last).is_file():
            self.open_path(last)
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
            self.report_error(str(exc))
            return
        key = (self.source.key, settings)
        if self.jobs.cached(key) is None:
            self.settings_panel.plot.clear(settings.max_iterations)
        self.jobs.submit(key, analysis_job(self.source, settings, self.state.cached_mesh(self.source.key)))

    def denoise(self) -> None:
        """Analysis ▸ Denoise: the Fig. 11 repair in one step. Moves the vertices with the
        ``denoise`` weights and frees the boundary normals (they are noisy data too); the panel
        shows these settings, so the user sees and can change what was done."""
        sp = self.settings_panel
        try:
            s = denoise_settings(replace(self.current_settings(), method="congruence"))
        except AnalysisError as exc:  # e.g. a regularisation that is not a number
            self.report_error(str(exc))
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
        self.compare.cancel()

    @property
    def busy(self) -> bool:
        helpers = self.compare, getattr(self, "vertex_values", None)  # app/compare.py, app/vertex_values.py
        return self.state.busy or self._debounce.isActive() or any(h is not None and h.busy for h in helpers)

    def _job_started(self, key) -> None:
        self.settings_panel.status.setText("running…")

    def _job_progress(self, key, payload) -> None:
        if isinstance(payload, tuple) and payload and payload[0] == "mesh":
            _, source, mesh, warnings, drawn, preview = payload
            try:
                if key == self.jobs.running_key:
                    self._mesh_loaded(source, mesh, warnings, preview)
            finally:
                # release the worker once the queued paint events of the first frame are handled
                QTimer.singleShot(0, drawn.set)
            return
        if key != self.jobs.running_key:
            return
        if isinstance(payload, Progress):
            self.settings_panel.show_progress(payload.iteration, payload.max_iterations, payload.c, payload.n)
            self.status.show_residuals(payload.c, payload.n)

    def _mesh_loaded(self, source, mesh, warnings, preview=None) -> None:
        if self.state.remember_mesh(source.key, mesh, warnings) and source.path:
            self.prefs.add_recent(str(source.path))  # only meshes that opened (a failed open is not remembered)
        if self.source is not None and source.key == self.source.key and source.key != self.state.shown_key:
            self._show_bare_mesh(source.key, mesh, preview)
        self.settings_panel.progress.setFormat("optimising…")

    def _show_bare_mesh(self, key, mesh, preview=None) -> None:
        """Show the mesh as soon as it is loaded (first frame), uncoloured until its analysis is
        done; a big mesh as its coarser ``preview`` (built in the worker)."""
        self.state.show_bare_mesh(key)
        self._clear_selection(render=False)  # one frame only, rendered in the next turn of the loop
        self.viewport.show_mesh(mesh, render=False, preview=preview)
        self.viewport.render_soon()
        self.status.show_mesh(mesh)
        self._first_frame()
        self.meshShown.emit(mesh)

    def _first_frame(self) -> None:
        if self.first_frame_seconds is None:
            self.first_frame_seconds = time.perf_counter() - self._open_t0

    def _job_finished(self, key, analysis) -> None:
        if self.analysis is not analysis:
            self.colours.new_result()  # a user range lasts for one result; a locked one for all
        reset_camera = self.state.show_result(analysis, key[0])
        if reset_camera:
            self._clear_selection(render=False)  # refresh() below renders the frame
        self.overlay_panel.set_t_max(offset_range(analysis.mesh))
        self.settings_panel.plot.set_history(analysis.history, analysis.settings.max_iterations)
        self.settings_panel.status.setText(self._run_text(analysis))
        self.status.show_result(analysis)
        self.refresh(reset_camera=reset_camera, render_soon=True)  # the new colours: their own event
        self._first_frame()
        for w in analysis.warnings:
            print(f"warning: {w}", file=sys.stderr)
        if self.selected_face is not None:
            self.select_face(self.selected_face)  # the same face of the new result
        self.analysisShown.emit(analysis)
        self.line_overlay.request()
        self.compare.request()
        self.maybe_idle()

    @staticmethod
    def _run_text(a) -> str:
        text = "\n".join(report_lines(analysis_summary(a)))
        if a.warnings:
            text += "\n" + "\n".join(a.warnings)
        return text

    def _job_failed(self, key, message) -> None:
        self.state.pending_session = None
        self._restore_last()
        self.settings_panel.status.setText(f"failed: {message}")
        self.report_error(message)
        self.maybe_idle()

    def _job_cancelled(self, key) -> None:
        if self.jobs.pending_key is None:
            self.state.pending_session = None
            self._restore_last()
            self.settings_panel.status.setText(self._cancelled_text())
        self.maybe_idle()

    def _cancelled_text(self) -> str:
        return "cancelled; the previous result is kept" if self.state.last is not None else "cancelled"

    def _restore_last(self) -> None:
        """Back to the last result shown (after a failed or cancelled run): nothing the user had is lost."""
        if self.state.last is None:
            return
        redraw = self.state.back_to_last()
        analysis = self.state.last[0]
        self.settings_panel.set_settings(analysis.settings)
        self.setWindowTitle(f"congviz — {self.source.label}")
        if redraw:
            self.status.show_result(analysis, seconds=False)
            self.settings_panel.plot.set_history(analysis.history, analysis.settings.max_iterations)
            self.refresh(reset_camera=True)

    def _busy_changed(self, busy: bool) -> None:
        self.settings_panel.set_running(busy)
        if not busy:
            self.maybe_idle()

    # ================================================================== errors and warnings
    def set_error_handler(self, error_handler=None, warning_handler=None) -> None:
        """Where errors and warnings go (``handler(message)``); ``None``: a message box."""
        self._error_handler = error_handler
        self._warning_handler = warning_handler

    def report_error(self, message: str) -> None:
        """An error for the user (one line): recorded in :attr:`errors`, then the error handler."""
        self.errors.append(message)
        self.runFailed.emit(message)
        if self._error_handler is not None:
            self._error_handler(message)
        else:
            QMessageBox.critical(self, "congviz", message)

    def report_warning(self, message: str) -> None:
        """A warning (e.g. a session's mesh changed): recorded in :attr:`warnings`, on stderr, then the handler."""
        self.warnings.append(message)
        print(f"warning: {message}", file=sys.stderr)
        if self._warning_handler is not None:
            self._warning_handler(message)
        else:
            QMessageBox.warning(self, "congviz", message)

    def maybe_idle(self) -> None:
        """Emit :attr:`idle` in the next turn of the event loop if nothing is running or pending."""
        if not self.busy:
            QTimer.singleShot(0, self._emit_idle)

    def _emit_idle(self) -> None:
        if not self.busy:
            self.idle.emit()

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
        self.show_colour_flags(q)
        self.refresh()

    def show_colour_flags(self, q: str) -> None:
        """The Display panel's lock and symmetric boxes for ``q``, from :attr:`colours`."""
        self.display_panel.set_lock(q in self.colours.locked)
        self.display_panel.set_symmetric(self.colours.is_symmetric(q))

    def _cmap_changed(self, name: str) -> None:
        self.colours.set_cmap(self.quantity(), name)
        self.refresh()

    def _symmetric_changed(self, on: bool) -> None:
        self.colours.set_symmetric(self.quantity(), on)
        self.refresh()

    def clim_for(self, q: str) -> tuple[float, float] | None:
        """The colour range of ``q`` in the single view (:meth:`ColourState.clim
        <congviz.app.colours.ColourState.clim>`: locked, else user-set, else automatic)."""
        a = self.analysis

        def automatic(symmetric: bool):
            return None if a is None else analysis_auto_range(a, q, symmetric, self.colour_at())

        return self.colours.clim(q, automatic)

    def compare_clim(self) -> tuple[float, float] | None:
        """The one colour range of the compare views (the same rule, automatic over all variants)."""
        return self.compare.clim(self.quantity())

    def set_user_range(self, lo: float, hi: float) -> None:
        if not valid_range(lo, hi):
            self.statusBar().showMessage(f"colour range {lo:g} … {hi:g} not used: it must be finite, "
                                         f"low below high, and not wider than {MAX_RANGE:g}", 8000)
            if self.shown_clim is not None:
                self.display_panel.show_range(*self.shown_clim)
            return
        self.colours.set_user(self.quantity(), lo, hi)
        self.refresh()

    def _range_dragged(self, lo: float, hi: float) -> None:
        """Live update while a histogram handle is dragged (lookup table only)."""
        if self.analysis is None or not valid_range(lo, hi):
            return
        self.viewport.show_analysis(self.analysis, self.scene_options(clim=(lo, hi)), self.lines)
        self.display_panel.show_range(lo, hi)

    def auto_range(self) -> None:
        self.colours.set_automatic(self.quantity())
        self.display_panel.set_lock(False)
        self.refresh()

    def set_lock(self, locked: bool) -> None:
        q = self.quantity()
        if locked:
            self.colours.lock(q, self.clim_for(q))
        else:
            self.colours.unlock(q)
        self.display_panel.set_lock(locked)
        self.refresh()

    def colour_at(self) -> str:
        """Where the view colours: the panel's choice once the values are there (app/vertex_values.py)."""
        return vertex_values_for(self).at(self.display_panel.colour_at())

    def scene_options(self, clim=None) -> SceneOptions:
        q = self.quantity()
        op = self.overlay_panel
        return SceneOptions(
            show=q, cmap=self.colours.cmap(q), clim=clim or self.clim_for(q),
            symmetric=self.colours.is_symmetric(q), edges=op.edges.isChecked(),
            normals=op.normals.isChecked(), crosses=op.crosses.isChecked(), offset=op.offset.isChecked(),
            t=op.t(), at=self.colour_at(),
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
        hist = (shown_values(a, opt.show, opt.at), opt.clim, opt.cmap, bool(opt.symmetric))
        if self.viewport.drawing:
            # a big surface, drawn in passes from the next turn on: the histogram (~25 ms at 225k
            # faces) gets a turn of its own too, not this slot's
            if self._histogram_pending is None:
                QTimer.singleShot(0, self._update_histogram)
            self._histogram_pending = hist
        else:
            self._histogram_pending = None
            dp.histogram.set_data(*hist)
        dp.legend.setText(quantity_title(opt.show, a.settings.normality, a.settings.method))
        self._update_cmap_combo()
        if self.compare_mode:
            self.compare.refresh()
        self._good_display = self.colours.snapshot()

    def _update_histogram(self) -> None:
        """The deferred histogram update of :meth:`refresh` (the newest one)."""
        hist, self._histogram_pending = self._histogram_pending, None
        if hist is not None and not self.viewport.closed:
            self.display_panel.histogram.set_data(*hist)

    def recover_from_error(self) -> None:
        """Called by the exception hook (:mod:`congviz.app.errors`) after an unexpected error in a
        slot: back to the display state of the last successful redraw; an unfinished session is
        dropped (so nothing waits for it). The analysis, lines and mesh on screen are kept."""
        self.state.pending_session = None
        good = getattr(self, "_good_display", None)
        if good is not None and good != self.colours.snapshot():
            self.colours.restore(good)
            self.show_colour_flags(self.quantity())
            try:
                self.refresh()
            except Exception:  # noqa: BLE001 - the last resort: automatic ranges
                self.colours.user.clear()
                self.colours.locked.clear()
                self.refresh()
        self.maybe_idle()

    def _update_cmap_combo(self) -> None:
        combo = self.display_panel.cmap
        i = combo.findData(self.colours.cmaps.get(self.quantity(), ""))
        if i >= 0 and combo.currentIndex() != i:
            combo.blockSignals(True)
            combo.setCurrentIndex(i)
            combo.blockSignals(False)

    # ================================================================== face inspector
    def select_face(self, face: int | None, zoom: bool = False) -> bool:
        """Select ``face`` (None clears) in every view: inspector numbers, highlight, diagnostics."""
        if face is None or self.analysis is None:
            self._clear_selection()
            return face is None
        try:
            report = face_report(self.analysis, int(face))
        except (IndexError, ValueError) as exc:  # out of range, or FaceReportError
            self.report_error(str(exc))
            return False
        self.state.select(face, report)
        self.inspector_panel.show_report(self.report)
        self.inspector_dock.show()
        self.inspector_dock.raise_()
        self.compare.update_reports(self.selected_face)
        self.update_inspector_view()
        if zoom:
            self.zoom_to_face()
        self.statusBar().showMessage(f"face {face}: H = {self.report.values['H']:.6g}, "
                                     f"K = {self.report.values['K']:.6g}", 5000)
        self.faceSelected.emit(int(face))
        return True

    def _clear_selection(self, render: bool = True) -> None:
        had = self.state.clear_selection()
        self.inspector_panel.show_report(None)
        self.viewport.set_surface_opacity(1.0, render=False)
        self.viewport.show_extra({}, render=render)
        self.compare.clear_extra()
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
        see = self.report is not None and self.inspector_panel.see_through.isChecked()
        opacity = SEE_THROUGH_OPACITY if see else 1.0
        self.viewport.set_surface_opacity(opacity, render=False)
        self.viewport.show_extra(self.inspector_objects())
        self.compare.show_inspector(opacity)

    def zoom_to_face(self) -> None:
        if self.report is None:
            return
        if self.compare.showing:
            cv = self.compare.page.view
            cv.views[0].zoom_to(face_view(self.report, cv.views[0].view_direction(),
                                          self.inspector_panel.extent_faces()), render=False)
            cv.render_all()
        else:
            self.viewport.zoom_to(face_view(self.report, self.viewport.view_direction(),
                                            self.inspector_panel.extent_faces()))

    # ================================================================== compare mode
    # (the controller is :attr:`compare`; these are the window's names for its state)
    compare_mode = property(lambda self: self.compare.enabled, doc="whether compare mode is on")
    compare_page = property(lambda self: self.compare.page, doc="the compare page (None before first use)")
    compare_result = property(lambda self: self.compare.result, doc="the compare result on screen")
    compare_reports = property(lambda self: self.compare.reports, doc="the selected face in every compare view")
    compare_lines = property(lambda self: self.compare.lines, doc="the compare views' lines on screen")

    def compare_variants(self) -> tuple:
        return self.compare.variants()

    def set_compare_variants(self, variants) -> None:
        self.compare.set_variants(variants)

    def set_compare_mode(self, on: bool) -> None:
        """Two to four linked views side by side (View ▸ Compare mode)."""
        on = bool(on)
        if self.act_compare.isChecked() != on:
            self.act_compare.setChecked(on)  # re-enters through toggled
            return
        if on != self.compare.enabled:
            self.compare.set_enabled(on, self.camera.state())

    # ================================================================== sessions (File ▸ sessions: file_actions)
    def defer_session(self, data: dict | None, source_key=None) -> None:
        """Finish applying the validated session ``data`` (ranges, face, λ, camera, compare) once
        the analysis of ``source_key`` is shown; ``None`` drops an unfinished one."""
        self.state.pending_session = None if data is None else dict(data, source_key=source_key)

    # ================================================================== showing and closing
    def showEvent(self, event):
        super().showEvent(event)
        # query the OpenGL capabilities (~60 ms) while the window is idle, not inside the first frame
        QTimer.singleShot(0, lambda: None if self.viewport.closed else self.viewport.init_antialiasing())

    def closeEvent(self, event):
        if self.persist:
            self.prefs.save()
        self._debounce.stop()
        self.jobs.shutdown(15000)
        self.line_jobs.shutdown(15000)
        self.compare.shutdown(15000)
        for helper in ("minimal_search", "vertex_values"):  # app/minimal.py, app/vertex_values.py
            if getattr(self, helper, None) is not None:
                getattr(self, helper).shutdown()
        self.viewport.close()
        for lab_window in getattr(self, "lab_windows", []):
            lab_window.close()
        gc.collect()  # VTK/Qt garbage is destroyed here, on the GUI thread
        super().closeEvent(event)
