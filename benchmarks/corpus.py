"""Run the default ``congviz analyze`` on every mesh of a corpus: one row per mesh and a summary.

    python benchmarks/corpus.py DIR_OR_FILE... [--markdown | --json] [--repeat N] [--timeout S]
                                [--single-run] [--no-libigl]

Every ``.obj``/``.ply``/``.off``/``.stl`` file of the folders (not their sub-folders) and every file
named is one row. Each row comes from whole processes, as a user would run them:

- ``congviz analyze MESH --json`` with the default settings, timed as a whole process (start-up,
  imports, load, analysis); its JSON summary gives the faces, the iterations and convergence, and
  the noise decision: every summary field whose name has ``noise``, ``noisy`` or ``treatment`` in it,
  the patch, the regularisation μ and whether the boundary normals were free, whatever the rule's fields;
- the same with ``--out default.npz`` (untimed unless ``--single-run``: compressing the arrays costs
  up to a second on 50k faces) for the arrays: normal turn (degrees, initial to optimised normal,
  per vertex) mean / max and how many exceed 90°, the faces of non-zero area without finite H, K,
  k1 or k2, and the connected components;
- ``congviz analyze MESH --method jet --out jet.npz``: the jet fit's face H on the same mesh, for
  ρ, the Spearman rank correlation of the default's face H with it;
- libigl in a separate process on the same file: ``igl.read_triangle_mesh`` + ``igl.principal_curvature``
  timed inside the process (the anchor of the speed targets), and ``ratio`` = whole congviz process /
  that time; ``process ratio`` = whole congviz process / whole libigl process (both with their
  interpreter start and imports: the time a user waits for either tool on a fresh command line);
  ``in-process ratio`` = congviz's own ``analyze`` time (load included) / libigl's load + curvature
  (neither with its start-up); ``cpu_ratio`` (``--json``) the first with CPU time (user + system; it
  moves less on a busy machine, and counts the CPU of all the threads). ``--repeat N`` runs the timed
  congviz process and the libigl process alternately N times and reports the medians (the ratios: the
  medians of the N ratios).

A mesh with an analytic truth has a sidecar ``NAME.truth.json`` (``{"surface": {"name", "kind",
"params"}}``, written by ``benchmarks/make_corpus.py``): its rows add the relative RMS error (%) of
face H and K (:func:`congviz.core.surfaces.relative_rms_error` at face barycenters projected onto the
surface) of the default, the jet fit and libigl (vertex values averaged to faces, H sign aligned), and
the rank correlation of the default's and the jet fit's H with the true H (none where H is constant:
on a sphere ρ with the jet fit only ranks round-off, and is no measure there).

A mesh that fails (exit status, timeout, unreadable arrays) is a row with its error; the run goes on.
The summary counts the meshes with normals turned more than 90°, the runs that did not converge, the
meshes with non-finite faces, ρ's minimum and mean and the worst ratio. The 1-minute load average is
printed before and after (the timings of a shared machine move with it).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

MESH_SUFFIXES = (".obj", ".ply", ".off", ".stl")
#: Below this many faces the process start-up dominates the ratio to libigl: the summary's worst ratio
#: is also given over the meshes at least this large (the speed target's range).
LARGE_FACES = 10_000

#: The libigl anchor: load + principal curvature, timed inside its own process (not its start-up).
_IGL_SNIPPET = r"""
import json, sys, time
import numpy as np
import igl
path, out = sys.argv[1], sys.argv[2]
t0, c0 = time.perf_counter(), time.process_time()
v, f = igl.read_triangle_mesh(path)
_, _, k1, k2, *_ = igl.principal_curvature(v, f)
t1, c1 = time.perf_counter(), time.process_time()
if out:
    np.savez(out, vertices=v, faces=f, k1=k1, k2=k2)
print(json.dumps({"seconds": t1 - t0, "cpu_seconds": c1 - c0, "faces": int(len(f))}))
"""


def _congviz_command() -> list[str]:
    script = Path(sys.executable).with_name("congviz")
    return [str(script)] if script.exists() else [sys.executable, "-m", "congviz"]


def mesh_files(args: list[str]) -> list[Path]:
    """The mesh files of the folders (sorted by name) and the files named, in the order given."""
    out: list[Path] = []
    for a in args:
        p = Path(a)
        if p.is_dir():
            out += sorted(q for q in p.iterdir() if q.is_file() and q.suffix.lower() in MESH_SUFFIXES)
        else:
            out.append(p)
    return out


class _Failed(Exception):
    """One run of a row failed: the row keeps this message."""


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _run(cmd: list[str], timeout: float, cpu: list | None = None) -> tuple[float, str]:
    """Run a command; return (wall seconds, stdout); a non-zero exit or a timeout raises :class:`_Failed`.

    ``cpu``: a list that gets the CPU seconds (user + system) of the finished process appended.
    """
    c0 = _children_cpu()
    t0 = time.perf_counter()
    try:
        p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as e:
        raise _Failed(f"timeout after {timeout:g} s: {' '.join(cmd[-4:])}") from e
    wall = time.perf_counter() - t0
    if cpu is not None:
        cpu.append(_children_cpu() - c0)
    if p.returncode != 0:
        last = (p.stderr.strip().splitlines() or ["(no message)"])[-1]
        raise _Failed(f"exit {p.returncode}: {last}")
    return wall, p.stdout


def _json_line(stdout: str) -> dict:
    for line in reversed(stdout.strip().splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise _Failed("no JSON object on stdout")


def noise_fields(summary: dict) -> dict:
    """The noise decision and its treatment, read generically from the summary's field names."""
    keep = ("patch", "regularization", "regularization_rule", "free_boundary")
    return {k: v for k, v in summary.items()
            if "noise" in k or "noisy" in k or "treatment" in k or k in keep}


def components(faces: np.ndarray, n_vertices: int) -> int:
    """Connected components of a face array (vertices joined by faces; unused vertices not counted)."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    if len(faces) == 0:
        return 0
    i = faces.reshape(-1)
    j = np.roll(faces, 1, axis=1).reshape(-1)
    A = sp.coo_matrix((np.ones(len(i)), (i, j)), shape=(n_vertices, n_vertices))
    _, labels = connected_components(A, directed=False)
    return int(len(np.unique(labels[np.unique(faces)])))


def _face_areas(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    c = V[F]
    return 0.5 * np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)


def _turn(n0: np.ndarray, n1: np.ndarray) -> np.ndarray:
    """Angle (degrees) between two normal fields, per vertex."""
    d = np.einsum("ij,ij->i", n0, n1) / np.maximum(np.linalg.norm(n0, axis=1) * np.linalg.norm(n1, axis=1), 1e-300)
    return np.degrees(np.arccos(np.clip(d, -1.0, 1.0)))


def spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    from scipy.stats import spearmanr

    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3:
        return None
    r = spearmanr(a[ok], b[ok]).statistic
    return None if not np.isfinite(r) else float(r)


def _truth_of(path: Path):
    side = path.with_name(path.stem + ".truth.json")
    if not side.is_file():
        return None
    from congviz.core.surfaces import Surface

    d = json.loads(side.read_text())["surface"]
    return Surface(d["name"], d["kind"], tuple(d["params"]))


def _errors(surf, V, F, H, K) -> dict:
    from congviz.core.surfaces import relative_rms_error

    Ht, Kt = surf.curvature(surf.project(V[F].mean(axis=1)))
    ok = np.isfinite(H) & np.isfinite(K)
    rho = spearman(H, Ht) if np.ptp(Ht) > 1e-9 * np.max(np.abs(Ht)) else None  # no ranks on a sphere
    if not ok.all():  # a non-finite face is an infinite error: say so rather than drop it
        return {"H": float("inf"), "K": float("inf"), "rho": rho}
    return {"H": 100 * relative_rms_error(H, Ht), "K": 100 * relative_rms_error(K, Kt), "rho": rho}


def measure(path: Path, *, repeat: int = 1, timeout: float = 900.0, single_run: bool = False,
            libigl: bool = True) -> dict:
    """One row of the table (see the module docstring); failures become ``row["error"]``."""
    row: dict = {"mesh": path.name, "path": str(path)}
    cz = _congviz_command()
    tmp = Path(tempfile.mkdtemp(prefix="corpus-"))
    try:
        arrays_npz, jet_npz, igl_npz = tmp / "default.npz", tmp / "jet.npz", tmp / "igl.npz"
        default_cmd = cz + ["analyze", str(path), "--json", "--quiet"]
        igl_cmd = [sys.executable, "-c", _IGL_SNIPPET, str(path), ""]
        times, cpus, igl_times, ratios, cpu_ratios, proc_ratios, inproc_ratios = [], [], [], [], [], [], []
        summary = None
        for _ in range(max(1, repeat)):
            wall, out = _run(default_cmd + (["--out", str(arrays_npz)] if single_run else []), timeout, cpus)
            summary = _json_line(out)
            times.append(wall)
            if libigl:
                try:
                    iwall, iout = _run(igl_cmd, timeout)
                    anchor = _json_line(iout)
                    igl_times.append(anchor["seconds"])
                    ratios.append(wall / max(anchor["seconds"], 1e-9))
                    proc_ratios.append(wall / max(iwall, 1e-9))  # both whole processes (start-up, imports)
                    inproc_ratios.append(summary["seconds"] / max(anchor["seconds"], 1e-9))  # neither
                    cpu_ratios.append(cpus[-1] / max(anchor["cpu_seconds"], 1e-9))
                except (_Failed, KeyError) as e:
                    row["libigl_error"] = str(e)
                    libigl = False
        row["seconds"] = statistics.median(times)
        row["seconds_all"] = times
        row["cpu_seconds"] = statistics.median(cpus)
        row["analysis_seconds"] = summary.get("seconds")
        if igl_times:
            row["libigl_seconds"] = statistics.median(igl_times)
            row["ratio"] = statistics.median(ratios)
            row["cpu_ratio"] = statistics.median(cpu_ratios)
            row["process_ratio"] = statistics.median(proc_ratios)
            row["in_process_ratio"] = statistics.median(inproc_ratios)
        row["faces"] = summary.get("faces")
        row["vertices"] = summary.get("vertices")
        row["noise"] = noise_fields(summary)
        row["converged"] = summary.get("converged")
        row["iterations"] = summary.get("iterations")
        row["flipped_normals_json"] = summary.get("flipped_normals")
        row["warnings"] = summary.get("warnings", [])
        if not single_run:
            _run(default_cmd + ["--out", str(arrays_npz)], timeout)
        with np.load(arrays_npz) as z:
            V, F = z["vertices"], z["faces"]
            H, K, k1, k2 = z["H"], z["K"], z["k1"], z["k2"]
            turn = z["normal_turn"] if "normal_turn" in z else _turn(z["normals_initial"], z["normals"])
        row["components"] = components(F, len(V))
        t = turn[np.isfinite(turn)]
        row["turn_mean"] = float(t.mean()) if t.size else None
        row["turn_max"] = float(t.max()) if t.size else None
        row["turned_over_90"] = int((turn > 90.0).sum())
        row["turn_nonfinite"] = int((~np.isfinite(turn)).sum())
        bad = ~(np.isfinite(H) & np.isfinite(K) & np.isfinite(k1) & np.isfinite(k2))
        row["nonfinite_faces"] = int((bad & (_face_areas(V, F) > 0)).sum())
        try:
            _run(cz + ["analyze", str(path), "--method", "jet", "--json", "--quiet", "--out", str(jet_npz)], timeout)
            with np.load(jet_npz) as z:
                jet = z["H"], z["K"], z["vertices"], z["faces"]
            row["rho_jet"] = spearman(H, jet[0]) if jet[0].shape == H.shape else None
        except _Failed as e:
            row["jet_error"], row["rho_jet"], jet = str(e), None, None
        surf = _truth_of(path)
        if surf is not None:
            row["truth"] = surf.name
            row["error_default"] = _errors(surf, V, F, H, K)
            if jet is not None:
                row["error_jet"] = _errors(surf, jet[2], jet[3], jet[0], jet[1])
            if libigl:
                try:
                    _run([sys.executable, "-c", _IGL_SNIPPET, str(path), str(igl_npz)], timeout)
                    with np.load(igl_npz) as z:
                        Vi, Fi, ik1, ik2 = z["vertices"], z["faces"].astype(np.int64), z["k1"], z["k2"]
                    Hi = (-0.5 * (ik1 + ik2))[Fi].mean(axis=1)  # libigl reports H > 0 on an outward sphere
                    Ki = (ik1 * ik2)[Fi].mean(axis=1)
                    row["error_libigl"] = _errors(surf, Vi, Fi, Hi, Ki)
                except (_Failed, KeyError, ValueError) as e:
                    row["libigl_error"] = str(e)
    except _Failed as e:
        row["error"] = str(e)
    except Exception as e:  # any other failure of one mesh is that row's error, not the run's end
        row["error"] = f"{type(e).__name__}: {e}"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return row


def summarize(rows: list[dict]) -> dict:
    ok = [r for r in rows if "error" not in r]
    rhos = [r["rho_jet"] for r in ok if r.get("rho_jet") is not None]
    ratios = [(r["ratio"], r["mesh"]) for r in ok if r.get("ratio") is not None]
    flagged = [r["mesh"] for r in ok if r["noise"].get("noisy")]
    large = [(r["ratio"], r["mesh"]) for r in ok
             if r.get("ratio") is not None and (r.get("faces") or 0) >= LARGE_FACES]
    return {
        "meshes": len(rows),
        "failed": [r["mesh"] for r in rows if "error" in r],
        "with_normals_turned_over_90": [r["mesh"] for r in ok if r["turned_over_90"] > 0],
        "normals_turned_over_90_total": sum(r["turned_over_90"] for r in ok),
        "not_converged": [r["mesh"] for r in ok if not r.get("converged")],
        "with_nonfinite_faces": [r["mesh"] for r in ok if r["nonfinite_faces"] > 0],
        "flagged_noisy": flagged,
        "rho_min": min(rhos) if rhos else None,
        "rho_mean": statistics.mean(rhos) if rhos else None,
        "ratio_worst": max(ratios)[0] if ratios else None,
        "ratio_worst_mesh": max(ratios)[1] if ratios else None,
        "ratio_median": statistics.median(x for x, _ in ratios) if ratios else None,
        "ratio_worst_large": max(large)[0] if large else None,
        "ratio_worst_large_mesh": max(large)[1] if large else None,
        "process_ratio_worst_large": max((r["process_ratio"] for r in ok if r.get("process_ratio") is not None
                                          and (r.get("faces") or 0) >= LARGE_FACES), default=None),
        "in_process_ratio_worst_large": max((r["in_process_ratio"] for r in ok if r.get("in_process_ratio")
                                             is not None and (r.get("faces") or 0) >= LARGE_FACES), default=None),
    }


# -------------------------------------------------------------------------------- output
def _g(x, fmt=".3g"):
    return "-" if x is None else format(x, fmt)


#: Short names of the decision's fields in the tables (the JSON keeps the summary's names).
_SHORT = {"regularization": "μ", "regularization_rule": "rule", "free_boundary": "free boundary"}


def _noise_text(n: dict) -> str:
    """The decision in a few words: the white-noise level and what the rule made of it (``--json`` has
    every field)."""
    if "noise_white_level" not in n:  # a summary without the noise rule's fields: all of them
        return " ".join(f"{_SHORT.get(k, k.removeprefix('noise_'))}={format(v, '.3g') if isinstance(v, float) else v}"
                        for k, v in n.items())
    parts = [f"σ_w {_g(n.get('noise_white_level'), '.2g')}", f"μ {_g(n.get('regularization'), '.3g')}",
             str(n.get("patch"))]
    if n.get("noisy"):
        parts.append("noisy")
    return ", ".join(parts)


def _rho_truth(r: dict) -> str:
    return " / ".join(_g((r.get(k) or {}).get("rho"), ".3f") for k in ("error_default", "error_jet"))


def _err_text(r: dict, key: str) -> str:
    e = r.get(key)
    return "-" if e is None else f"{e['H']:.3g} / {e['K']:.3g}"


COLUMNS = ["mesh", "faces", "comp", "noise decision", "turn mean/max °", ">90°", "conv/it", "ρ(H, jet)",
           "non-finite", "time s", "libigl s", "ratio", "process ratio", "in-process ratio"]
TRUTH_COLUMNS = ["mesh", "truth", "H / K % default", "H / K % jet", "H / K % libigl", "ρ(H, true H) default / jet"]


def _cells(r: dict) -> list[str]:
    if "error" in r:
        return [r["mesh"], _g(r.get("faces"), "d"), "-", f"**failed**: {r['error']}"] + ["-"] * (len(COLUMNS) - 4)
    return [r["mesh"], str(r["faces"]), str(r["components"]), _noise_text(r["noise"]),
            f"{_g(r['turn_mean'], '.2f')} / {_g(r['turn_max'], '.1f')}", str(r["turned_over_90"]),
            f"{'yes' if r['converged'] else 'NO'} / {r['iterations']}", _g(r.get("rho_jet"), ".3f"),
            str(r["nonfinite_faces"]), _g(r["seconds"], ".2f"), _g(r.get("libigl_seconds"), ".2f"),
            _g(r.get("ratio"), ".2f"), _g(r.get("process_ratio"), ".2f"), _g(r.get("in_process_ratio"), ".2f")]


def _summary_lines(s: dict) -> list[str]:
    def names(x):
        return f"{len(x)}" + (f" ({', '.join(x)})" if x else "")

    return [
        f"meshes: {s['meshes']}, failed: {names(s['failed'])}",
        f"flagged noisy: {names(s['flagged_noisy'])}",
        f"meshes with normals turned > 90°: {names(s['with_normals_turned_over_90'])}, "
        f"{s['normals_turned_over_90_total']} normals in all",
        f"not converged: {names(s['not_converged'])}",
        f"with non-finite faces: {names(s['with_nonfinite_faces'])}",
        f"ρ(H, jet H): min {_g(s['rho_min'], '.3f')}, mean {_g(s['rho_mean'], '.3f')}",
        f"ratio to load + libigl: median {_g(s['ratio_median'], '.2f')}, worst {_g(s['ratio_worst'], '.2f')}"
        + (f" ({s['ratio_worst_mesh']})" if s["ratio_worst_mesh"] else "")
        + f"; worst at ≥ {LARGE_FACES // 1000}k faces {_g(s['ratio_worst_large'], '.2f')}"
        + (f" ({s['ratio_worst_large_mesh']})" if s["ratio_worst_large_mesh"] else ""),
        f"at ≥ {LARGE_FACES // 1000}k faces, worst process ratio {_g(s.get('process_ratio_worst_large'), '.2f')}, "
        f"worst in-process ratio {_g(s.get('in_process_ratio_worst_large'), '.2f')}",
    ]


#: ``--brief accuracy`` / ``--brief speed``: the columns of the README's two short tables.
BRIEF = {
    "accuracy": ["mesh", "faces", "noise decision", "turn mean/max °", ">90°", "conv/it", "ρ(H, jet)", "non-finite"],
    "speed": ["mesh", "faces", "time s", "libigl s", "ratio", "process ratio", "in-process ratio"],
}


def brief(rows: list[dict], which: str) -> str:
    """A short Markdown table of the rows: the columns of :data:`BRIEF` ``[which]``, no summary."""
    keep = [COLUMNS.index(c) for c in BRIEF[which]]
    out = ["| " + " | ".join(BRIEF[which]) + " |", "|" + "---|" * len(keep)]
    for r in rows:
        cells = _cells(r)
        out.append("| " + " | ".join(cells[i].replace("|", "\\|") for i in keep) + " |")
    return "\n".join(out)


def markdown(rows: list[dict], s: dict) -> str:
    out = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in _cells(r)) + " |" for r in rows]
    truth = [r for r in rows if r.get("truth")]
    if truth:
        out += ["", "| " + " | ".join(TRUTH_COLUMNS) + " |", "|" + "---|" * len(TRUTH_COLUMNS)]
        out += [f"| {r['mesh']} | {r['truth']} | {_err_text(r, 'error_default')} | {_err_text(r, 'error_jet')} | "
                f"{_err_text(r, 'error_libigl')} | {_rho_truth(r)} |" for r in truth]
    out += [""] + [f"- {line}" for line in _summary_lines(s)]
    return "\n".join(out)


def text(rows: list[dict], s: dict) -> str:
    table = [COLUMNS] + [_cells(r) for r in rows]
    width = [max(len(t[i]) for t in table) for i in range(len(COLUMNS))]
    out = ["  ".join(c.ljust(w) for c, w in zip(t, width, strict=True)) for t in table]
    truth = [r for r in rows if r.get("truth")]
    if truth:
        out += ["", "relative RMS error of face H / K (%):"]
        out += [f"  {r['mesh']:32s} {r['truth']:12s} default {_err_text(r, 'error_default'):18s} "
                f"jet {_err_text(r, 'error_jet'):18s} libigl {_err_text(r, 'error_libigl'):18s} "
                f"ρ(H, true H) default / jet {_rho_truth(r)}" for r in truth]
    return "\n".join(out + [""] + _summary_lines(s))


def run(files: list[Path], args) -> tuple[list[dict], dict]:
    """Measure every file (progress on stderr); the rows and the load average before and after."""
    load_before = os.getloadavg()[0]
    print(f"# {len(files)} meshes, load average {load_before:.2f}", file=sys.stderr, flush=True)
    rows = []
    for k, p in enumerate(files, 1):
        r = measure(p, repeat=args.repeat, timeout=args.timeout, single_run=args.single_run,
                    libigl=not args.no_libigl)
        rows.append(r)
        note = r["error"] if "error" in r else f"{r['seconds']:.2f} s, ratio {_g(r.get('ratio'), '.2f')}"
        print(f"# [{k}/{len(files)}] {p.name}: {note} (load {os.getloadavg()[0]:.2f})", file=sys.stderr, flush=True)
    return rows, {"before": load_before, "after": os.getloadavg()[0]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("paths", nargs="*", metavar="DIR_OR_FILE")
    ap.add_argument("--load", type=Path, metavar="RUN.json",
                    help="print the table of an earlier run's --json output instead of measuring")
    fmt = ap.add_mutually_exclusive_group()
    fmt.add_argument("--markdown", action="store_true", help="a Markdown table (and summary) on stdout")
    fmt.add_argument("--json", action="store_true", help="one JSON object {rows, summary, load} on stdout")
    fmt.add_argument("--brief", choices=sorted(BRIEF), help="a short Markdown table of those columns (the README's)")
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per mesh, congviz and libigl alternating")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per process")
    ap.add_argument("--single-run", action="store_true",
                    help="time the run that writes the arrays (one default process per mesh instead of two)")
    ap.add_argument("--no-libigl", action="store_true")
    args = ap.parse_args(argv)
    if args.load is not None:
        try:
            saved = json.loads(args.load.read_text())
            rows, load = saved["rows"], saved["load_average_1min"]
        except (OSError, ValueError, KeyError) as e:
            print(f"corpus.py: {args.load}: not the --json output of a corpus run ({e})", file=sys.stderr)
            return 2
    else:
        files = mesh_files(args.paths)
        if not files:
            print(f"corpus.py: no mesh files ({', '.join(MESH_SUFFIXES)}) in {' '.join(args.paths) or '(none given)'}",
                  file=sys.stderr)
            return 2
        rows, load = run(files, args)
    s = summarize(rows)
    if args.json:
        print(json.dumps({"rows": rows, "summary": s, "load_average_1min": load}, indent=1))
    elif args.brief:
        print(brief(rows, args.brief))
    elif args.markdown:
        print(markdown(rows, s))
        print(f"- 1-minute load average {load['before']:.2f} before, {load['after']:.2f} after")
    else:
        print(text(rows, s))
        print(f"1-minute load average {load['before']:.2f} before, {load['after']:.2f} after")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
