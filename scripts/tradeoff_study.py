"""The trade-off of the default run: normality against accuracy (issue 12, docs/accuracy.md).

    python scripts/tradeoff_study.py [--markdown] [--real DIR]
    python scripts/tradeoff_study.py --exact [--markdown]


For analytic meshes (regular and irregular, clean, and one noisy) and the real models in ``--real``
(default ``assets/real`` plus the bunny): each run's normality residual ``c`` before → after, the
mean β (angle between the congruence line at the barycenter and the face normal) before → after,
the mean turn of the normals, and the accuracy (relative RMS error of H and K over faces, % of
max |true|; on the real models the Spearman rank correlation of H with the jet fit's).
Runs: the old default (area normals, μ = 1e-3, per-face Eq. 13), jet-fit normals with μ = 1e-3,
1, 100 per face, ``--exact-normality`` and the new default (jet normals, μ rule, Steiner patch).

``--exact``: what ``--exact-normality`` reaches per mesh and normality version: the relative residual per
face (:func:`congviz.core.normality.relative_residuals`, max / median, and the fraction of faces at most
``NORMAL_TOL``) of the proximity solution (μ = 1e-4, the switch before session 5) and of the switch
(that solution projected onto r = 0 by minimum-norm Gauss-Newton, moving the vertices where the normals
alone cannot), the mean / max normal turn, the vertex shift (mean edge lengths), H / K errors and the
time of both runs, alternated in the same conditions.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from congviz.core import surfaces as S  # noqa: E402
from congviz.core.analysis import analyze  # noqa: E402
from congviz.core.estimators import estimate_face_curvatures  # noqa: E402
from congviz.core.io import load_mesh  # noqa: E402
from congviz.core.mesh import TriMesh  # noqa: E402


def _noisy(m: TriMesh, sigma: float) -> TriMesh:
    # seed 1, not 0: the irregular meshes draw their points with seed 0, and seed-0 noise on the irregular
    # ellipsoid is each point's own Gaussian vector, radial and outward (docs/accuracy.md)
    rng = np.random.default_rng(1)
    return TriMesh(m.vertices + sigma * m.mean_edge_length * rng.standard_normal(m.vertices.shape), m.faces,
                   name=m.name)


ANALYTIC = [
    ("sphere (5k)", lambda: S.icosphere_mesh(4), S.sphere()),
    ("ellipsoid (5k)", lambda: S.ellipsoid_mesh(4), S.ellipsoid()),
    ("torus (12k)", lambda: S.torus_mesh(110, 55), S.torus()),
    ("irregular ellipsoid (5k)", lambda: S.irregular_ellipsoid_mesh(2500), S.ellipsoid()),
    ("irregular torus (6k)", lambda: S.irregular_torus_mesh(3000), S.torus()),
    ("irregular ellipsoid, noise 0.1", lambda: _noisy(S.irregular_ellipsoid_mesh(2500), 0.1), S.ellipsoid()),
]
RUNS = [
    ("old default (area, μ 1e-3, face)", dict(normals="area", regularization=1e-3, patch="face")),
    ("jet normals, μ 1e-3, face", dict(regularization=1e-3, patch="face")),
    ("jet normals, μ 1, face", dict(regularization=1.0, patch="face")),
    ("jet normals, μ 100, face", dict(regularization=100.0, patch="face")),
    ("--exact-normality", dict(exact_normality=True)),
    ("default", dict()),
]


def _row(mesh_name, run_name, r, accuracy, dt):
    s = r.summary()
    return {"mesh": mesh_name, "run": run_name, "mu": s["regularization"], "patch": s["patch"],
            "c0": s["residual_c_initial"], "c": s["residual_c"], "b0": s["beta_mean_initial"], "b": s["beta_mean"],
            "turn": s["normal_turn_mean"], "acc": accuracy, "iterations": r.iterations, "seconds": dt}


def study(real_paths):
    rows = []
    for name, make, surf in ANALYTIC:
        m = make()
        Ht, Kt = surf.curvature(surf.project(m.face_barycenters))
        for run, kw in RUNS:
            t = time.perf_counter()
            r = analyze(m, **kw)
            dt = time.perf_counter() - t
            acc = f"{100 * S.relative_rms_error(r.H, Ht):.3g} / {100 * S.relative_rms_error(r.K, Kt):.3g}"
            rows.append(_row(name, run, r, acc, dt))
            print(f"# {name}: {run}", file=sys.stderr, flush=True)
    from scipy.stats import spearmanr

    for p in real_paths:
        m, _ = load_mesh(p)
        j = estimate_face_curvatures(m, "jet")
        for run, kw in RUNS:
            t = time.perf_counter()
            r = analyze(m, **kw)
            dt = time.perf_counter() - t
            ok = np.isfinite(r.H) & np.isfinite(j.H)
            rows.append(_row(f"{p.stem} ({m.n_faces // 1000}k)", run, r, f"ρ {spearmanr(r.H[ok], j.H[ok])[0]:.2f}", dt))
            print(f"# {p.stem}: {run}", file=sys.stderr, flush=True)
    return rows


EXACT_MESHES = [
    ("torus 48×24", lambda: S.torus_mesh(48, 24), S.torus(), (1, 2, 3)),
    ("icosphere (5k)", lambda: S.icosphere_mesh(4), S.sphere(), (1, 2, 3)),
    ("irregular ellipsoid (5k)", lambda: S.irregular_ellipsoid_mesh(2500), S.ellipsoid(), (1, 2, 3)),
    ("irregular torus (6k)", lambda: S.irregular_torus_mesh(3000), S.torus(), (2,)),
    ("saddle grid 24×24 (open)", lambda: S.saddle_mesh(24), S.saddle(), (1, 2, 3)),
    ("bunny (56k)", lambda: load_mesh(ROOT / "assets" / "bunny.obj")[0], None, (2,)),
    ("spot (5k)", lambda: load_mesh(ROOT / "assets" / "real" / "spot.obj")[0], None, (2,)),
]


def exact_study():
    rows = []
    for name, make, surf, versions in EXACT_MESHES:
        m = make()
        for v in versions:
            out = {"mesh": name, "version": v}
            for tag, kw in (("before", dict(regularization=1e-4, patch="face")), ("after", dict(exact_normality=True))):
                t = time.perf_counter()
                r = analyze(m, normality=v, **kw)
                dt = time.perf_counter() - t
                s = r.summary()
                acc = "–"
                if surf is not None:
                    Ht, Kt = surf.curvature(surf.project(r.mesh.face_barycenters))
                    acc = f"{100 * S.relative_rms_error(r.H, Ht):.3g} / {100 * S.relative_rms_error(r.K, Kt):.3g}"
                d = s["displacement"]
                out[tag] = dict(rmax=s["relative_residual_max"], rmed=s["relative_residual_median"],
                                frac=s["faces_normal"], turn=s["normal_turn_mean"], turn_max=s["normal_turn_max"],
                                shift=d["max_edge"] if d else 0.0, shift_mean=d["rms_edge"] if d else 0.0,
                                acc=acc, seconds=dt, moved=r.vertices_initial is not None)
            rows.append(out)
            print(f"# {name} v{v}", file=sys.stderr, flush=True)
    return rows


def print_exact(rows, markdown):
    if markdown:
        print("| mesh | version | before: rel. residual max / median, faces ≤ 1e-6 | after: max / median, faces ≤ 1e-6 "
              "| vertices moved (max / rms, edge lengths) | mean / max turn before → after (°) | H / K error % "
              "before → after | time before → after (s) |")
        print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        b, a = r["before"], r["after"]
        moved = f"{a['shift']:.3g} / {a['shift_mean']:.2g}" if a["moved"] else "no"
        cells = [r["mesh"], str(r["version"]), f"{b['rmax']:.1e} / {b['rmed']:.1e}, {100 * b['frac']:.0f} %",
                 f"{a['rmax']:.1e} / {a['rmed']:.1e}, {100 * a['frac']:.0f} %", moved,
                 f"{b['turn']:.2f} / {b['turn_max']:.1f} → {a['turn']:.2f} / {a['turn_max']:.1f}",
                 f"{b['acc']} → {a['acc']}", f"{b['seconds']:.2f} → {a['seconds']:.2f}"]
        print("| " + " | ".join(cells) + " |" if markdown else "  ".join(cells))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--real", default=str(ROOT / "assets" / "real"), help="folder of real models (OBJ); '' for none")
    ap.add_argument("--exact", action="store_true", help="the --exact-normality table (before/after, per version)")
    args = ap.parse_args(argv)
    if args.exact:
        import os

        print(f"# load average {os.getloadavg()[0]:.1f}", file=sys.stderr)
        print_exact(exact_study(), args.markdown)
        print(f"# load average {os.getloadavg()[0]:.1f}", file=sys.stderr)
        return 0
    real = []
    if args.real:
        real = [ROOT / "assets" / "bunny.obj"] + sorted(Path(args.real).glob("*.obj"))
    rows = study(real)

    def g(x, f):
        return "–" if x is None else format(x, f)

    if args.markdown:
        print("| mesh | run | μ | patch | c initial → final | mean β initial → final (°) | mean turn (°) "
              "| H / K error % (real: ρ of H with jet) | iterations | time (s) |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['mesh']} | {r['run']} | {g(r['mu'], 'g')} | {r['patch']} | {g(r['c0'], '.2e')} → "
                  f"{g(r['c'], '.2e')} | {g(r['b0'], '.3f')} → {g(r['b'], '.3f')} | {g(r['turn'], '.3f')} | "
                  f"{r['acc']} | {r['iterations']} | {r['seconds']:.2f} |")
    else:
        for r in rows:
            print(f"{r['mesh']:32s} {r['run']:34s} mu={g(r['mu'], 'g'):>7s} {r['patch']:5s} "
                  f"c {g(r['c0'], '.2e')}->{g(r['c'], '.2e')} beta {g(r['b0'], '.3f')}->{g(r['b'], '.3f')} "
                  f"turn {g(r['turn'], '.3f')} {r['acc']} ({r['iterations']} it, {r['seconds']:.2f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
