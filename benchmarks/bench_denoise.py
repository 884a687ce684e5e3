"""Scaling of ``--denoise`` against the default run: whole-process time, peak memory, iterations, H error.

    python benchmarks/bench_denoise.py [--sizes 10000,30000,100000,300000,1000000]
        [--kinds torus,ellipsoid,irregular torus] [--modes default,denoise] [--sigma 0.1]
        [--workdir DIR] [--pythonpath DIR] [--real a.obj,b.obj] [--cancel-probe FACES]

Each mesh (:func:`make`: marching cubes (``skimage.measure.marching_cubes``) on an implicit torus
or ellipsoid, vertices projected onto the surface, or the irregular torus; Gaussian vertex noise of
``--sigma`` mean edge lengths, seed 0) is written once to an OBJ file in ``--workdir``; every run is
a fresh ``congviz analyze`` process (``--denoise`` or not, ``--out`` a CSV of the face curvatures),
timed from start to exit, its peak resident memory read by a small wrapper process. The H error is
the relative RMS over faces (docs/accuracy.md) at the face barycenters projected onto the exact
surface. ``--pythonpath`` runs another checkout of congviz (A/B comparisons: interleave the runs).
``--real`` adds real models (OBJ files, noise added as above), whose H error is the relative RMS
of the face H against the default run's on the clean model (relative to that H's RMS). Prints a
Markdown table (docs/moving-vertices.md "Scan scale").
``--cancel-probe FACES`` then runs ``--denoise`` on the noisy torus of that size in this process with
a cancel handle (the app's Analysis ▸ Denoise path) that never cancels and records when it is asked
(bench.py's ``_CancelProbe``): the longest stretch between two checks (this thread's CPU time and the
wall time) and the places it lies between.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from congviz.core import surfaces as S
from congviz.core.export import read_csv
from congviz.core.mesh import TriMesh

# ------------------------------------------------------------------ the noisy test meshes
#: Exact surfaces of the generated meshes (for the H errors).
SURFACES = {"torus": S.torus(), "ellipsoid": S.ellipsoid(), "irregular torus": S.torus()}


def _implicit(kind: str, x, y, z):
    if kind == "torus":
        return (np.sqrt(x * x + y * y) - 1.0) ** 2 + z * z - 0.4**2
    return x * x + (y / 0.75) ** 2 + (z / 0.5) ** 2 - 1.0


def marching_cubes_mesh(kind: str, n_faces: int) -> TriMesh:
    """A marching-cubes mesh of ``kind`` (``"torus"`` or ``"ellipsoid"``) with about ``n_faces`` faces."""
    area = 4 * np.pi**2 * 0.4 if kind == "torus" else 6.78
    mesh = _marching_cubes(kind, float(np.sqrt(area / (0.59 * n_faces))))
    # faces ∝ step⁻²: one correction of the step hits the requested count within a few percent
    return _marching_cubes(kind, float(np.sqrt(area / (0.59 * n_faces)) * np.sqrt(mesh.n_faces / n_faces)))


def _marching_cubes(kind: str, step: float) -> TriMesh:
    from skimage.measure import marching_cubes

    lo, hi = (np.array([-1.5, -1.5, -0.5]), np.array([1.5, 1.5, 0.5])) if kind == "torus" else (
        np.array([-1.1, -0.85, -0.6]), np.array([1.1, 0.85, 0.6]))
    axes = [np.arange(lo[d] - step, hi[d] + 2 * step, step) for d in range(3)]
    X, Y, Z = np.meshgrid(*axes, indexing="ij")
    vol = _implicit(kind, X, Y, Z)
    del X, Y, Z
    verts, faces, _, _ = marching_cubes(vol, 0.0, spacing=(step, step, step))
    del vol
    verts = verts + np.array([a[0] for a in axes])
    verts = SURFACES[kind].project(verts)
    mesh = TriMesh(verts, faces.astype(np.int64), name=f"marching-cubes {kind}")
    return S._orient_like(mesh, SURFACES[kind])


def irregular_torus(n_faces: int) -> TriMesh:
    return S.irregular_torus_mesh(max(100, n_faces // 2))


def noisy(mesh: TriMesh, sigma: float = 0.1, seed: int = 0) -> TriMesh:
    """``mesh`` with Gaussian vertex noise of ``sigma`` mean edge lengths."""
    rng = np.random.default_rng(seed)
    v = mesh.vertices + sigma * mesh.mean_edge_length * rng.standard_normal(mesh.vertices.shape)
    return TriMesh(v, mesh.faces, name=mesh.name)


def make(kind: str, n_faces: int, sigma: float = 0.1, seed: int = 0) -> tuple[TriMesh, S.Surface]:
    """A noisy mesh of ``kind`` (``torus``, ``ellipsoid``: marching cubes; ``irregular torus``) and its surface."""
    base = irregular_torus(n_faces) if kind == "irregular torus" else marching_cubes_mesh(kind, n_faces)
    return noisy(base, sigma, seed), SURFACES[kind]


# ------------------------------------------------------------------ the runs


def _write_obj(mesh, path: Path) -> None:
    with open(path, "w", encoding="ascii") as fh:
        np.savetxt(fh, mesh.vertices, fmt="v %.9g %.9g %.9g")
        np.savetxt(fh, mesh.faces + 1, fmt="f %d %d %d")


#: Runs the command in argv[1:] and prints its peak resident memory (KiB) and its CPU seconds (user +
#: system) on stderr's last line. A small parent of its own: a child's peak (``ru_maxrss``) starts at its
#: parent's size at fork, and the benchmark process holds the meshes.
_PEAK_WRAPPER = ("import resource, subprocess, sys; rc = subprocess.call(sys.argv[1:]); "
                 "u = resource.getrusage(resource.RUSAGE_CHILDREN); "
                 "print(u.ru_maxrss, u.ru_utime + u.ru_stime, file=sys.stderr); sys.exit(rc)")


def run_analyze(path: Path, denoise: bool, out: Path, pythonpath: str = "") -> dict:
    """One ``congviz analyze`` process: seconds, CPU seconds, peak RSS (MiB) and its JSON summary."""
    cmd = [sys.executable, "-m", "congviz", "analyze", str(path), "--json", "--quiet", "--out", str(out)]
    if denoise:
        cmd.append("--denoise")
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", _PEAK_WRAPPER, *cmd], capture_output=True, env=env,
                          cwd=tempfile.gettempdir())
    seconds = time.perf_counter() - t0
    err = proc.stderr.decode(errors="replace").strip().splitlines()
    if proc.returncode != 0:
        raise RuntimeError(f"{path}: congviz analyze failed: {' '.join(err[-3:])[-400:]}")
    summary = json.loads(proc.stdout.decode())
    peak, cpu = err[-1].split()
    return {"seconds": seconds, "cpu": float(cpu), "peak_mib": int(peak) / 1024, "summary": summary}


def h_error(csv: Path, surf: S.Surface) -> float:
    t = read_csv(csv)
    b = np.stack([t["bx"], t["by"], t["bz"]], axis=1)
    Ht, _ = surf.curvature(surf.project(b))
    return 100 * S.relative_rms_error(t["H"], Ht)


def h_against(csv: Path, reference: Path) -> float:
    """Relative RMS (%) of the face H in ``csv`` against those of ``reference`` (the same faces: a real
    model's default run on the clean file), relative to the RMS of the reference (a real model's
    largest |H| sits on a crease or a tip)."""
    h, t = read_csv(csv)["H"], read_csv(reference)["H"]
    ok = np.isfinite(h) & np.isfinite(t)
    return 100 * float(np.sqrt(np.mean((h[ok] - t[ok]) ** 2) / np.mean(t[ok] ** 2)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="10000,30000,100000,300000,1000000")
    ap.add_argument("--kinds", default="torus")
    ap.add_argument("--modes", default="default,denoise")
    ap.add_argument("--sigma", type=float, default=0.1)
    ap.add_argument("--workdir", default=str(Path(tempfile.gettempdir()) / "congviz-bench-denoise"))
    ap.add_argument("--pythonpath", default="", help="PYTHONPATH of the runs (another checkout of congviz)")
    ap.add_argument("--real", default="", help="comma-separated OBJ files of real models (noise added)")
    ap.add_argument("--cancel-probe", type=int, default=0, help="faces of the cancel-gap run (0: none)")
    ap.add_argument("--probe-max-iterations", type=int, default=30,
                    help="Gauss-Newton steps per solve of the cancel-gap run")
    args = ap.parse_args(argv)
    work = Path(args.workdir)
    work.mkdir(parents=True, exist_ok=True)
    cases = []
    for kind in (k.strip() for k in args.kinds.split(",") if k.strip()):
        for size in (int(s) for s in args.sizes.split(",") if s.strip()):
            path = work / f"{kind.replace(' ', '-')}-{size}-s{args.sigma:g}.obj"
            if not path.exists():
                mesh, _ = make(kind, size, args.sigma)
                _write_obj(mesh, path)
            cases.append((path, SURFACES[kind]))
    for real in (r.strip() for r in args.real.split(",") if r.strip()):
        from congviz.core.io import load_mesh

        path = work / f"{Path(real).stem}-s{args.sigma:g}.obj"
        clean = work / f"{Path(real).stem}-clean.obj"
        if not path.exists() or not clean.exists():
            mesh, _ = load_mesh(real)
            _write_obj(noisy(mesh, args.sigma), path)
            _write_obj(mesh, clean)
        reference = work / f"{Path(real).stem}-clean-default.csv"
        if not reference.exists():
            run_analyze(clean, False, reference, args.pythonpath)
        cases.append((path, reference))
    print("| mesh | faces | mode | time (s) | CPU (s) | peak (MiB) | iterations | H error (%) | load |")
    print("|---|---|---|---|---|---|---|---|---|", flush=True)
    for path, surf in cases:
        for mode in args.modes.split(","):
            out = work / f"{path.stem}-{mode}.csv"
            r = run_analyze(path, mode == "denoise", out, args.pythonpath)
            s = r["summary"]
            err = f"{h_error(out, surf):.2f}" if isinstance(surf, S.Surface) else f"{h_against(out, surf):.2f}"
            print(f"| {path.stem} | {s['faces']} | {mode} | {r['seconds']:.1f} | {r['cpu']:.1f} | "
                  f"{r['peak_mib']:.0f} | "
                  f"{s['iterations']} | {err} | {os.getloadavg()[0]:.1f} |", flush=True)
    if args.cancel_probe:
        cancel_probe(work, args.cancel_probe, args.sigma, args.probe_max_iterations)
    return 0


def cancel_probe(work: Path, size: int, sigma: float, max_iterations: int = 30) -> dict:
    """The longest stretch between cancel checks of a cancellable ``--denoise`` on the noisy torus."""
    from bench import _CancelProbe

    from congviz.core.analysis import analyze
    from congviz.core.io import load_mesh
    from congviz.core.settings import denoise_settings

    path = work / f"torus-{size}-s{sigma:g}.obj"
    if not path.exists():
        mesh, _ = make("torus", size, sigma)
        _write_obj(mesh, path)
    mesh, _ = load_mesh(path)
    probe = _CancelProbe()
    t0, c0 = time.perf_counter(), time.thread_time()
    res = analyze(mesh, denoise_settings(), cancel=probe, max_iterations=max_iterations)
    t1, c1 = time.perf_counter(), time.thread_time()
    g = probe.gaps(t0, t1, c0, c1)
    print(f"cancel checks of --denoise at {mesh.n_faces} faces ({res.iterations} steps, {t1 - t0:.0f} s): "
          f"{g['polls']} checks, longest stretch {1e3 * g['longest_cpu']:.0f} ms CPU "
          f"({1e3 * g['longest_wall']:.0f} ms wall) between {g['longest_between']}; longest wall stretch "
          f"{1e3 * g['longest_wall_any']:.0f} ms; load {os.getloadavg()[0]:.1f}", flush=True)
    g["latency"] = cancel_latency(mesh, max_iterations)
    return g


def cancel_latency(mesh, max_iterations: int = 30, after_steps: int = 1) -> float:
    """Seconds from a cancel (an Event set right after the ``after_steps``-th Gauss-Newton step is
    reported, as the app's Cancel button would) to ``analyze`` raising ``Cancelled``."""
    import threading

    from congviz.core.analysis import analyze
    from congviz.core.linalg import Cancelled
    from congviz.core.settings import denoise_settings

    stop, steps, done = threading.Event(), [], {}

    def progress(p):
        steps.append(p)

    def work():
        try:
            analyze(mesh, denoise_settings(), progress=progress, cancel=stop, max_iterations=max_iterations)
            done["result"] = "finished"
        except Cancelled:
            done["result"] = "cancelled"
        done["t"] = time.perf_counter()

    th = threading.Thread(target=work)
    th.start()
    while len(steps) < after_steps and th.is_alive():
        time.sleep(0.005)
    t_cancel = time.perf_counter()
    stop.set()
    th.join()
    latency = done["t"] - t_cancel
    print(f"cancel of --denoise at {mesh.n_faces} faces after step {len(steps)}: {done['result']} "
          f"{1e3 * latency:.0f} ms after the cancel; load {os.getloadavg()[0]:.1f}", flush=True)
    return latency


if __name__ == "__main__":
    raise SystemExit(main())
