"""Display ▸ *colour at vertices*: the curvatures at the vertices, computed in a worker thread.

``Analysis.vertex`` (the Steiner ratios over each vertex's star, Remark 4.3) is computed once per
analysis on first use: ~0.5 s at 225k faces, too long for the GUI thread. :class:`VertexValues`
computes it in its own :class:`~congviz.app.worker.JobQueue` and tells the window to redraw when
it is there; until then the view stays coloured per face and the status bar says why.
"""

from __future__ import annotations

import itertools
import weakref

from congviz.app.worker import JobQueue


def _has_vertex_values(analysis) -> bool:
    return "vertex" in vars(analysis)  # the cached property, once computed


def vertex_values_job(analysis):
    """The worker's callable (numpy only): the analysis's vertex curvatures, cached on it (the job's
    own result is None: the queue's cache then holds no analysis alive)."""
    def run(progress, cancel):
        analysis.vertex  # noqa: B018  (the cached property computes and stores them)

    return run


class VertexValues:
    """Where the window colours: :meth:`at` is ``"vertices"`` only once the shown analysis has its
    vertex values; asking for them starts their job (one at a time, the newest analysis wins)."""

    def __init__(self, win):
        self.win = win
        self.jobs = JobQueue(win, cache_size=0)
        self._serial = itertools.count()
        self._asked = None  # a weak reference to the analysis whose values are being computed
        self.jobs.finished.connect(self._finished)
        self.jobs.failed.connect(lambda _key, message: self.win.report_error(message))

    @property
    def busy(self) -> bool:
        return self.jobs.busy

    def at(self, wanted: str) -> str:
        """``wanted`` (``"faces"`` or ``"vertices"``) if it can be drawn now, else ``"faces"``."""
        a = self.win.analysis
        if wanted != "vertices" or a is None:
            return "faces"
        if _has_vertex_values(a):
            return "vertices"
        if not (self.jobs.busy and self._asked is not None and self._asked() is a):
            self._asked = weakref.ref(a)
            self.win.statusBar().showMessage("computing the curvatures at the vertices…")
            self.jobs.submit(("vertex values", next(self._serial)), vertex_values_job(a))
        return "faces"

    def _finished(self, _key, _result) -> None:
        a = self.win.analysis
        if a is not None and _has_vertex_values(a):
            self.win.statusBar().clearMessage()
            self.win.refresh()

    def shutdown(self, timeout_ms: int = 15000) -> None:
        self.jobs.shutdown(timeout_ms)


def vertex_values_for(win) -> VertexValues:
    """The window's :class:`VertexValues`, made on first use."""
    if getattr(win, "vertex_values", None) is None:
        win.vertex_values = VertexValues(win)
    return win.vertex_values
