"""Compare mode: two to four linked viewports, each one estimator on one shared colour range.

Each view is its own :class:`~congviz.app.viewport.Viewport` (a separate ``QtInteractor``: picking
does not work across PyVista subplots). The views share one ``vtkCamera``, so they always look
from the same place; a camera interaction in one view re-renders the others. Clicking a face in
any view emits :attr:`CompareView.facePicked` and the window selects it in all of them.

The variants, :func:`compare_job` (the worker's computation) and the shared colour range live in
:mod:`congviz.scene.compare` (no Qt there).
"""

from __future__ import annotations

from qtpy.QtCore import Qt, Signal
from qtpy.QtWidgets import QCheckBox, QGridLayout, QHBoxLayout, QLabel, QSizePolicy, QVBoxLayout, QWidget

from congviz.app.qtutil import check_only
from congviz.app.viewport import Viewport
from congviz.app.worker import JobQueue
from congviz.scene.compare import (  # noqa: F401 - re-exported for the app's modules
    DEFAULT_VARIANTS,
    MAX_VIEWS,
    VARIANT_LABELS,
    VARIANTS,
    CompareResult,
    compare_job,
    compare_options,
    grid_shape,
    shared_range,
    variant_settings,
)
from congviz.scene.inspector import face_report
from congviz.scene.mesh import default_line_spacing, display_quantity, trace_overlay_lines


class CompareView(QWidget):
    """Up to :data:`MAX_VIEWS` linked viewports in a grid, each titled with its variant."""

    facePicked = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.views: list[Viewport] = []
        self.titles: list[QLabel] = []
        self.cells: list[QWidget] = []
        self.variants: tuple = ()
        self.result: CompareResult | None = None
        self._syncing = False
        self.grid = QGridLayout(self)
        self.grid.setContentsMargins(0, 0, 0, 0)
        self.grid.setSpacing(2)
        for i in range(MAX_VIEWS):
            cell = QWidget(self)
            lay = QVBoxLayout(cell)
            lay.setContentsMargins(0, 0, 0, 0)
            lay.setSpacing(0)
            title = QLabel("")
            title.setAlignment(Qt.AlignmentFlag.AlignCenter)
            title.setStyleSheet("font-weight: bold; padding: 2px;")
            vp = Viewport(cell)
            lay.addWidget(title)
            lay.addWidget(vp.widget, 1)
            vp.pick_callbacks.append(self.facePicked.emit)
            vp.interaction_callbacks.append(lambda i=i: self._interacted(i))
            if i > 0:  # one camera for all views
                vp.plotter.renderer.camera = self.views[0].plotter.camera
            self.views.append(vp)
            self.titles.append(title)
            self.cells.append(cell)
        self.set_variants(DEFAULT_VARIANTS)

    # ------------------------------------------------------------------ layout
    def set_variants(self, variants) -> None:
        variants = tuple(variants)[:MAX_VIEWS]
        self.variants = variants
        n = len(variants)
        cols, _ = grid_shape(n)
        for i, cell in enumerate(self.cells):
            self.grid.removeWidget(cell)
            if i < n:
                self.grid.addWidget(cell, i // cols, i % cols)
                cell.show()
                self.titles[i].setText(VARIANT_LABELS.get(variants[i], variants[i]))
            else:
                cell.hide()

    def active_views(self) -> list[Viewport]:
        return self.views[: len(self.variants)]

    # ------------------------------------------------------------------ drawing
    def show_result(self, result: CompareResult, options: list, lines=None, reset_camera: bool = False) -> None:
        """Draw ``result.analyses[i]`` in view ``i`` with ``options[i]`` (SceneOptions, shared clim;
        see :func:`compare_options`) and ``lines[i]`` (Polylines) if given."""
        self.result = result
        lines = list(lines) if lines is not None else [None] * len(result.analyses)
        for vp, a, opt, pl in zip(self.active_views(), result.analyses, options, lines, strict=False):
            vp.show_analysis(a, opt, pl)
        if reset_camera:
            self.views[0].view("iso")
        self.render_all()

    def show_extra(self, scenes: list) -> None:
        for vp, scene in zip(self.active_views(), scenes, strict=False):
            vp.show_extra(scene, render=False)
        self.render_all()

    def render_all(self, skip: int | None = None) -> None:
        if self._syncing:
            return
        self._syncing = True
        try:
            for i, vp in enumerate(self.active_views()):
                if i != skip and not vp.closed:
                    vp.plotter.renderer.ResetCameraClippingRange()
                    vp.plotter.render()
        finally:
            self._syncing = False

    def _interacted(self, i: int) -> None:
        self.render_all(skip=i)

    # ------------------------------------------------------------------ camera
    def camera_state(self) -> dict:
        return self.views[0].camera_state()

    def set_camera_state(self, state: dict) -> None:
        self.views[0].set_camera_state(state, render=False)
        self.render_all()

    def close_views(self) -> None:
        for vp in self.views:
            vp.close()


class VariantChooser(QWidget):
    """Check boxes choosing the compared variants (two to four)."""

    changed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(4, 0, 4, 0)
        lay.addWidget(QLabel("compare:"))
        self.boxes: dict[str, QCheckBox] = {}
        for key, label in VARIANTS:
            b = QCheckBox(label)
            b.setChecked(key in DEFAULT_VARIANTS)
            b.toggled.connect(self._toggled)
            self.boxes[key] = b
            lay.addWidget(b)
        lay.addStretch(1)

    def variants(self) -> tuple:
        return tuple(k for k, b in self.boxes.items() if b.isChecked())

    def set_variants(self, variants) -> None:
        check_only(self.boxes, variants)
        self._update_enabled()
        self.changed.emit()

    def _toggled(self, *args) -> None:
        self._update_enabled()
        self.changed.emit()

    def _update_enabled(self) -> None:
        on = self.variants()
        for b in self.boxes.values():
            b.setEnabled(not (b.isChecked() and len(on) <= 2))  # at least two views


class ComparePage(QWidget):
    """The central widget of compare mode: the variant chooser above the linked views."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.chooser = VariantChooser(self)
        self.view = CompareView(self)
        self.status = QLabel("")
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        # the chooser keeps its width; the status text gets what is left (elided by Qt if short)
        self.chooser.setMinimumWidth(self.chooser.sizeHint().width())
        self.status.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.status.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        top = QHBoxLayout()
        top.addWidget(self.chooser)
        top.addWidget(self.status, 1)
        lay.addLayout(top)
        lay.addWidget(self.view, 1)
        self.chooser.changed.connect(lambda: self.view.set_variants(self.chooser.variants()))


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


class CompareController:
    """Compare mode of a :class:`~congviz.app.window.MainWindow`: the page (created on first use:
    four more GL contexts), the variants, the worker queues of the variants' analyses and their
    lines, the result on screen and its inspector reports.

    Results are keyed by ``(source key, base settings, variants)`` and lines by that key plus
    ``(kind, spacing)``: a finished job whose key is not the current one is dropped.
    """

    def __init__(self, win):
        self.win = win
        self.enabled = False
        self.page: ComparePage | None = None
        self.result: CompareResult | None = None
        self.reports: list = []
        self.lines = None  # per-view Polylines of ``result``, or None
        self._variants: tuple | None = None
        self._result_key = None
        self.jobs = JobQueue(win, cache_size=4)
        self.line_jobs = JobQueue(win, cache_size=4)
        self.jobs.progress.connect(self._progress)
        self.jobs.finished.connect(self._finished)
        self.jobs.failed.connect(self._failed)
        self.jobs.cancelled.connect(self._cancelled)
        self.jobs.busyChanged.connect(self._busy_changed)
        self.line_jobs.finished.connect(self._lines_finished)
        self.line_jobs.failed.connect(win.line_overlay.failed)
        self.line_jobs.cancelled.connect(self._lines_cancelled)
        self.line_jobs.busyChanged.connect(self._busy_changed)

    # ------------------------------------------------------------------ state
    @property
    def busy(self) -> bool:
        return self.jobs.busy or self.line_jobs.busy

    @property
    def showing(self) -> bool:
        """Compare mode is on and its page exists (camera, zoom and views go to the page)."""
        return self.enabled and self.page is not None

    def variants(self) -> tuple:
        if self.page is not None:
            return self.page.chooser.variants()
        return tuple(self._variants or DEFAULT_VARIANTS)

    def set_variants(self, variants) -> None:
        self._variants = tuple(variants)
        if self.page is not None:
            self.page.chooser.set_variants(variants)

    def views(self) -> list:
        """Every compare viewport (none before the page exists)."""
        return list(self.page.view.views) if self.page is not None else []

    def ensure_page(self) -> ComparePage:
        if self.page is None:
            win = self.win
            self.page = ComparePage(win)
            for vp in self.page.view.views:
                vp.up = win.viewport.up
            if self._variants:
                self.page.chooser.set_variants(self._variants)
            self.page.view.facePicked.connect(win.select_face)
            self.page.chooser.changed.connect(self.request)
            win.stack.addWidget(self.page)
        return self.page

    def set_enabled(self, on: bool, camera: dict) -> None:
        """Switch the central widget to the linked views (or back), keeping the camera."""
        win = self.win
        self.enabled = on
        if on:
            page = self.ensure_page()
            win.stack.setCurrentWidget(page)
            page.view.set_camera_state(camera)
            self.request()
        else:
            self.jobs.cancel()
            win.stack.setCurrentWidget(win.viewport.widget)
            win.viewport.set_camera_state(camera)
            win.maybe_idle()

    def cancel(self) -> None:
        self.jobs.cancel()
        self.line_jobs.cancel()

    def shutdown(self, ms: int) -> None:
        self.jobs.shutdown(ms)
        self.line_jobs.shutdown(ms)
        if self.page is not None:
            self.page.view.close_views()

    # ------------------------------------------------------------------ the variants' analyses
    def _key(self):
        win = self.win
        return (win.source.key, win.analysis.settings, self.variants())

    def request(self) -> None:
        win = self.win
        if not self.enabled or win.analysis is None or win.source is None:
            return
        variants = self.variants()
        base = win.analysis.settings
        known = {}
        for v in variants:
            s = variant_settings(base, v)
            hit = win.analysis if s == base else win.jobs.cached((win.source.key, s))
            if hit is not None:
                known[s] = hit
        self.page.status.setText("computing…")
        mesh = win.state.cached_mesh(win.source.key)
        self.jobs.submit(self._key(), compare_job(win.source, base, variants, mesh, known))

    def _progress(self, key, payload) -> None:
        if self.page is not None and isinstance(payload, tuple) and payload and payload[0] == "variant":
            _, i, n, v = payload
            self.page.status.setText(f"computing {v} ({i + 1}/{n})…")

    def _finished(self, key, result) -> None:
        win = self.win
        if (self.page is None or win.source is None or key[0] != win.source.key
                or tuple(result.variants) != tuple(self.variants())):
            return
        if self.result is not result:
            self.lines = None
        self.result = result
        self._result_key = key
        self.page.status.setText("")
        self.update_reports(win.selected_face)
        self.refresh()
        self.request_lines()
        win.update_inspector_view()
        win.compareShown.emit(result)
        win.maybe_idle()

    def _failed(self, key, message) -> None:
        if self.page is not None:
            self.page.status.setText(f"failed: {message}")
        self.win.report_error(message)
        self.win.maybe_idle()

    def _cancelled(self, key) -> None:
        if self.page is not None and self.jobs.pending_key is None:
            self.page.status.setText("cancelled")
        self.win.maybe_idle()

    def _busy_changed(self, busy: bool) -> None:
        if not busy:
            self.win.maybe_idle()

    # ------------------------------------------------------------------ lines
    def request_lines(self) -> None:
        """Trace the overlay lines of every compare view (one job for all views, newest wins)."""
        win = self.win
        r = self.result
        kind = win.overlay_panel.lines_kind()
        if not self.enabled or r is None or win.analysis is None:
            return
        if not kind:
            self.line_jobs.cancel()
            if self.lines is not None:
                self.lines = None
                self.refresh()
            return
        spacing = win.line_overlay.spacing() or default_line_spacing(win.analysis.mesh)
        self.page.status.setText("tracing lines…")
        key = (self._result_key, kind, round(spacing, 12))
        self.line_jobs.submit(key, compare_lines_job(r.analyses, kind, spacing))

    def _lines_finished(self, key, lines) -> None:
        if self.result is None or key[0] != self._result_key or lines is None:
            return
        self.lines = lines
        if self.page is not None:
            self.page.status.setText("/".join(str(pl.n_lines) for pl in lines) + " lines")
        self.refresh()
        self.win.compareLinesShown.emit(lines)
        self.win.maybe_idle()

    def _lines_cancelled(self, key) -> None:
        if self.page is not None and self.line_jobs.pending_key is None:
            self.page.status.setText("lines cancelled")
        self.win.maybe_idle()

    # ------------------------------------------------------------------ drawing
    def update_reports(self, face: int | None) -> None:
        r = self.result
        self.reports = []
        if r is None or face is None:
            return
        try:
            self.reports = [face_report(a, face) for a in r.analyses]
        except (IndexError, ValueError):  # out of range, or FaceReportError: no inspector objects there
            self.reports = []

    def clim(self, q: str):
        """The one colour range of every compare view: the window's rule (locked, else user-set),
        else automatic over all variants."""
        r = self.result
        return self.win.colours.clim(q, lambda sym: None if r is None else shared_range(r.analyses, q, sym))

    def refresh(self) -> None:
        win = self.win
        r = self.result
        if not self.enabled or r is None or self.page is None or not r.analyses:
            return
        if tuple(r.variants) != tuple(self.variants()):
            return
        opts = [win.scene_options(clim=self.clim(win.quantity())).resolved(a) for a in r.analyses]
        opts = compare_options(opts, opts[0].clim)
        self.clim_shown = opts[0].clim
        lines = self.lines if win.overlay_panel.lines_kind() else None
        self.page.view.show_result(r, opts, lines)
        if win.analysis is not None:  # the panel shows the one range of the compare views
            dp, o = win.display_panel, opts[0]
            dp.show_range(*o.clim)
            dp.histogram.set_data(display_quantity(win.analysis, o.show), o.clim, o.cmap, bool(o.symmetric))

    def clear_extra(self) -> None:
        self.reports = []
        if self.page is not None:
            self.page.view.show_extra([{} for _ in self.page.view.active_views()])

    def show_inspector(self, opacity: float) -> None:
        if self.page is None:
            return
        for vp in self.page.view.views:
            vp.set_surface_opacity(opacity, render=False)
        if self.enabled:
            self.page.view.show_extra([self.win.inspector_objects(r) for r in self.reports])
