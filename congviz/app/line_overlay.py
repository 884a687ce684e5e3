"""The traced lines over the main view: requested when the analysis, the line kind or the density
changes, traced in the window's line queue (a worker thread, latest request wins, results cached by
``(source key, settings, kind, spacing)``), and shown when they belong to the analysis on screen."""

from __future__ import annotations

from congviz.app.jobs import lines_job
from congviz.scene.mesh import default_line_spacing


class LineOverlay:
    """The lines of the window ``win`` (``win.line_overlay``); their state is ``win.state.lines``."""

    def __init__(self, win):
        self.win = win
        jobs = win.line_jobs
        jobs.finished.connect(self._finished)
        jobs.failed.connect(self.failed)
        jobs.busyChanged.connect(self._busy)
        jobs.cancelled.connect(self._cancelled)

    def spacing(self) -> float | None:
        """The spacing of the lines from the Overlays panel's density (per bounding-box diagonal)."""
        a = self.win.analysis
        return None if a is None else a.mesh.bounding_box_diagonal / self.win.overlay_panel.density.value()

    def request(self) -> None:
        """Trace the kind of lines chosen in the Overlays panel for the analysis on screen (none: the
        lines on screen are removed)."""
        win = self.win
        status = win.overlay_panel.lines_status
        kind = win.overlay_panel.lines_kind()
        if win.analysis is None or not kind:
            win.line_jobs.cancel()
            if win.lines is not None:
                win.state.lines = None
                win.refresh()
            status.setText("")
            return
        spacing = self.spacing() or default_line_spacing(win.analysis.mesh)
        key = (*win.state.result_key(), kind, round(spacing, 12))
        status.setText("tracing lines…")
        win.line_jobs.submit(key, lines_job(win.analysis, kind, spacing))

    def _finished(self, key, polylines) -> None:
        win = self.win
        if win.analysis is None or tuple(key[:2]) != win.state.result_key():
            return
        win.state.lines = polylines
        win.overlay_panel.lines_status.setText(f"{polylines.n_lines} lines")
        win.refresh()
        win.linesShown.emit(polylines)
        win.maybe_idle()

    def failed(self, key, message) -> None:
        """A line tracing failed (of the main view or of compare mode): the reason in the Overlays panel."""
        self.win.state.lines_error = message
        self.win.overlay_panel.lines_status.setText(f"lines failed: {message}")
        self.win.maybe_idle()

    def _cancelled(self, key) -> None:
        win = self.win
        if win.line_jobs.pending_key is None:  # not replaced by a newer request
            win.overlay_panel.lines_status.setText(
                f"{win.lines.n_lines} lines" if win.lines is not None else "lines cancelled")
        win.maybe_idle()

    def _busy(self, busy: bool) -> None:
        if not busy:
            self.win.maybe_idle()
