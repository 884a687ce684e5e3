"""Where do the app's event-loop stalls come from? ``scripts/bench_app.py`` with a fake worker.

    xvfb-run -a python scripts/diagnose_event_loop.py

The analysis is replaced by a nearly free one (μ = 1e6) followed by 15 progress updates 0.4 s
apart, so the worker holds the GIL for well under a second. Printed: bench_app's gaps, every VTK
render of the viewport (start, ms), the slowest progress handlers and garbage collections over
10 ms. Seen on 2 cores with Xvfb: stalls of 100–150 ms remain with no render, no GC and progress
handlers under 30 ms, so they are GUI-side paints/flushes rather than the worker.
"""

from __future__ import annotations

import atexit
import gc
import runpy
import sys
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import congviz.app.window as W  # noqa: E402
from congviz.core.analysis import analyze as real_analyze  # noqa: E402
from congviz.core.optimize import Progress  # noqa: E402

renders: list = []
handlers: list = []
gcs: list = []


def fake_analyze(mesh, settings, progress=None, cancel=None):
    r = real_analyze(mesh, replace(settings, regularization=1e6))  # CG converges at once
    for i in range(1, 16):
        time.sleep(0.4)
        if progress:
            progress(Progress(i, 30, 1e-3 / i, 1e-28, 1.0, i * 0.4))
    return r


_init = W.MainWindow.__init__
_progress = W.MainWindow._job_progress


def init(self, *a, **k):
    _init(self, *a, **k)
    rw = self.viewport.plotter.render_window
    st = {}
    rw.AddObserver("StartEvent", lambda o, e: st.__setitem__("t", time.perf_counter()))
    rw.AddObserver("EndEvent", lambda o, e: renders.append((st.get("t", 0.0), time.perf_counter() - st.get("t", 0.0))))


def job_progress(self, key, payload):
    t = time.perf_counter()
    _progress(self, key, payload)
    handlers.append(time.perf_counter() - t)


def gc_callback(phase, info, st={}):  # noqa: B006 - a persistent scratch dict on purpose
    if phase == "start":
        st["t"] = time.perf_counter()
    else:
        gcs.append((st.get("t", 0.0), time.perf_counter() - st.get("t", 0.0), info.get("generation")))


def report():
    t0 = renders[0][0] if renders else 0.0
    print("renders (s, ms):", [(round(t - t0, 2), round(d * 1000)) for t, d in renders])
    print("slowest progress handlers (ms):", sorted(round(d * 1000) for d in handlers)[-5:])
    print("gc over 10 ms (s, ms, generation):", [(round(t - t0, 2), round(d * 1000), g) for t, d, g in gcs if d > 0.01])


W.analyze = fake_analyze
W.MainWindow.__init__ = init
W.MainWindow._job_progress = job_progress
gc.callbacks.append(gc_callback)
atexit.register(report)
sys.argv = ["bench_app", "--runs", "v2"]
runpy.run_path(str(Path(__file__).resolve().parent / "bench_app.py"), run_name="__main__")
