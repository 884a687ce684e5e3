"""Background computation for the app: one worker thread at a time, latest request wins.

A :class:`JobQueue` runs callables ``fn(progress, cancel) -> result`` in a :class:`QThread`.
``progress(payload)`` may be called from the worker (it is forwarded to the GUI thread as a queued
signal); ``cancel`` is a :class:`threading.Event` the callable polls (``analyze`` takes it).

Rules (never two results racing):

- at most one job runs; submitting another while one runs cancels the running one and queues the
  new one (only the newest pending request is kept), which starts when the running one returns;
- results are cached by key, so asking again for a finished key answers at once;
- a result whose ``cancelled`` attribute is true is reported as cancelled, not cached;
- the callables touch numpy only, never VTK or Qt widgets (VTK off the GUI thread aborts).

Priority: the worker thread runs at a lower scheduling priority (Linux: ``nice`` +10 for that
thread only; elsewhere ``QThread.Priority.LowPriority``) so that on a busy machine the GUI thread and the
OpenGL rasteriser's threads get the cores first and the view keeps turning while a job runs.

Garbage collection: Python's cyclic collector runs in whichever thread happens to allocate, so a
worker could end up destroying VTK or Qt objects of a closed window (a crash). While any worker
runs, automatic collection is switched off and done on the GUI thread instead (:class:`GcGuard`).
"""

from __future__ import annotations

import gc
import os
import threading
import time
import traceback
from collections import OrderedDict
from collections.abc import Callable, Hashable

import numpy as np
from qtpy.QtCore import QObject, Qt, QThread, QTimer, Signal

from congviz.core.analysis import AnalysisError
from congviz.core.io import MeshError
from congviz.core.linalg import wait_for_steps


def error_message(exc: BaseException) -> str:
    """A one-line, user-facing message for an exception raised by a job."""
    if isinstance(exc, (MeshError, AnalysisError)):
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__
    if isinstance(exc, ModuleNotFoundError) and exc.name and exc.name.startswith("congviz"):
        return f"this feature is not available in this version of congviz (missing module {exc.name})"
    if isinstance(exc, MemoryError):
        return "out of memory"
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


class GcGuard:
    """Keeps the cyclic garbage collector on the GUI thread while worker threads run."""

    _active = 0
    _was_enabled = True
    _timer: QTimer | None = None

    @classmethod
    def acquire(cls) -> None:
        if cls._active == 0:
            cls._was_enabled = gc.isenabled()
            gc.disable()
            if cls._timer is None:
                cls._timer = QTimer()
                cls._timer.setInterval(500)
                cls._timer.timeout.connect(lambda: gc.collect(0))
            cls._timer.start()
        cls._active += 1

    @classmethod
    def release(cls) -> None:
        cls._active = max(cls._active - 1, 0)
        if cls._active == 0:
            if cls._timer is not None:
                cls._timer.stop()
            if cls._was_enabled:
                gc.enable()
            gc.collect(1)


#: How much lower the worker thread's priority is (``nice`` increment on Linux).
WORKER_NICENESS = 10


def lower_current_thread_priority(increment: int = WORKER_NICENESS) -> bool:
    """Lower the calling thread's scheduling priority (Linux threads are tasks with their own nice
    value); ``False`` where not supported."""
    if not hasattr(os, "setpriority") or not hasattr(threading, "get_native_id"):
        return False
    try:
        tid = threading.get_native_id()
        now = os.getpriority(os.PRIO_PROCESS, tid)
        os.setpriority(os.PRIO_PROCESS, tid, min(now + increment, 19))
        return True
    except OSError:
        return False


#: Default budget of a job queue's result cache (bytes of numpy arrays held by the cached results).
CACHE_BYTES = 256 * 1024 * 1024


def result_nbytes(obj, _seen=None, _depth: int = 0) -> int:
    """Bytes of the numpy arrays reachable from ``obj`` (attributes, dataclass fields, lists,
    tuples, dicts; each array counted once, views by their base), for bounding the cache."""

    seen = set() if _seen is None else _seen
    if _depth > 6 or id(obj) in seen:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj
        while isinstance(base.base, np.ndarray):
            base = base.base
        if base is not obj:
            if id(base) in seen:
                return 0
            seen.add(id(base))
        return int(base.nbytes)
    if isinstance(obj, (str, bytes, int, float, bool, type(None))):
        return 0
    if isinstance(obj, dict):
        items = list(obj.values())
    elif isinstance(obj, (list, tuple, set, frozenset)):
        items = list(obj)
    elif hasattr(obj, "__dict__"):
        items = list(vars(obj).values())
    elif hasattr(obj, "__slots__"):
        items = [getattr(obj, k, None) for k in obj.__slots__]
    else:
        return 0
    return sum(result_nbytes(x, seen, _depth + 1) for x in items)


class _Thread(QThread):
    progressed = Signal(object)
    succeeded = Signal(object)
    errored = Signal(str, str)

    def __init__(self, key, fn, parent=None):
        super().__init__(parent)
        self.key = key
        self.fn = fn
        self.cancel_event = threading.Event()
        self.t0 = time.perf_counter()

    def run(self):  # worker thread: numpy only
        self.lowered = lower_current_thread_priority()
        if not self.lowered:
            self.setPriority(QThread.Priority.LowPriority)
        try:
            result = self.fn(self.progressed.emit, self.cancel_event)
        except BaseException as exc:  # noqa: BLE001 - everything is reported to the GUI
            self.errored.emit(error_message(exc), traceback.format_exc())
        else:
            self.succeeded.emit(result)
        finally:  # a cancelled step's helper thread ends before this thread does (GcGuard)
            wait_for_steps()


class JobQueue(QObject):
    """Runs keyed jobs one at a time in a worker thread; see the module docstring."""

    started = Signal(object)  # key
    progress = Signal(object, object)  # key, payload
    finished = Signal(object, object)  # key, result
    failed = Signal(object, str)  # key, message
    cancelled = Signal(object)  # key
    busyChanged = Signal(bool)

    def __init__(self, parent=None, cache_size: int = 16, cache_bytes: int = CACHE_BYTES):
        super().__init__(parent)
        self._thread: _Thread | None = None
        self._pending: tuple[Hashable, Callable] | None = None
        self._cache: OrderedDict = OrderedDict()
        self._cache_size = cache_size
        self._cache_bytes = int(cache_bytes)
        self._sizes: dict = {}  # key -> bytes of the cached result
        self._closing = False
        self.last_traceback = ""

    # ------------------------------------------------------------------ state
    @property
    def busy(self) -> bool:
        return self._thread is not None

    @property
    def running_key(self):
        return None if self._thread is None else self._thread.key

    @property
    def pending_key(self):
        return None if self._pending is None else self._pending[0]

    def cached(self, key):
        return self._cache.get(key)

    @property
    def cache_nbytes(self) -> int:
        """Bytes held by the cached results (:func:`result_nbytes`)."""
        return sum(self._sizes.values())

    # ------------------------------------------------------------------ control
    def submit(self, key, fn: Callable) -> bool:
        """Ask for ``key`` (computed by ``fn`` if not cached). True when answered from the cache.

        A cache hit emits :attr:`finished` at once (and drops a pending request); a request for
        the key already running is a no-op.
        """
        if self._closing:
            return False
        if key in self._cache:
            self._cache.move_to_end(key)
            self._pending = None
            if self._thread is not None:
                self._thread.cancel_event.set()
            self.finished.emit(key, self._cache[key])
            return True
        if self._thread is not None:
            if self._thread.key == key and not self._thread.cancel_event.is_set():
                self._pending = None
                return False
            self._pending = (key, fn)
            self._thread.cancel_event.set()
            return False
        self._start(key, fn)
        return False

    def cancel(self) -> None:
        """Stop the running job (its result is dropped) and forget the pending one."""
        self._pending = None
        if self._thread is not None:
            self._thread.cancel_event.set()

    def shutdown(self, timeout_ms: int = 10000) -> bool:
        """Cancel everything and wait for the worker thread to return. True if it did."""
        self._closing = True
        self.cancel()
        th = self._thread
        if th is None:
            return True
        ok = th.wait(timeout_ms)
        self._thread = None
        if ok:
            self._release(th)
        return ok

    # ------------------------------------------------------------------ internals
    def _start(self, key, fn) -> None:
        th = _Thread(key, fn, self)
        # the signals are emitted in the worker thread: always queue them to the GUI thread
        q = Qt.ConnectionType.QueuedConnection
        th.progressed.connect(lambda payload, k=key: self.progress.emit(k, payload), q)
        th.succeeded.connect(lambda result, t=th: self._on_success(t, result), q)
        th.errored.connect(lambda msg, tb, t=th: self._on_error(t, msg, tb), q)
        th.finished.connect(lambda t=th: self._on_thread_finished(t), q)
        was_busy = self._thread is not None
        self._thread = th
        self.started.emit(key)
        if not was_busy:
            self.busyChanged.emit(True)
        GcGuard.acquire()
        th.released = False
        th.start()

    def _on_success(self, th: _Thread, result) -> None:
        if self._closing or th is not self._thread:
            return
        if th.cancel_event.is_set() or getattr(result, "cancelled", False):
            self.cancelled.emit(th.key)
            return
        self._store(th.key, result)
        self.finished.emit(th.key, result)

    def _store(self, key, result) -> None:
        """Cache ``result``; the oldest results go first when there are more than ``cache_size`` or
        they hold more than ``cache_bytes`` (the newest result is always kept)."""
        self._cache[key] = result
        self._cache.move_to_end(key)
        self._sizes[key] = result_nbytes(result)
        while len(self._cache) > 1 and (len(self._cache) > self._cache_size
                                        or sum(self._sizes.values()) > self._cache_bytes):
            old, _ = self._cache.popitem(last=False)
            self._sizes.pop(old, None)

    def _on_error(self, th: _Thread, message: str, tb: str) -> None:
        if self._closing or th is not self._thread:
            return
        self.last_traceback = tb
        if th.cancel_event.is_set():
            self.cancelled.emit(th.key)
            return
        self.failed.emit(th.key, message)

    @staticmethod
    def _release(th: _Thread) -> None:
        if not getattr(th, "released", True):
            th.released = True
            GcGuard.release()

    def _on_thread_finished(self, th: _Thread) -> None:
        self._release(th)
        th.setParent(None)  # PySide6 crashes if this queue is deleted while a child's deleteLater is pending
        if th is not self._thread:
            th.deleteLater()
            return
        self._thread = None
        th.deleteLater()
        if self._pending is not None and not self._closing:
            key, fn = self._pending
            self._pending = None
            if key in self._cache:
                self.finished.emit(key, self._cache[key])
            else:
                self._start(key, fn)
                return
        self.busyChanged.emit(False)
