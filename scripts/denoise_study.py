"""Parameter study: does the moving-vertex optimisation denoise? (issue 5, docs/benchmarks.md protocol)

    python scripts/denoise_study.py [--noise 0,0.1,0.3] [--surfaces sphere,ellipsoid,torus,cylinder]
                                    [--config NAME:KEY=VALUE,...]... [--builtin] [--iterations 30]
                                    [--libigl] [--markdown]
    python scripts/denoise_study.py --real [--noise 0.05,0.1] [--models bunny,spot,...]
    python scripts/denoise_study.py --time 100000 [--noise 0.1]

Every configuration is a set of weights for :func:`congviz.core.moving.optimize_mesh_and_normals`
(``NAME:KEY=VALUE,...``; ``NAME:preset`` or ``NAME:preset,KEY=VALUE`` starts from a preset of
:data:`congviz.core.moving.WEIGHT_PRESETS`, otherwise from the paper's weights). Without
``--config`` (or with ``--builtin``) the built-in list :data:`CONFIGS` is run.

Surfaces (same as scripts/accuracy.py): sphere = icosphere_mesh(4), ellipsoid = ellipsoid_mesh(4),
torus = torus_mesh(70, 70); isotropic Gaussian vertex noise of the given multiples of the mean edge
length (seed 0); normals: area-weighted; version 2, closed meshes, ``max_iterations`` 30 — exactly
what ``analyze(mesh, move_vertices=True)`` does. ``cylinder`` is the noisy cylinder of
tests/core/test_moving.py::test_noisy_cylinder_is_restored (32×16, vertex noise 0.15 h, normal
noise 0.1 rad, seed 3, noisy normals as input, free boundary; errors on the inner faces |z| < 0.6,
H relative to |H| = 1/2, K relative to H² = 1/4); its noise column is fixed.

Printed, one line per (configuration, surface, noise): H and K errors (relative RMS over faces of
|est − true| / max |true|, percent, evaluated at the barycenters of the *moved* mesh projected onto
the surface, as scripts/accuracy.py does), ``c`` (Table 1, unit edge length), the displacement max /
RMS in mean edge lengths, iterations and seconds. ``--libigl`` adds libigl ``principal_curvature``
(averaged to faces, on the noisy mesh) as the reference; ``--markdown`` ends with a summary table.

``--real`` (session 5): the real models (assets/bunny.obj, assets/real/*.obj) with Gaussian vertex
noise of the given multiples of the mean edge length (seed 1); printed per model and noise: the
Spearman rank correlation over faces of the face H of ``analyze --denoise`` (and of the session-4
``--denoise``: no Bregman step, 2-ring patch; and of the default run) with the jet-fit face H of the
*clean* model, and the seconds. ``--time FACES``: ``analyze --denoise`` before/after on a noisy
torus grid of about FACES faces (seconds, iterations, CG iterations).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from congviz.core import moving as M  # noqa: E402
from congviz.core import surfaces as S  # noqa: E402
from congviz.core.curvature import face_curvatures  # noqa: E402
from congviz.core.mesh import TriMesh  # noqa: E402
from congviz.core.noise import add_noise  # noqa: E402
from congviz.core.normals import vertex_normals  # noqa: E402

SURFACES = {
    "sphere": (lambda: S.icosphere_mesh(4), S.sphere()),
    "ellipsoid": (lambda: S.ellipsoid_mesh(4), S.ellipsoid()),
    "torus": (lambda: S.torus_mesh(70, 70), S.torus()),
}

#: Built-in configurations (weights at unit mean edge length; unspecified = the paper's).
CONFIGS: dict[str, str] = {
    "paper": "",
    "denoise": "denoise",  # the preset
    "mf1-nf0.1": "mesh_fairing=1,normal_fairing=0.1",  # the cylinder test's weights
    "mf10-nf0.03": "mesh_fairing=10,normal_fairing=0.03",
    "mf3-nf0.01": "mesh_fairing=3,normal_fairing=0.01",
    "denoise-p0.05": "denoise,proximity=0.05",
    "denoise-o0.01": "denoise,orthogonality=0.01",  # orthogonality pins the normals to the noise
    "nf10-o10": "normal_fairing=10,orthogonality=10",  # normal filtering, vertices follow: fails
}


def parse_config(spec: str) -> tuple[str, dict[str, float] | str, dict[str, float]]:
    """``NAME:[preset,]KEY=VALUE,...`` → ``(name, preset or '', overrides)``."""
    name, _, body = spec.partition(":")
    preset, over = "", {}
    for item in body.split(","):
        item = item.strip()
        if not item:
            continue
        if "=" not in item:
            preset = item
            continue
        k, _, v = item.partition("=")
        over[k.strip()] = float(v)
    return name or body, preset, over


def weights_of(preset: str, over: dict[str, float]) -> dict[str, float]:
    presets = getattr(M, "WEIGHT_PRESETS", {"paper": M.DEFAULT_WEIGHTS})
    base = dict(presets[preset]) if preset else dict(M.DEFAULT_WEIGHTS)
    base.update(over)
    return M.resolve_weights(base)


def _igl_face(mesh: TriMesh):
    import igl

    _, _, k1, k2, *_ = igl.principal_curvature(mesh.vertices, mesh.faces)
    H = -0.5 * (k1 + k2)
    return H[mesh.faces].mean(axis=1), (k1 * k2)[mesh.faces].mean(axis=1)


def noisy_surface(sname: str, sigma: float) -> tuple[TriMesh, S.Surface]:
    make, surf = SURFACES[sname]
    base = make()
    rng = np.random.default_rng(0)
    v = base.vertices + sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape)
    return TriMesh(v, base.faces, name=sname), surf


def run_surface(sname, sigma, weights, iterations):
    mesh, surf = noisy_surface(sname, sigma)
    h = mesh.mean_edge_length
    t0 = time.perf_counter()
    rep = M.optimize_mesh_and_normals(mesh, vertex_normals(mesh, "area"), version=2, weights=weights,
                                      max_iterations=iterations)
    sec = time.perf_counter() - t0
    moved = mesh.with_vertices(rep.vertices)
    c = face_curvatures(moved.vertices, moved.faces, rep.normals, 2)
    Ht, Kt = surf.curvature(surf.project(moved.face_barycenters))
    return dict(H=100 * S.relative_rms_error(c.H, Ht), K=100 * S.relative_rms_error(c.K, Kt), c=rep.c,
                dmax=rep.displacement_max / h, drms=rep.displacement_rms / h, it=rep.iterations, s=sec)


def run_cylinder(weights, iterations):
    m = S.cylinder_mesh(32, 16, r=1.0, height=2.0)
    h = m.mean_edge_length
    noisy, nn = add_noise(m, vertex_sigma=0.15, normal_sigma=0.1, seed=3)
    inner = np.abs(m.face_barycenters[:, 2]) < 0.6
    t0 = time.perf_counter()
    rep = M.optimize_mesh_and_normals(noisy, nn, version=2, free_boundary=True, weights=weights,
                                      max_iterations=iterations)
    sec = time.perf_counter() - t0
    out = noisy.with_vertices(rep.vertices)
    c = face_curvatures(out.vertices, out.faces, rep.normals, 2)
    eH = float(np.sqrt(np.mean((c.H[inner] + 0.5) ** 2)) / 0.5)
    eK = float(np.sqrt(np.mean(c.K[inner] ** 2)) / 0.25)
    return dict(H=100 * eH, K=100 * eK, c=rep.c, dmax=rep.displacement_max / h, drms=rep.displacement_rms / h,
                it=rep.iterations, s=sec)


ASSETS = Path(__file__).resolve().parents[1] / "assets"
#: ``analyze --denoise`` now and in session 4 (no Bregman step, the 2-ring patch).
DENOISE_RUNS = (("--denoise", {}), ("--denoise s4", {"weights": "bregman_steps=0", "patch": "ring2"}))


def _denoise(mesh, spec):
    from congviz.core.analysis import analyze, denoise_settings

    spec = dict(spec)
    settings = denoise_settings(weights=spec.pop("weights", ""))
    t0 = time.perf_counter()
    r = analyze(mesh, settings, **spec)
    return r, time.perf_counter() - t0


def run_real(models, noises) -> None:
    from scipy.stats import spearmanr

    from congviz.core.analysis import analyze
    from congviz.core.io import load_mesh

    paths = {"bunny": ASSETS / "bunny.obj", **{p.stem: p for p in sorted((ASSETS / "real").glob("*.obj"))}}
    for name in models or list(paths):
        clean, _ = load_mesh(paths[name])
        ref = analyze(clean, method="jet").H
        for sigma in noises:
            rng = np.random.default_rng(1)
            v = clean.vertices + sigma * clean.mean_edge_length * rng.standard_normal(clean.vertices.shape)
            mesh = TriMesh(v, clean.faces, name=name)
            cells = [f"default {spearmanr(analyze(mesh).H, ref)[0]:.3f}"]
            for label, spec in DENOISE_RUNS:
                r, sec = _denoise(mesh, spec)
                cells.append(f"{label} {spearmanr(r.H, ref)[0]:.3f} ({sec:.1f} s, {r.iterations} it)")
            print(f"{name:12s} {clean.n_faces:6d} faces noise {sigma:<4g} rank correlation with the clean jet H: "
                  + ", ".join(cells), flush=True)


def run_time(faces, sigma) -> None:
    n = int(round(np.sqrt(faces / 2.0)))
    base = S.torus_mesh(n, n)
    rng = np.random.default_rng(1)
    mesh = TriMesh(base.vertices + sigma * base.mean_edge_length * rng.standard_normal(base.vertices.shape),
                   base.faces, name=f"torus{n}")
    for label, spec in DENOISE_RUNS[::-1]:
        r, sec = _denoise(mesh, spec)
        Ht, _ = S.torus().curvature(S.torus().project(r.mesh.face_barycenters))
        print(f"{label:12s} torus {n}x{n} ({mesh.n_faces} faces) noise {sigma:g}: {sec:.1f} s, {r.iterations} it, "
              f"H {100 * S.relative_rms_error(r.H, Ht):.2f} %", flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="0,0.1,0.3")
    ap.add_argument("--surfaces", default="sphere,ellipsoid,torus,cylinder")
    ap.add_argument("--config", action="append", default=[], metavar="NAME:KEY=VALUE,...")
    ap.add_argument("--builtin", action="store_true", help="also run the built-in configurations")
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--libigl", action="store_true")
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--real", action="store_true", help="the real models with added noise (rank correlations)")
    ap.add_argument("--models", default="", help="with --real: comma-separated model names (default all)")
    ap.add_argument("--time", type=int, default=0, metavar="FACES", help="time --denoise on a noisy torus")
    args = ap.parse_args(argv)
    if args.real:
        run_real([m for m in args.models.split(",") if m], [float(x) for x in args.noise.split(",")])
        return 0
    if args.time:
        run_time(args.time, float(args.noise.split(",")[0]))
        return 0
    noises = [float(x) for x in args.noise.split(",")]
    snames = [s for s in args.surfaces.split(",") if s]
    specs = list(args.config)
    if not specs or args.builtin:
        specs = [f"{k}:{v}" for k, v in CONFIGS.items()] + specs
    summary: dict[str, dict[str, list[str]]] = {}
    if args.libigl:
        for s in snames:
            if s == "cylinder":
                continue
            for sigma in noises:
                mesh, surf = noisy_surface(s, sigma)
                H, K = _igl_face(mesh)
                Ht, Kt = surf.curvature(surf.project(mesh.face_barycenters))
                eh, ek = 100 * S.relative_rms_error(H, Ht), 100 * S.relative_rms_error(K, Kt)
                print(f"{'libigl':14s} {s:9s} noise {sigma:<4g} H {eh:7.3g} K {ek:7.3g}", flush=True)
                summary.setdefault("libigl", {}).setdefault(s, []).append(f"{eh:.3g}/{ek:.3g}")
    for spec in specs:
        name, preset, over = parse_config(spec)
        w = weights_of(preset, over)
        changed = {k: v for k, v in w.items() if v != M.DEFAULT_WEIGHTS.get(k)}
        print(f"# {name}: {changed or 'paper weights'}", flush=True)
        for s in snames:
            for sigma in ([0.15] if s == "cylinder" else noises):
                r = run_cylinder(w, args.iterations) if s == "cylinder" else run_surface(s, sigma, w, args.iterations)
                print(f"{name:14s} {s:9s} noise {sigma:<4g} H {r['H']:7.3g} K {r['K']:7.3g}  c {r['c']:.2e}  "
                      f"disp max {r['dmax']:.3f} rms {r['drms']:.3f} h  {r['it']:2d} it {r['s']:6.1f} s", flush=True)
                summary.setdefault(name, {}).setdefault(s, []).append(f"{r['H']:.3g}/{r['K']:.3g}")
    if args.markdown:
        print(f"\nH/K error (%), noise {' ; '.join(f'{x:g}' for x in noises)} (cylinder: its own noise)\n")
        print("| configuration | " + " | ".join(snames) + " |")
        print("|---|" + "---|" * len(snames))
        for name, row in summary.items():
            print(f"| {name} | " + " | ".join(" ; ".join(row.get(s, ["-"])) for s in snames) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
