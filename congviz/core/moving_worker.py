"""The joint optimisation of :mod:`congviz.core.moving` in a child process that a cancel can stop at once.

The normals' factorisation (``cholespy``) holds the interpreter lock for seconds on large meshes
(docs/moving-vertices.md "Cancel"), and one matrix-vector product of the Jacobian takes a large
part of a second at a million faces, so a cancel flag polled by the optimiser can wait far longer
than the app's bound. :func:`optimize_in_worker` runs :func:`~congviz.core.moving.optimize_mesh_and_normals`
in a fresh Python process (``python -m congviz.core.moving_worker DIR``: inputs and result as files in
``DIR``, one progress line per accepted step on its standard output, the last accepted state saved
after every step) and polls ``cancel`` every :data:`POLL_SECONDS` while it waits: a cancel kills the
process and returns the last accepted state with ``cancelled=True``.
"""

from __future__ import annotations

import json
import os
import pickle
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

from congviz.core.linalg import POLL_INTERVAL, is_cancelled
from congviz.core.optimize import Progress
from congviz.core.process import exit_with_parent

#: How often the parent checks ``cancel`` while the child works (seconds): as a polled pass does.
POLL_SECONDS = POLL_INTERVAL
_PROGRESS = "progress "


def optimize_in_worker(mesh, initial_normals, options: dict, progress=None, cancel=None):
    """``optimize_mesh_and_normals(mesh, initial_normals, **options)`` in a child process.

    ``progress`` receives the child's :class:`~congviz.core.optimize.Progress` reports; ``cancel``
    (``threading.Event`` or callable) is polled every :data:`POLL_SECONDS`. Raises ``RuntimeError``
    (with the child's last error line) if the child fails.
    """
    with tempfile.TemporaryDirectory(prefix="congviz-denoise-") as tmp:
        d = Path(tmp)
        arrays = {"vertices": np.asarray(mesh.vertices, dtype=np.float64),
                  "faces": np.asarray(mesh.faces, dtype=np.int64),
                  "initial_normals": np.asarray(initial_normals, dtype=np.float64)}
        for key in ("boundary_mask", "target_normals"):
            if options.get(key) is not None:
                arrays[key] = np.asarray(options[key])
        for key, value in arrays.items():  # one file each, a cancel check between (~50 ms each at 1M faces)
            np.save(d / f"{key}.npy", value)
            if is_cancelled(cancel):
                return _cancelled_report(mesh, initial_normals, options, d, 0)
        scalars = {k: v for k, v in options.items() if k not in ("boundary_mask", "target_normals")}
        scalars["_arrays"] = list(arrays)
        (d / "options.json").write_text(json.dumps(scalars))
        env = dict(os.environ)
        env.setdefault("OMP_NUM_THREADS", "1")
        # the child's stderr goes to a file: a pipe read only at the end would block a talkative child
        errors = open(d / "stderr.txt", "wb")  # noqa: SIM115 (closed below, after the child)
        try:
            proc = subprocess.Popen([sys.executable, "-m", "congviz.core.moving_worker", str(d)],
                                    stdout=subprocess.PIPE, stderr=errors, env=env)
        except OSError as exc:
            errors.close()
            raise RuntimeError(f"the optimisation's worker process did not start: {exc}") from exc
        lines: queue.Queue = queue.Queue()
        reader = threading.Thread(target=_read_lines, args=(proc.stdout, lines), daemon=True)
        reader.start()
        last_iteration = 0
        try:
            while True:
                try:
                    line = lines.get(timeout=POLL_SECONDS)
                except queue.Empty:
                    line = None
                if line is not None and line.startswith(_PROGRESS):
                    p = Progress(**json.loads(line[len(_PROGRESS):]))
                    last_iteration = p.iteration
                    if progress is not None:
                        progress(p)
                if is_cancelled(cancel):
                    proc.kill()  # reaped in the background: a child of gigabytes takes a while to go
                    threading.Thread(target=proc.wait, daemon=True).start()
                    return _cancelled_report(mesh, initial_normals, options, d, last_iteration)
                if line is None and proc.poll() is not None and lines.empty():
                    break
        finally:
            if proc.poll() is None:
                proc.kill()
                threading.Thread(target=proc.wait, daemon=True).start()
            errors.close()
        err = (d / "stderr.txt").read_text(errors="replace").strip().splitlines()
        if proc.returncode != 0 or not (d / "result.pkl").exists():
            detail = err[-1] if err else f"exit status {proc.returncode}"
            raise RuntimeError(f"the optimisation's worker process failed: {detail}")
        with open(d / "result.pkl", "rb") as fh:
            report = pickle.load(fh)
        return report


def _read_lines(stream, out: queue.Queue) -> None:
    for raw in iter(stream.readline, b""):
        out.put(raw.decode(errors="replace").rstrip("\n"))
    stream.close()


def _cancelled_report(mesh, initial_normals, options, d: Path, iterations: int):
    """The report of a run the caller cancelled: the child's last saved state (else the input), with
    no residuals computed (``nan``: a cancelled analysis discards the result, and at a million faces
    they would take a second)."""
    from congviz.core import moving

    vertices, normals = np.array(mesh.vertices, dtype=np.float64), np.array(initial_normals, dtype=np.float64)
    state = d / "state.npz"
    if state.exists():
        try:
            with np.load(state) as z:
                vertices, normals = z["vertices"], z["normals"]
        except (OSError, ValueError, KeyError):  # a save the kill interrupted: the input state
            pass
    disp_max, disp_rms = moving.displacement_stats(vertices, mesh.vertices)
    nan = float("nan")
    return moving.MovingReport(
        vertices=vertices, normals=normals, vertices_initial=np.array(mesh.vertices, dtype=np.float64),
        normals_initial=np.array(initial_normals, dtype=np.float64), version=int(options["version"]), c=nan, n=nan,
        c_initial=nan, n_initial=nan, objective=nan, terms={}, iterations=iterations, seconds=0.0, converged=False,
        cancelled=True, flipped=np.einsum("ij,ij->i", normals, initial_normals) < 0.0, weights=dict(options["weights"]),
        free_boundary=bool(options["free_boundary"]), displacement_max=disp_max, displacement_rms=disp_rms,
        edge_length=float(mesh.mean_edge_length), solver="worker")


def _child(directory: str) -> int:
    from congviz.core.mesh import TriMesh
    from congviz.core.moving import optimize_mesh_and_normals

    exit_with_parent(os.getppid())  # a killed app must not leave gigabytes of work running
    d = Path(directory)
    options = json.loads((d / "options.json").read_text())
    arrays = {k: np.load(d / f"{k}.npy") for k in options.pop("_arrays")}
    mesh = TriMesh(arrays.pop("vertices"), arrays.pop("faces"))
    e0 = arrays.pop("initial_normals")
    options.update(arrays)

    def on_step(vertices, normals) -> None:  # the last accepted state, for a cancel (written, then renamed)
        np.savez(d / "state.tmp.npz", vertices=vertices, normals=normals)
        os.replace(d / "state.tmp.npz", d / "state.npz")

    def progress(p: Progress) -> None:
        fields = {k: float(v) if isinstance(v, (float, np.floating)) else int(v) for k, v in vars(p).items()}
        sys.stdout.write(_PROGRESS + json.dumps(fields) + "\n")
        sys.stdout.flush()

    t0 = time.perf_counter()
    report = optimize_mesh_and_normals(mesh, e0, progress=progress, _on_step=on_step, **options)
    report.seconds = time.perf_counter() - t0
    with open(d / "result.tmp.pkl", "wb") as fh:
        pickle.dump(report, fh, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(d / "result.tmp.pkl", d / "result.pkl")
    return 0


if __name__ == "__main__":
    raise SystemExit(_child(sys.argv[1]))
