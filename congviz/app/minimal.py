"""Analysis ▸ *Look for an H = 0 normal congruence*: the minimal-surface search in the app.

:class:`MinimalSearch` runs :func:`congviz.core.minimal.analyze_minimal` on the analysed mesh in a
worker thread (its own :class:`~congviz.app.worker.JobQueue`: the analysis queue stays free) and
reports the answer in a dialog and the status bar: found or not, residual c, max |H|·h, the normal
turn and where it fails. Errors go to the window's error handler.
"""

from __future__ import annotations

from qtpy.QtWidgets import QMessageBox

from congviz.app.worker import JobQueue
from congviz.core.minimal import analyze_minimal, minimal_text


def minimal_job(mesh):
    """The worker's callable (numpy only): the search from the file's normals or the jet fit."""
    def run(progress, cancel):
        return analyze_minimal(mesh, cancel=cancel)

    return run


class MinimalSearch:
    """The search for one window: ``run()`` starts it on ``win.analysis.mesh``; ``result`` and
    ``text`` hold the last answer (``finished`` is called with the result when it arrives)."""

    def __init__(self, win):
        self.win = win
        self.jobs = JobQueue(win)
        self.result = None
        self.text = ""
        self.dialog: QMessageBox | None = None
        self.jobs.finished.connect(self._finished)
        self.jobs.failed.connect(lambda _key, message: self.win.report_error(message))

    @property
    def busy(self) -> bool:
        return self.jobs.busy

    def run(self) -> bool:
        a = self.win.analysis
        if a is None:
            self.win.report_error("open a mesh first: the search runs on the analysed mesh")
            return False
        self.win.statusBar().showMessage("looking for an H = 0 normal congruence…")
        return self.jobs.submit(("minimal", id(a.mesh)), minimal_job(a.mesh))

    def _finished(self, _key, result) -> None:
        if result is None:
            return
        self.result = result
        s = result.summary()
        self.text = f"{s['mesh'] or 'mesh'} ({s['faces']} faces, starting normals: {s['normals']})\n" + minimal_text(s)
        self.win.statusBar().showMessage(self.text.splitlines()[1])
        box = QMessageBox(QMessageBox.Icon.Information, "H = 0 normal congruence", self.text,
                          QMessageBox.StandardButton.Ok, self.win)
        box.setModal(False)
        box.open()
        self.dialog = box

    def shutdown(self, timeout_ms: int = 15000) -> None:
        self.jobs.shutdown(timeout_ms)


def minimal_search_for(win) -> MinimalSearch:
    """The window's :class:`MinimalSearch`, made on first use."""
    search = getattr(win, "minimal_search", None)
    if search is None:
        search = MinimalSearch(win)
        win.minimal_search = search
    return search
