"""The default run's solve on noisy meshes under other stopping thresholds (docs/noise-rule.md,
"The solve under noise": measured, not adopted).

    python benchmarks/noisy_solve.py FILE... [--tolerances 1e-4,1e-3] [--no-tight] [--markdown]
    python benchmarks/noisy_solve.py --analytic [--tolerances 1e-4,1e-3] [--markdown]

The noisy treatment (μ < 1 from the noise rule) stops its Gauss-Newton iteration where the projected
gradient has fallen to ``gradient_tolerance`` (1e-4, :func:`congviz.core.optimize.optimize_normals`)
of the first step's; its forcing floor is a tenth of that. Here that threshold is replaced by each of
``--tolerances`` (only in the solves the noisy treatment runs: the ones with a forcing).

Each FILE is analysed in this process with the default settings once per threshold and, unless
``--no-tight``, once solved tightly (projected gradient to 1e-9, CG to 1e-8 without forcing, at most
300 steps: the minimiser). Per run: the Gauss-Newton steps, the CG iterations, the optimisation's CPU
seconds, the relative RMS difference of face H from the tight run ("vs tight", percent) and the
accuracy: for ``NAME-noise0.1.obj`` of a model in ``assets/`` the relative RMS difference of face H
from the clean model's default H ("vs clean", as ``benchmarks/noise_rule.py --heavy``), for a mesh
with a ``NAME.truth.json`` sidecar (``benchmarks/make_corpus.py``) the H and K errors against the
exact surface (percent, as ``benchmarks/corpus.py``).

``--analytic``: instead, the default rows of ``benchmarks/accuracy.py`` (its five surfaces, vertex
noise 0.1 and 0.3 mean edge lengths, its seeds): H / K error (percent) per threshold.
"""

from __future__ import annotations

import argparse
import json
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

import congviz.core.analysis as analysis
from congviz.core.analysis import analyze
from congviz.core.surfaces import Surface, relative_rms_error

ASSETS = Path(__file__).resolve().parents[1] / "assets"
TIGHT = dict(gradient_tolerance=1e-9, solver_rtol=1e-8, forcing=None, max_iterations=300)


def _clean_model(path: Path) -> Path | None:
    stem = path.stem.split("-noise")[0]
    for p in [ASSETS / f"{stem}.obj", ASSETS / "real" / f"{stem}.obj", ASSETS / "corpus" / f"{stem}.obj"]:
        if p.is_file():
            return p
    return None


def _truth(path: Path) -> Surface | None:
    side = path.with_name(path.stem + ".truth.json")
    if not side.is_file():
        return None
    d = json.loads(side.read_text())["surface"]
    return Surface(d["name"], d["kind"], tuple(d["params"]))


@contextmanager
def threshold(tolerance: float | None):
    """``analyze`` with the noisy solve stopped at ``tolerance`` (None: solved tightly, whatever μ)."""
    inner = analysis.optimize_normals
    seen: dict = {}

    def recording(*args, **kwargs):
        if tolerance is None:
            kwargs.update(TIGHT)
        elif kwargs.get("forcing") is not None:  # the noisy treatment's solve
            kwargs["gradient_tolerance"] = tolerance
        t = time.process_time()
        rep = inner(*args, **kwargs)
        seen["cpu"], seen["report"] = time.process_time() - t, rep
        return rep

    analysis.optimize_normals = recording
    try:
        yield seen
    finally:
        analysis.optimize_normals = inner


def _run(path: Path, tolerance: float | None):
    """``(result, optimiser report, optimiser CPU seconds)``; ``tolerance`` None: the tight solve."""
    with threshold(tolerance) as seen:
        r = analyze(str(path))
    return r, seen["report"], seen["cpu"]


def analytic(tols, markdown: bool) -> None:
    """The ``--analytic`` table."""
    import accuracy as A  # benchmarks/accuracy.py (this folder is on the path of a script)

    head = ["surface"] + [f"H / K % (σ {s:g}, threshold {t:g})" for s in (0.1, 0.3) for t in tols]
    rows = []
    for name, make, surf in A.SURFACES:
        base = make()
        cells = [name]
        for sigma in (0.1, 0.3):
            mesh = A._noisy(base, sigma, A.NOISE_SEEDS.get(name, 0), name)
            for t in tols:
                with threshold(t):
                    r = analyze(mesh)
                cells.append("{:.3g} / {:.3g}".format(*A._errors((r.H, r.K), mesh, surf)))
        rows.append(cells)
        if not markdown:
            print("  ".join(cells), flush=True)
    A.print_table(head, rows, markdown)


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    ok = np.isfinite(a) & np.isfinite(b)
    return float(np.sqrt(np.mean((a[ok] - b[ok]) ** 2)) / np.sqrt(np.mean(b[ok] ** 2)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--analytic", action="store_true", help="the default rows of benchmarks/accuracy.py instead")
    ap.add_argument("--tolerances", default="1e-4,1e-3", help="gradient thresholds of the noisy solve")
    ap.add_argument("--no-tight", action="store_true", help="skip the tight reference (no 'vs tight')")
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    tols = [float(x) for x in args.tolerances.split(",")]
    if args.analytic:
        analytic(tols, args.markdown)
        return 0
    header = ["mesh", "faces", "μ", "threshold", "steps", "converged", "CG iterations", "optimisation CPU s",
              "vs tight %", "vs clean / H, K % vs truth"]
    rows = []
    for path in args.files:
        clean = _clean_model(path)
        Hc = analyze(str(clean)).H if clean is not None else None
        surf = _truth(path)
        tight = None if args.no_tight else _run(path, None)[0]
        for tol in tols:
            r, rep, cpu = _run(path, tol)
            if Hc is not None and Hc.shape == r.H.shape:
                acc = f"{_rel(r.H, Hc):.4f}"
            elif surf is not None:
                V, F = np.asarray(r.mesh.vertices), np.asarray(r.mesh.faces)
                Ht, Kt = surf.curvature(surf.project(V[F].mean(axis=1)))
                acc = f"{100 * relative_rms_error(r.H, Ht):.3f} / {100 * relative_rms_error(r.K, Kt):.3f}"
            else:
                acc = "-"
            vs_tight = f"{100 * _rel(r.H, tight.H):.2f}" if tight is not None else "-"
            rows.append([path.stem, str(len(r.mesh.faces)), f"{r.regularization:.3g}", f"{tol:g}", str(rep.iterations),
                         "yes" if rep.converged else "no", str(rep.cg_iterations), f"{cpu:.3f}", vs_tight, acc])
            if not args.markdown:
                print("  ".join(rows[-1]), flush=True)
    if args.markdown:
        print("| " + " | ".join(header) + " |")
        print("|" + "---|" * len(header))
        for row in rows:
            print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
