"""Batches: analyse many meshes, one result file per mesh and one summary table.

    from congviz.batch import run_batch
    report = run_batch(["meshes/", "scans/*.ply"], "out/", workers=2)       # local process pool
    report = run_batch(["meshes/"], "out/", scheduler="tcp://host:8786")     # a Dask cluster

Inputs are files, folders (every mesh file below them) and glob patterns. Each mesh is one task,
:func:`run_task`: load, analyse (the same :func:`congviz.core.analysis.analyze` as the CLI), write
the result (``.npz``, ``.vtp``, ``.csv`` or ``.ply``, :func:`congviz.core.export.write_result`)
and a small ``NAME.summary.json`` with the mesh's summary row, both atomically. A task never
raises: a failure is a row with ``status = "failed"`` and the error message. Tasks carry only
paths and settings and return only the row, so a worker holds one mesh at a time.

Resumable: a mesh whose result and row file are newer than the input (and were made with the same
settings and format) is not recomputed; its row is read back (``status = "skipped"``).

The summary (``summary.csv``, and ``summary.parquet`` when pyarrow is installed) has one row per
mesh, in input order: :data:`SUMMARY_COLUMNS`.
"""

from __future__ import annotations

import csv
import glob
import io
import json
import math
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from congviz.core.atomic import OutputError, atomic_write, atomic_write_text, temporary_owner
from congviz.core.process import exit_with_parent

# NumPy, SciPy and the analysis are imported inside the functions: a pool worker sets its thread
# counts (THREAD_VARIABLES) before they load; multiprocessing, Dask (``distributed``, optional) and
# pyarrow (optional) load only for the batches that use them.

#: Result formats of a batch (the suffix of each per-mesh result).
FORMATS = ("npz", "vtp", "csv", "ply")
#: Quantiles of H and K in the summary: column suffix -> q.
QUANTILES = {"min": 0.0, "p05": 0.05, "p25": 0.25, "p50": 0.5, "p75": 0.75, "p95": 0.95, "max": 1.0}
SUMMARY_COLUMNS = (
    "mesh", "input", "output", "status", "faces", "vertices", "components", "dof", "normality", "method",
    "c", "n", "iterations", "converged",
    "beta_max", "beta_mean", "beta_median",
    *[f"H_{k}" for k in QUANTILES], *[f"K_{k}" for k in QUANTILES],
    "seconds", "warnings", "error",
)
#: Summary columns that are text (the rest are numbers or booleans, empty when unknown).
TEXT_COLUMNS = frozenset({"mesh", "input", "output", "status", "method", "warnings", "error"})
ROW_SUFFIX = ".summary.json"


class BatchError(Exception):
    """A problem with the batch request (no inputs, bad folder, unreachable scheduler): one line."""


@dataclass(frozen=True)
class Task:
    """One mesh of a batch: where it comes from, where its result and row go, and how to analyse it."""

    source: str
    output: str
    row_path: str
    settings: dict
    name: str


@dataclass
class BatchReport:
    rows: list[dict]
    summary_paths: list[Path]
    seconds: float
    interrupted: bool = False
    counts: dict = field(default_factory=dict)

    @property
    def n_failed(self) -> int:
        return sum(r["status"] == "failed" for r in self.rows)


# ------------------------------------------------------------------------------ planning
def expand_inputs(inputs: Iterable[str]) -> list[Path]:
    """Mesh files named by ``inputs``: files as given, folders searched recursively, globs expanded.

    Duplicates are dropped (first occurrence kept). Raises :class:`BatchError` for an input that
    names nothing, or when no mesh file is found at all.
    """
    from congviz.core.io import SUPPORTED_EXTENSIONS

    found: list[Path] = []
    for item in inputs:
        p = Path(item)
        if p.is_dir():
            hits = _walk_meshes(p, SUPPORTED_EXTENSIONS)
            if not hits:
                raise BatchError(f"{p}: no mesh files ({', '.join(SUPPORTED_EXTENSIONS)}) in this folder")
            found += hits
        elif p.exists():
            found.append(p)
        elif glob.has_magic(item):
            # a pattern through a symlink loop matches one file under many spellings (up to the
            # kernel's 40 links deep): keep the shortest spelling of each file
            hits = sorted((Path(q) for q in glob.glob(item, recursive=True)
                           if Path(q).is_file() and Path(q).suffix.lower() in SUPPORTED_EXTENSIONS),
                          key=lambda q: (len(q.parts), str(q)))
            hits = sorted(_first_of_each_file(hits))
            if not hits:
                raise BatchError(f"{item}: the pattern matches no mesh files")
            found += hits
        else:
            raise BatchError(f"{p}: no such file or folder")
    seen, out = set(), []
    for p in found:
        key = os.path.realpath(p)
        if key not in seen:
            seen.add(key)
            out.append(p)
    if not out:
        raise BatchError("no input meshes")
    return out


def _walk_meshes(folder: Path, suffixes) -> list[Path]:
    """Mesh files below ``folder`` (sorted), following symbolic links to folders but entering each
    folder once (a link back up, a loop, is not followed again); hidden files and folders skipped."""
    hits: list[Path] = []
    seen: set[tuple[int, int]] = set()
    for root, dirs, files in os.walk(folder, followlinks=True):
        try:
            st = os.stat(root)
        except OSError:
            dirs[:] = []
            continue
        key = (st.st_dev, st.st_ino)
        if key in seen:
            dirs[:] = []
            continue
        seen.add(key)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        r = Path(root)
        hits += [r / f for f in files if not f.startswith(".") and Path(f).suffix.lower() in suffixes
                 and (r / f).is_file()]
    return sorted(_first_of_each_file(sorted(hits, key=lambda q: (len(q.parts), str(q)))))


def _first_of_each_file(paths):
    """``paths`` without later spellings of a file already listed."""
    seen = set()
    for q in paths:
        key = os.path.realpath(q)
        if key not in seen:
            seen.add(key)
            yield q


def result_names(paths: list[Path]) -> list[str]:
    """Distinct result names: the file stem, with the parent folders (and suffix) added only when
    two inputs would otherwise collide (``a/bunny.obj``, ``b/bunny.obj`` → ``a__bunny``, ``b__bunny``)."""
    stems = [p.stem for p in paths]
    if len(set(stems)) == len(stems):
        return stems
    absolute = [Path(os.path.abspath(p)) for p in paths]
    common = Path(os.path.commonpath([str(a.parent) for a in absolute]))
    names = []
    for a in absolute:
        rel = a.relative_to(common)
        names.append("__".join((*rel.parent.parts, rel.stem)))
    if len(set(names)) != len(names):  # same folder and stem, different suffix: keep the suffix
        names = [n + "_" + a.suffix.lstrip(".").lower() for n, a in zip(names, absolute, strict=True)]
    return names


def plan(inputs: Iterable[str], out_dir, settings=None, fmt: str = "npz") -> list[Task]:
    """The tasks of a batch (one per mesh), in input order. ``settings``: as for
    :func:`~congviz.core.analysis.analyze` (``AnalysisSettings``, a mapping of setting names, or
    ``None``), checked before any work (:class:`~congviz.core.analysis.AnalysisError`)."""
    from congviz.core.analysis import settings_with

    if fmt not in FORMATS:
        raise BatchError(f"unknown result format {fmt!r} (choose {', '.join(FORMATS)})")
    settings = settings_with(settings)
    out_dir = Path(out_dir)
    paths = expand_inputs(inputs)
    # results written as meshes (.ply) inside an input folder are not inputs of the next run
    out_real = os.path.realpath(out_dir)
    paths = [q for q in paths if os.path.dirname(os.path.realpath(q)) != out_real]
    if not paths:
        raise BatchError(f"no input meshes outside the output folder {out_dir}")
    sd = settings.to_dict()
    return [Task(source=str(p), output=str(out_dir / f"{n}.{fmt}"), row_path=str(out_dir / f"{n}{ROW_SUFFIX}"),
                 settings=sd, name=n) for p, n in zip(paths, result_names(paths), strict=True)]


# ------------------------------------------------------------------------------ one task
def _quantile_columns(prefix: str, values) -> dict:
    import numpy as np

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {f"{prefix}_{k}": None for k in QUANTILES}
    qs = np.quantile(x, list(QUANTILES.values()))
    return {f"{prefix}_{k}": float(v) for k, v in zip(QUANTILES, qs, strict=True)}


def _components(mesh) -> int:
    from scipy.sparse.csgraph import connected_components

    return int(connected_components(mesh.vertex_adjacency, directed=False)[0])


def summary_row(analysis, task: Task, seconds: float) -> dict:
    """The summary row of one analysed mesh (:data:`SUMMARY_COLUMNS`)."""
    s = analysis.summary()
    row = {
        "mesh": task.name, "input": task.source, "output": task.output, "status": "ok",
        "faces": s["faces"], "vertices": s["vertices"], "components": _components(analysis.mesh), "dof": s["dof"],
        "normality": s["normality"], "method": s["method"], "c": s["residual_c"], "n": s["residual_n"],
        "iterations": s["iterations"], "converged": s["converged"],
        "beta_max": s["beta_max"], "beta_mean": s["beta_mean"], "beta_median": s["beta_median"],
        **_quantile_columns("H", analysis.H), **_quantile_columns("K", analysis.K),
        "seconds": seconds, "warnings": "; ".join(analysis.warnings), "error": "",
    }
    return row


def failed_row(task: Task, error: str, seconds: float = 0.0, status: str = "failed") -> dict:
    row = dict.fromkeys(SUMMARY_COLUMNS)
    row.update(mesh=task.name, input=task.source, output="", status=status, seconds=seconds, warnings="",
               error=error)
    return row


def is_up_to_date(task: Task) -> dict | None:
    """The stored row when ``task``'s result and row are newer than its input and match its settings."""
    try:
        t_in = os.path.getmtime(task.source)
        if os.path.getmtime(task.output) < t_in or os.path.getmtime(task.row_path) < t_in:
            return None
        with open(task.row_path, encoding="utf-8") as fh:
            stored = json.load(fh)
    except (OSError, ValueError):
        return None
    row = stored.get("row") if isinstance(stored, dict) else None
    if not isinstance(row, dict) or stored.get("settings") != task.settings:
        return None
    # the same file under another spelling of the folder (out/, ./out, a symlink to it) is the same result
    if not isinstance(row.get("output"), str) or os.path.realpath(row["output"]) != os.path.realpath(task.output):
        return None
    return {**row, "output": task.output} if row.get("status") == "ok" else None


#: Set in pool workers by :func:`_init_worker`: the batch's cancellation flag.
_CANCEL = None


def run_task(task: Task, cancel=None) -> dict:
    """Analyse one mesh and write its result and row file; never raises (errors become the row).

    ``cancel`` (``is_set()`` or a callable) stops the optimiser; a cancelled mesh writes nothing.
    """
    from congviz.core.analysis import AnalysisSettings, analyze
    from congviz.core.export import write_result
    from congviz.core.linalg import Cancelled

    cancel = _CANCEL if cancel is None else cancel
    t0 = time.perf_counter()
    try:
        result = analyze(task.source, AnalysisSettings.from_dict(task.settings), cancel=cancel)
        if result.cancelled:
            return failed_row(task, "cancelled", time.perf_counter() - t0, status="cancelled")
        write_result(result, task.output)
        row = summary_row(result, task, time.perf_counter() - t0)
        del result
        atomic_write_text(task.row_path, json.dumps({"settings": task.settings, "row": _finite(row)}))
        return row
    except KeyboardInterrupt:
        raise
    except Cancelled:  # stopped before the optimiser started (e.g. in the jet fit)
        return failed_row(task, "cancelled", time.perf_counter() - t0, status="cancelled")
    except Exception as exc:  # a failure is recorded, never fatal
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        if not isinstance(exc, (OSError, ValueError)) and type(exc).__name__ not in ("MeshError", "AnalysisError"):
            msg = f"{type(exc).__name__}: {msg}"
        return failed_row(task, msg, time.perf_counter() - t0)


def _finite(row: dict) -> dict:
    """NaN/inf numbers as ``None`` (JSON has no NaN; an empty cell in the summary)."""
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}


#: Thread pools limited to one thread per worker process (N workers share N cores), unless set.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "CONGVIZ_JET_THREADS")


def _init_worker(cancel_event, parent_pid: int | None = None) -> None:
    """Pool worker start-up: Ctrl-C is the parent's business; share its cancellation flag; one
    BLAS/OpenMP thread and one jet-fit thread (set before numpy and congviz.core are imported: this
    module imports neither at the top); exit when the parent dies (:func:`exit_with_parent`)."""
    global _CANCEL
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for name in THREAD_VARIABLES:
        os.environ.setdefault(name, "1")
    _CANCEL = cancel_event
    if parent_pid is not None:
        exit_with_parent(parent_pid)


# ------------------------------------------------------------------------------ executors
def _run_local(tasks: list[Task], workers: int, on_row: Callable[[int, dict], None], fn=None) -> None:
    """Run ``tasks`` on a local process pool (spawned workers, one mesh at a time each).

    ``fn`` (default :func:`run_task`) is the picklable function run per task."""
    fn = run_task if fn is None else fn
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    ctx = mp.get_context("spawn")
    cancel = ctx.Event()
    broken: list[int] = []
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                               initargs=(cancel, os.getpid()))
    futures = {}
    try:
        futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            i = futures[fut]
            try:
                on_row(i, fut.result())
            except BrokenProcessPool:
                broken.append(i)
    except KeyboardInterrupt:
        cancel.set()
        for f in futures:
            f.cancel()
        pids = list(getattr(pool, "_processes", {}))
        _shutdown(pool, grace=5.0)
        _remove_temporaries(tasks, pids)
        raise
    pool.shutdown(wait=True)
    # a worker died (e.g. a crash in a native library): retry those meshes one per fresh worker,
    # so the mesh that kills its worker is the only one recorded as failed
    for i in sorted(broken):
        with ProcessPoolExecutor(max_workers=1, mp_context=ctx, initializer=_init_worker,
                                 initargs=(cancel, os.getpid())) as solo:
            try:
                row = solo.submit(fn, tasks[i]).result()
            except BrokenProcessPool:
                row = failed_row(tasks[i], "the worker process died while analysing this mesh")
        on_row(i, row)


def _shutdown(pool, grace: float) -> None:
    """Let running tasks notice the cancellation for ``grace`` seconds, then end the workers."""
    procs = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + grace
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.terminate()
            p.join(2.0)


def _temporaries(tasks: list[Task]):
    """``(path, owner pid or None)`` of the atomic writers' temporary files of ``tasks``' targets."""
    for t in tasks:
        for target in (t.output, t.row_path):
            p = Path(target)
            for tmp in p.parent.glob(f".{glob.escape(p.name)}.*"):
                owner = temporary_owner(tmp.name, p.name)
                if owner is not False:
                    yield tmp, owner


def _remove_temporaries(tasks: list[Task], pids) -> None:
    """Remove the temporary files the processes ``pids`` (this batch's workers, terminated) left;
    another batch writing into the same folder keeps its own."""
    pids = set(pids)
    for tmp, owner in _temporaries(tasks):
        if owner in pids:
            _unlink(tmp)


#: A temporary file of the old form (no writer id) older than this is debris of a killed run.
STALE_SECONDS = 600.0


def remove_debris(tasks: list[Task]) -> int:
    """Remove temporary files of ``tasks``' targets whose writer is gone (a killed run): their
    process no longer exists (or, for the old form without an id, they are older than
    :data:`STALE_SECONDS`). Returns how many were removed."""
    n = 0
    now = time.time()
    for tmp, owner in _temporaries(tasks):
        if owner is None:
            try:
                dead = now - tmp.stat().st_mtime > STALE_SECONDS
            except OSError:
                continue
        else:
            dead = not _process_exists(owner)
        if dead and _unlink(tmp):
            n += 1
    return n


def _process_exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, ValueError):
        return True  # someone else's process (or an id we cannot ask about): not ours to judge
    return True


def _unlink(p: Path) -> bool:
    try:
        p.unlink()
        return True
    except OSError:
        return False


#: How often a batch's client tells the cluster it is alive, and how long its silence may last
#: before the running meshes count it as gone (seconds).
HEARTBEAT = 2.0
CLIENT_SILENCE = 15.0


class ClusterCancel:
    """A batch's cancellation flag on a Dask cluster: a ``distributed.Event`` polled at most every
    ``interval`` seconds (the optimiser asks after every CG iteration; each poll is a round trip
    to the scheduler). With ``alive`` (the name of a ``distributed.Variable`` the batch's client
    bumps every :data:`HEARTBEAT` seconds) the flag is also set when the client has been silent for
    :data:`CLIENT_SILENCE` seconds: a killed batch's meshes stop instead of running on for nobody.
    Picklable: it is sent to the workers with the tasks."""

    def __init__(self, name: str, interval: float = 0.5, alive: str | None = None):
        self.name, self.interval, self.alive = name, float(interval), alive
        self._event = None
        self._variable = None
        self._next = 0.0
        self._set = False
        self._beat = None  # the last heartbeat value seen, and when (local monotonic clock)
        self._beat_seen = time.monotonic()

    def __getstate__(self):
        return {"name": self.name, "interval": self.interval, "alive": self.alive}

    def __setstate__(self, state):
        self.__init__(state["name"], state["interval"], state.get("alive"))

    def is_set(self) -> bool:
        if self._set:
            return True
        now = time.monotonic()
        if now >= self._next:
            self._next = now + self.interval
            try:
                if self._event is None:
                    from distributed import Event

                    self._event = Event(self.name)
                self._set = bool(self._event.is_set())
            except Exception:  # no scheduler to ask (e.g. run outside a worker): never cancelled
                self._set = False
            if not self._set and self.alive is not None:
                self._set = self.client_gone(self._heartbeat(), now)
        return self._set

    def _heartbeat(self):
        try:
            if self._variable is None:
                from distributed import Variable

                self._variable = Variable(self.alive)
            return self._variable.get(timeout=1)
        except Exception:  # no scheduler to ask, or no beat yet: nothing new
            return self._beat

    def client_gone(self, beat, now: float) -> bool:
        """Whether the client is silent: its heartbeat ``beat`` unchanged for :data:`CLIENT_SILENCE`
        seconds of this worker's clock at ``now`` (clocks of different machines are not compared)."""
        if beat != self._beat:
            self._beat, self._beat_seen = beat, now
            return False
        return now - self._beat_seen > CLIENT_SILENCE


#: Seconds to wait for the scheduler's port to accept a connection before giving up.
SCHEDULER_CONNECT_TIMEOUT = 5.0


def _check_scheduler_address(address: str) -> None:
    """Refuse a malformed address, or a TCP scheduler that does not accept connections, before a
    ``distributed.Client`` exists: a client that failed to connect blocks 20 s in its finaliser
    and prints a traceback at exit."""
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port
    from distributed.comm.registry import get_backend

    try:
        scheme, loc = parse_address(address)
        get_backend(scheme)
        host_port = parse_host_port(loc) if scheme in ("tcp", "tls", "ws", "wss") else None
    except (ValueError, TypeError) as exc:
        raise BatchError(f"--scheduler {address}: not a scheduler address ({exc}; e.g. tcp://host:8786)") from None
    if host_port is not None:
        try:
            socket.create_connection(host_port, timeout=SCHEDULER_CONNECT_TIMEOUT).close()
        except OSError as exc:
            raise BatchError(f"cannot reach the Dask scheduler at {address}: {exc.strerror or exc}") from None


def _run_dask(tasks: list[Task], address: str, on_row: Callable[[int, dict], None]) -> None:
    """Run ``tasks`` on the Dask distributed cluster whose scheduler is at ``address``."""
    try:
        from distributed import Client
        from distributed import as_completed as dask_completed
    except ImportError:
        raise BatchError("--scheduler needs Dask distributed: pip install 'congviz[dask]'") from None
    _check_scheduler_address(address)
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BatchError(f"cannot reach the Dask scheduler at {address}: {exc}") from None
    try:

        from distributed import Event, Variable

        tag = f"{os.getpid()}-{time.time_ns()}"
        cancel = Event(f"congviz-cancel-{tag}", client=client)
        alive = Variable(f"congviz-alive-{tag}", client=client)
        stop = threading.Event()

        def heartbeat() -> None:  # the running meshes stop when this falls silent (a killed batch)
            beat = 0
            while not stop.is_set():
                beat += 1
                try:
                    alive.set(beat)
                except Exception:  # the scheduler went away: the main loop reports it
                    return
                stop.wait(HEARTBEAT)

        beats = threading.Thread(target=heartbeat, name="congviz-heartbeat", daemon=True)
        beats.start()
        futures = client.map(run_task, tasks, pure=False, key=[f"congviz-{t.name}-{tag}" for t in tasks],
                             cancel=ClusterCancel(cancel.name, alive=alive.name))
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in dask_completed(futures, loop=client.loop):
                i = index[fut.key]
                try:
                    row = fut.result()
                except Exception as exc:  # the task could not run (worker lost, unpicklable, ...)
                    row = failed_row(tasks[i], f"dask: {type(exc).__name__}: {exc}")
                on_row(i, row)
        except KeyboardInterrupt:  # running meshes stop at their next poll and write nothing
            cancel.set()
            client.cancel(futures)
            raise
        finally:
            stop.set()
            beats.join(5.0)
    finally:
        client.close()


# ------------------------------------------------------------------------------ the batch
def write_summary(rows: list[dict], out_dir) -> list[Path]:
    """``summary.csv`` (always) and ``summary.parquet`` (when pyarrow is installed), atomically."""

    out_dir = Path(out_dir)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=SUMMARY_COLUMNS, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r.get(k) is None else r.get(k)) for k in SUMMARY_COLUMNS})
    paths = [atomic_write_text(out_dir / "summary.csv", buf.getvalue())]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return paths
    columns = {}
    for k in SUMMARY_COLUMNS:
        vals = [r.get(k) for r in rows]
        if k in TEXT_COLUMNS:
            columns[k] = pa.array(["" if v is None else str(v) for v in vals], pa.string())
        elif k == "converged":
            columns[k] = pa.array([None if v is None else bool(v) for v in vals], pa.bool_())
        else:
            columns[k] = pa.array([None if v is None else float(v) for v in vals], pa.float64())
    table = pa.table(columns)
    paths.append(atomic_write(out_dir / "summary.parquet", lambda tmp: pq.write_table(table, tmp)))
    return paths


def _check_writable(out_dir: Path) -> None:
    """Write and remove a probe file: a folder congviz cannot write into is refused before any mesh
    is analysed (not after all of them)."""

    probe = out_dir / f".congviz-probe-{os.getpid()}"
    try:
        atomic_write_text(probe, "probe\n")
    except OutputError as exc:
        reason = str(exc).split("cannot write: ", 1)[-1]
        raise BatchError(f"{out_dir}: cannot write into the folder: {reason}") from None
    _unlink(probe)


def run_batch(inputs, out_dir, settings=None, *, fmt: str = "npz", workers: int | None = None,
              scheduler: str | None = None, resume: bool = True,
              on_progress: Callable[[int, int, dict], None] | None = None) -> BatchReport:
    """Analyse every mesh of ``inputs`` into ``out_dir`` and write the summary (see the module doc).

    ``workers``: local process pool size (default: the number of CPUs); ``scheduler``: the address
    of a Dask distributed scheduler instead; ``resume``: skip meshes whose result is up to date.
    ``on_progress(done, total, row)`` is called as each mesh finishes. Ctrl-C
    (``KeyboardInterrupt``) cancels the running meshes and writes no summary (finished results
    stay; a second run resumes from them).
    """
    t0 = time.perf_counter()
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise BatchError(f"{out_dir}: not a folder")
    tasks = plan(inputs, out_dir, settings, fmt)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BatchError(f"{out_dir}: cannot create the folder: {exc.strerror or exc}") from None
    _check_writable(out_dir)
    remove_debris(tasks)  # temporary files of a killed run (never those of a batch still writing)
    rows: list[dict | None] = [None] * len(tasks)
    done = 0

    def on_row(i: int, row: dict) -> None:
        nonlocal done
        rows[i] = row
        done += 1
        if on_progress is not None:
            on_progress(done, len(tasks), row)

    todo = []
    for i, t in enumerate(tasks):
        stored = is_up_to_date(t) if resume else None
        if stored is not None:
            on_row(i, {**dict.fromkeys(SUMMARY_COLUMNS), **stored, "status": "skipped"})
        else:
            todo.append(i)
    if todo:
        sub = [tasks[i] for i in todo]

        def on_sub(j: int, row: dict) -> None:
            on_row(todo[j], row)

        if scheduler:
            _run_dask(sub, scheduler, on_sub)
        else:
            n = max(1, min(int(workers or os.cpu_count() or 1), len(sub)))
            _run_local(sub, n, on_sub)
    final = [r if r is not None else failed_row(t, "not run") for r, t in zip(rows, tasks, strict=True)]
    paths = write_summary(final, out_dir)
    counts = {s: sum(r["status"] == s for r in final) for s in ("ok", "skipped", "failed", "cancelled")}
    return BatchReport(rows=final, summary_paths=paths, seconds=time.perf_counter() - t0, counts=counts)
