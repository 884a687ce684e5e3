"""Measure what the default run's noise rule rests on (docs/noise-rule.md).

    python benchmarks/noise_rule.py [--markdown] [--quick]
    python benchmarks/noise_rule.py --heavy [--markdown] [--seeds 1,2,3] [--cap 30] [--sigma 0.3]
    python benchmarks/noise_rule.py --resolution [--markdown] [--sizes 5000,20000,80000]

1. **The white-noise signature**: the neighbour correlation of the jet-fit offsets, and the white level
   σ_w the rule derives from it, for clean and noisy meshes of three triangulation types (irregular,
   regular, marching cubes, the latter also with its raw grid-edge vertices) and the real models in
   ``assets/`` (Gaussian vertex noise of σ mean edge lengths).
2. **The patch curves**: relative RMS error of face H (percent, against the exact surface) of the
   default run with each Steiner patch forced, beside the jet fit, by σ: where the curves cross is
   where :data:`congviz.core.policy.PATCH_BY_NOISE` switches.
3. ``--resolution``: the same curves under refinement, on marching-cubes meshes of the sphere, the
   ellipsoid, the torus and the blobby surface at ``--sizes`` faces: raw vertices (where marching
   cubes puts them, off the surface by O(h²)) and projected ones under vertex noise of 0.002-0.03
   edge lengths; with ``h κ``, ``h ΔH`` and the patch level ``σ_w · max(1, b₀ / ((h κ)² h ΔH))`` that chooses the patch
   (:attr:`congviz.core.policy.NoiseEstimate.patch_level`), and the patch σ_w alone would give.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from congviz.core import surfaces as S
from congviz.core.analysis import analyze
from congviz.core.estimators import face_curvatures_of, jet_fit_curvatures
from congviz.core.facewise import blockwise_face_curvatures
from congviz.core.io import load_mesh
from congviz.core.noise import add_noise
from congviz.core.policy import noise_estimate, noise_patch, noise_regularization

ASSETS = Path(__file__).resolve().parents[1] / "assets"
SIGMAS = (0.0, 0.002, 0.005, 0.01, 0.03, 0.1, 0.3)
PATCHES = ("vertex", "curved", "ring2", "ring3", "ring4")


def analytic_meshes(quick: bool):
    """``(name, mesh, surface)``: one mesh per triangulation type and surface."""
    yield "irregular ellipsoid", S.irregular_ellipsoid_mesh(), S.ellipsoid()
    yield "irregular torus", S.irregular_torus_mesh(), S.torus()
    yield "regular torus", S.torus_mesh(96, 48), S.torus()
    n = 5000 if quick else 20000
    for surf in (S.ellipsoid(), S.torus()):
        mesh, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, n))
        yield f"marching-cubes {surf.name}", mesh, surf
    mesh, _ = S.marching_cubes_mesh(S.torus(), S.marching_cubes_resolution(S.torus(), n), project=False)
    yield "marching-cubes torus, raw vertices", mesh, S.torus()


def h_error(mesh, surf, H) -> float:
    Ht, _ = surf.curvature(surf.project(mesh.face_barycenters))
    ok = np.isfinite(H)
    return 100.0 * float(np.sqrt(np.mean((H[ok] - Ht[ok]) ** 2)) / np.abs(Ht).max())


def table(rows, header, markdown: bool) -> str:
    if markdown:
        out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        out += ["| " + " | ".join(r) + " |" for r in rows]
    else:
        widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
        out = ["  ".join(h.ljust(w) for h, w in zip(header, widths, strict=True))]
        out += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(out)


def heavy(markdown: bool, seeds, cap: int, sigma: float = 0.3) -> str:
    """The ``--heavy`` table (item 3 of the module docstring): steps, convergence, held normals, flips and
    H against the clean model's under vertex noise of ``sigma`` mean edge lengths."""
    paths = [ASSETS / "bunny.obj", *sorted((ASSETS / "real").glob("*.obj")), *sorted((ASSETS / "corpus").glob("*.obj"))]
    rows = []
    for path in paths:
        clean = load_mesh(path)[0]
        Hc = analyze(clean).H
        for seed in seeds:
            mesh = add_noise(clean, vertex_sigma=sigma, seed=seed)[0]
            r = analyze(mesh, max_iterations=cap)
            ok = np.isfinite(r.H) & np.isfinite(Hc)
            dh = float(np.sqrt(np.mean((r.H[ok] - Hc[ok]) ** 2)) / np.sqrt(np.mean(Hc[ok] ** 2)))
            turn = r.normal_turn
            rows.append([path.stem, str(seed), f"{r.regularization:.3g}", str(r.iterations),
                         "yes" if r.converged else "no", str(r.guarded_vertices), str(int((turn > 90.0).sum())),
                         f"{turn.max():.1f}", f"{dh:.4f}"])
            if not markdown:
                print("  ".join(rows[-1]), flush=True)
    return table(rows, ["model", "seed", "μ", "steps", "converged", "held", "flips", "max turn °", "H vs clean"],
                 markdown)


def resolution(markdown: bool, sizes) -> str:
    """The ``--resolution`` table (item 3 of the module docstring)."""
    rows = []
    cases = [(False, 0.0)] + [(True, s) for s in (0.002, 0.005, 0.01, 0.03)]
    for surf in (S.sphere(), S.ellipsoid(), S.torus(), S.blobby()):
        for project, sigma in cases:
            for n in sizes:
                base, _ = S.marching_cubes_mesh(surf, S.marching_cubes_resolution(surf, n), project=project)
                mesh = add_noise(base, vertex_sigma=sigma, seed=1)[0] if sigma else base
                jet, fit = jet_fit_curvatures(mesh, with_residual=True)
                ne = noise_estimate(mesh, fit)
                r = analyze(mesh)  # μ does not depend on the patch: one solve, every patch from its normals
                errs = [h_error(mesh, surf, blockwise_face_curvatures(mesh.vertices, mesh.faces, r.normals,
                                                                      r.settings.normality, p).H)
                        for p in PATCHES[1:]]
                best = PATCHES[1 + int(np.argmin(errs))]
                rows.append([f"{surf.name}{'' if project else ' raw'}", str(mesh.n_faces), f"{sigma:g}",
                             f"{ne.white_level:.4f}",
                             f"{ne.curvature_scale:.4f}" if np.isfinite(ne.curvature_scale) else "-",
                             f"{ne.curvature_variation:.5f}" if np.isfinite(ne.curvature_variation) else "-",
                             f"{ne.patch_level:.4f}",
                             *(f"{e:.3g}" for e in errs), f"{h_error(mesh, surf, face_curvatures_of(jet, mesh).H):.3g}",
                             best, noise_patch(ne.white_level), r.patch])
                if not markdown:
                    print("  ".join(rows[-1]), flush=True)
    return table(rows, ["mesh", "faces", "σ", "σ_w", "h κ", "h ΔH", "patch level", *PATCHES[1:], "jet fit",
                        "best patch", "σ_w's patch", "rule's patch"], markdown)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--markdown", action="store_true")
    ap.add_argument("--quick", action="store_true", help="smaller marching-cubes meshes, fewer noise levels")
    ap.add_argument("--heavy", action="store_true", help="only the heavy-noise convergence table of the real models")
    ap.add_argument("--sigma", type=float, default=0.3, help="--heavy: vertex noise in mean edge lengths")
    ap.add_argument("--seeds", default="1", help="--heavy: noise seeds")
    ap.add_argument("--cap", type=int, default=30, help="--heavy: Gauss-Newton steps per solve")
    ap.add_argument("--resolution", action="store_true", help="only the patch curves under refinement")
    ap.add_argument("--sizes", default="5000,20000,80000", help="--resolution: approximate face counts")
    args = ap.parse_args(argv)
    if args.resolution:
        print(resolution(args.markdown, [int(float(x)) for x in args.sizes.split(",")]))
        return 0
    if args.heavy:
        print(heavy(args.markdown, [int(x) for x in args.seeds.split(",")], args.cap, args.sigma))
        return 0
    sigmas = SIGMAS[::2] if args.quick else SIGMAS
    sig_rows, patch_rows = [], []
    meshes = list(analytic_meshes(args.quick))
    reals = [(p.stem, load_mesh(p)[0], None) for p in [ASSETS / "bunny.obj", *sorted((ASSETS / "real").glob("*.obj"))]]
    for name, clean, surf in meshes + reals:
        for sigma in sigmas if surf is not None else (0.0, 0.03, 0.1):
            mesh = add_noise(clean, vertex_sigma=sigma, seed=1)[0] if sigma else clean
            jet, fit = jet_fit_curvatures(mesh, with_residual=True)
            ne = noise_estimate(mesh, fit)
            w = ne.white_level
            sig_rows.append([name, f"{sigma:g}", f"{ne.level:.4f}", f"{ne.correlation:+.2f}", f"{w:.4f}",
                             f"{ne.curvature_scale:.3f}" if np.isfinite(ne.curvature_scale) else "-",
                             f"{noise_regularization(w):.3g}", noise_patch(ne.patch_level)])
            if surf is None:
                continue
            errs = [h_error(mesh, surf, analyze(mesh, patch=p).H) for p in PATCHES]
            best = PATCHES[int(np.argmin(errs))]
            patch_rows.append([name, f"{sigma:g}", f"{w:.4f}", *(f"{e:.3g}" for e in errs),
                               f"{h_error(mesh, surf, face_curvatures_of(jet, mesh).H):.3g}", best,
                               noise_patch(ne.patch_level)])
        print(f"# {name}", flush=True) if not args.markdown else None
    print(table(sig_rows, ["mesh", "σ", "residual level", "neighbour correlation", "σ_w", "h κ", "μ", "patch"],
                args.markdown))
    print()
    print(table(patch_rows, ["mesh", "σ", "σ_w", *PATCHES, "jet fit", "best patch", "rule's patch"], args.markdown))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
