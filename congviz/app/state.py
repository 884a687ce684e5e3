"""The main window's state, apart from its widgets: the mesh source, the analysis and lines on
screen, the selected face, the recently loaded meshes, and the job queues that compute them.

:class:`WindowState` holds no widget and draws nothing; :class:`~congviz.app.window.MainWindow`
wires the queues' signals and the panels to it (``window.state``; the window's ``source``,
``analysis``, ``lines``, ``selected_face``, ``report``, ``jobs`` and ``line_jobs`` read it).
"""

from __future__ import annotations

from congviz.app.sources import Source
from congviz.app.worker import JobQueue

#: Loaded meshes kept for re-runs with other settings (the newest ones).
MAX_MESHES = 4


class WindowState:
    """What the window shows and is working on. ``parent``: the QObject owning the job queues."""

    def __init__(self, parent=None):
        self.source: Source | None = None
        #: the :class:`~congviz.core.analysis.Analysis` on screen, and its traced lines
        self.analysis = None
        self.lines = None
        self.lines_error = ""
        #: the selected face and its :class:`~congviz.scene.inspector.FaceReport` (main analysis)
        self.selected_face: int | None = None
        self.report = None
        #: source key of the mesh on screen
        self.shown_key = None
        #: (analysis, source, source key) last shown: restored when a run fails or is cancelled
        self.last = None
        #: a session being opened, finished once its analysis is on screen (its data and source key)
        self.pending_session: dict | None = None
        self.meshes: dict = {}  # source key -> (TriMesh, loader warnings), the newest MAX_MESHES
        #: the analyses (latest wins, results cached by (source key, settings)) and the lines
        self.jobs = JobQueue(parent)
        self.line_jobs = JobQueue(parent)

    def open(self, source: Source) -> None:
        """``source`` is the mesh now: an unfinished session of another mesh is dropped."""
        if self.pending_session is not None and self.pending_session["source_key"] != source.key:
            self.pending_session = None  # another mesh was opened before the session's was shown
        self.source = source

    def remember_mesh(self, key, mesh, warnings) -> bool:
        """Keep a loaded mesh for re-runs; ``True`` if it was not kept already."""
        new = key not in self.meshes
        self.meshes[key] = (mesh, warnings)
        while len(self.meshes) > MAX_MESHES:
            self.meshes.pop(next(iter(self.meshes)))
        return new

    def cached_mesh(self, key):
        """``(TriMesh, loader warnings)`` of a recently loaded mesh source key, or ``None``."""
        return self.meshes.get(key)

    def show_bare_mesh(self, key) -> None:
        """The mesh ``key`` is on screen, uncoloured: no analysis, no lines."""
        self.shown_key = key
        self.analysis = None
        self.lines = None

    def show_result(self, analysis, source_key) -> bool:
        """``analysis`` of ``source_key`` is on screen now; ``True`` when it is another mesh than the
        one shown (the camera is reset and the selection cleared)."""
        other_mesh = source_key != self.shown_key
        self.shown_key = source_key
        if self.analysis is not analysis:
            self.lines = None
        self.analysis = analysis
        if self.source is not None and self.source.key == source_key:
            self.last = (analysis, self.source, source_key)
        return other_mesh

    def back_to_last(self) -> bool:
        """After a failed or cancelled run: the source of the last result shown again, and that result
        when nothing is on screen. ``True`` when the result has to be drawn again."""
        if self.last is None:
            return False
        analysis, source, key = self.last
        self.source = source
        if self.analysis is not None:
            return False
        self.analysis = analysis
        self.shown_key = key
        return True

    def result_key(self) -> tuple | None:
        """``(source key, settings)`` of the analysis on screen: what its results (and their lines,
        with ``(kind, spacing)``) are cached by; ``None`` with no analysis."""
        if self.analysis is None:
            return None
        return (self.shown_key, self.analysis.settings)

    def select(self, face: int, report) -> None:
        self.selected_face = int(face)
        self.report = report

    def clear_selection(self) -> bool:
        """No face selected; ``True`` if one was."""
        had = self.selected_face is not None
        self.selected_face = None
        self.report = None
        return had

    @property
    def busy(self) -> bool:
        """Whether an analysis or lines are running, or a session waits for its analysis."""
        return self.jobs.busy or self.line_jobs.busy or self.pending_session is not None
