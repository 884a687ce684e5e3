"""The worker's jobs of the main window (numpy only, run in :class:`~congviz.app.worker.JobQueue`
threads): one analysis of a mesh source, and the overlay lines of one analysis.
"""

from __future__ import annotations

import threading
import time

from congviz.app.sources import Source
from congviz.core.analysis import AnalysisSettings, analyze
from congviz.core.linalg import polling
from congviz.scene.mesh import PREVIEW_FACES, precompute_display, preview_polydata, trace_overlay_lines

#: How long a freshly loaded mesh's analysis waits for the GUI to draw the bare mesh (seconds).
FIRST_FRAME_WAIT = 3.0


def analysis_job(source: Source, settings: AnalysisSettings, loaded=None):
    """The worker's callable for one analysis (numpy only); ``loaded`` = (mesh, warnings) if known.

    After loading, the job hands the mesh to the GUI and waits (at most :data:`FIRST_FRAME_WAIT`)
    until the bare mesh is drawn: the first frame then does not compete with the optimisation for
    the interpreter, and the analysis does not run while the GUI thread is busy drawing.
    """

    def run(progress, cancel):
        # the load polled too: opening another file, or Cancel, stops a big file's parse at once
        mesh, warnings = loaded if loaded is not None else polling(source.load, cancel, "loading")
        _precompute_mesh(mesh)
        drawn = threading.Event()
        progress(("mesh", source, mesh, list(warnings), drawn, _preview(mesh)))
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


def _preview(mesh):
    """The coarser first frame of a big mesh (:func:`congviz.scene.mesh.preview_polydata`), or ``None``."""
    if mesh.n_faces <= PREVIEW_FACES:
        return None
    try:
        return preview_polydata(mesh)
    except Exception:  # noqa: BLE001 - the full mesh is drawn instead
        return None


def _precompute_display(result) -> None:
    """What the GUI thread derives from a result to show it, memoised on the result, in the worker:
    the displayed curvatures (round-off set to 0), every quantity's automatic colour range and the
    summary (:func:`congviz.scene.mesh.precompute_display`)."""
    try:
        _precompute_mesh(result.mesh)
        precompute_display(result)
    except Exception:  # noqa: BLE001 - computed on the GUI thread when first drawn instead
        pass


def lines_job(analysis, kind: str, spacing: float):
    def run(progress, cancel):
        return trace_overlay_lines(analysis, kind, spacing, cancel=cancel)

    return run
