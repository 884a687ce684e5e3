"""Analogues of the paper's figures, rendered off-screen with the app's scene code.

    python scripts/figures.py --out DIR [--only fig8,fig9,...] [--size 640x480]

Writes, into ``DIR``, the single panels (``figN_*.png``) and one composed, labelled PNG per
figure (``figN.png``):

- ``fig8`` (Figs. 5 and 8): faces coloured by the angle beta between the congruence line at the
  barycenter and the face normal, normality versions 1, 2, 3, plus the orthogonal mesh ``a*`` of
  Fig. 5 for version 1; beta max / mean / median in the captions;
- ``fig9``: H and K by version 1 and version 2 (the default run), version 2 with exact normality
  and a 3rd-order jet fit, one colour scale per row, for the ellipsoid, the bunny and five real
  models (``assets/real``), with each map's rank correlation to the jet fit in the captions;
- ``fig10``: principal and asymptotic lines by jet fit, normal cycles, version 1 and version 2 on
  the disk with holes;
- ``fig11``: an open cylinder with its principal lines, the noisy data with jet-fit lines, and the
  jointly optimised mesh + normals (:mod:`congviz.core.moving`) with their principal lines, with
  the paper's weights (which barely smooth) and with the ``"denoise"`` preset; H errors (RMS
  relative to the true H = −1/(2r)) in the captions;
- ``fig2_6_7``: one face's congruence (Eq. 8 face, version-2 normal): planes ``P_λ``, focal
  surface and regression curve (Fig. 2), principal trihedron and Monge cone (Fig. 6), normals
  ``N_λ``, their conic and the apex line (Fig. 7).

Everything runs without a display (``pyvista.OFF_SCREEN``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt
import numpy as np
import pyvista as pv

from congviz.core.analysis import Analysis, AnalysisSettings, analyze
from congviz.core.curvature import face_curvatures
from congviz.core.io import load_mesh
from congviz.scene.mesh import SceneOptions, auto_range, trace_overlay_lines
from congviz.scene.render import render_analysis

plt.switch_backend("Agg")  # headless: no window is ever opened
pv.OFF_SCREEN = True

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"
FIGURES = ("fig8", "fig9", "fig10", "fig11", "fig2_6_7")
#: Iterations of the joint optimiser for Fig. 11 (the time budget of the whole run).
FIG11_ITERATIONS = 25


def _solver_kw(func) -> dict:
    import inspect

    return {"solver": "cg"} if "solver" in inspect.signature(func).parameters else {}


def _log(msg: str) -> None:
    print(msg, flush=True)


def _stats(beta) -> str:
    b = np.asarray(beta, dtype=float)
    b = b[np.isfinite(b)]
    return f"max {b.max():.1f}°,\nmean {b.mean():.2f}°, median {np.median(b):.2f}°"


def compose(panels, out: Path, *, ncols: int, title: str, captions=None, row_labels=None, col_labels=None,
            panel_inches: float = 3.6, cbars=None) -> Path:
    """A labelled grid of PNG panels (matplotlib). ``panels`` in row-major order (None: empty cell).

    ``cbars``: one ``(cmap, lo, hi, label)`` (or None) per row, drawn as a colour bar right of the row.
    """
    n = len(panels)
    nrows = (n + ncols - 1) // ncols
    imgs = [None if p is None else mpimg.imread(str(p)) for p in panels]
    first = next(i for i in imgs if i is not None)
    aspect = first.shape[0] / first.shape[1]
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_inches * ncols, panel_inches * aspect * nrows + 0.9),
                             squeeze=False)
    for k, ax in enumerate(axes.ravel()):
        ax.set_xticks([])
        ax.set_yticks([])
        for s in ax.spines.values():
            s.set_visible(False)
        if k >= n or imgs[k] is None:
            ax.axis("off")
            continue
        ax.imshow(imgs[k])
        r, c = divmod(k, ncols)
        if captions is not None and captions[k]:
            ax.set_xlabel(captions[k], fontsize=8)
        if col_labels is not None and r == 0:
            ax.set_title(col_labels[c], fontsize=10)
        if row_labels is not None and c == 0:
            ax.set_ylabel(row_labels[r], fontsize=10)
    fig.suptitle(title, fontsize=11)
    # tall grids: keep the (two-line) title clear of the column labels
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.75 / fig.get_figheight()) if nrows > 2 else None)
    if cbars is not None:
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        fig.subplots_adjust(right=0.9)
        for r, cb in enumerate(cbars):
            if cb is None:
                continue
            cmap, lo, hi, label = cb
            box = axes[r, -1].get_position()
            cax = fig.add_axes([0.92, box.y0 + 0.1 * box.height, 0.012, 0.8 * box.height])
            fig.colorbar(ScalarMappable(Normalize(lo, hi), cmap), cax=cax).set_label(label, fontsize=8)
            cax.tick_params(labelsize=7)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def render(result: Analysis, out: Path, show: str, size, *, options: SceneOptions | None = None, **kw) -> Path:
    """One panel; no colour bar in the panel (the composed figure draws a readable one)."""
    opt = options or SceneOptions()
    opt = SceneOptions(**{**opt.__dict__, "colorbar": False})
    render_analysis(result, show=show, out=out, size=size, options=opt, **kw)
    return out


# ------------------------------------------------------------------------------- Figs. 5 / 8
def fig8(out: Path, size) -> list[Path]:
    """Beta for versions 1, 2, 3 (Fig. 8) and the orthogonal mesh a* of Fig. 5 (version 1)."""
    from congviz.core.focal import orthogonal_mesh

    mesh, _ = load_mesh(ASSETS / "bunny.obj")
    # the paper's normal congruences (exact normality): the default run keeps the jet-fit normals
    # almost unchanged (docs/accuracy.md), which would show the initial normals' β, not Fig. 8's
    results = {v: analyze(mesh, AnalysisSettings(normality=v, exact_normality=True)) for v in (1, 2, 3)}
    allb = np.concatenate([r.beta[np.isfinite(r.beta)] for r in results.values()])
    clim = (0.0, float(np.percentile(allb, 99)))
    panels, caps = [], []
    opt = SceneOptions(cmap="viridis")
    for v, r in results.items():
        p = render(r, out / f"fig8_beta_v{v}.png", "beta", size, clim=clim, camera="xy", options=opt)
        panels.append(p)
        caps.append(f"version {v} (exact normality), c = {r.residual_c:.2e}\nbeta {_stats(r.beta)}")
    om = orthogonal_mesh(mesh.vertices, mesh.faces, results[1].normals)
    moved = Analysis(mesh=mesh.with_vertices(om.vertices), settings=results[1].settings,
                     normals_initial=results[1].normals_initial, normals=results[1].normals,
                     curvatures=_with_beta(results[1].curvatures, om.beta), residual_c=results[1].residual_c,
                     residual_n=results[1].residual_n)
    p = render(moved, out / "fig5_orthogonal_mesh_v1.png", "beta", size, clim=clim, camera="xy", options=opt)
    panels.append(p)
    caps.append(f"Fig. 5: a* = a + λe orthogonal to v1 congruence\nbeta on a* {_stats(om.beta)}")
    compose(panels, out / "fig8.png", ncols=4, captions=caps, panel_inches=3.4,
            cbars=[("viridis", clim[0], clim[1], "beta (deg)")],
            title="Figs. 5/8 analogue (bunny): beta = angle between the congruence line at the barycenter and the "
                  "face normal")
    return panels


def _with_beta(curv, beta):
    from dataclasses import replace

    return replace(curv, beta=np.asarray(beta, dtype=float))


# ------------------------------------------------------------------------------- Fig. 9
#: Fig. 9 rows: (name, file, camera, up axis, quantities). The real models are in assets/real/.
FIG9_MESHES = (
    ("ellipsoid", ASSETS / "ellipsoid.obj", "iso", "z", ("H", "K")),
    ("bunny", ASSETS / "bunny.obj", "xy", "y", ("H", "K")),
    ("spot", ASSETS / "real" / "spot.obj", "xy", "y", ("H",)),
    ("rocker-arm", ASSETS / "real" / "rocker-arm.obj", "iso", "z", ("H",)),
    ("fandisk", ASSETS / "real" / "fandisk.obj", "iso", "y", ("H",)),
    ("homer", ASSETS / "real" / "homer.obj", "xy", "y", ("H",)),
    ("cheburashka", ASSETS / "real" / "cheburashka.obj", "xy", "y", ("H",)),
)


def fig9(out: Path, size, meshes=FIG9_MESHES) -> list[Path]:
    """H (and K) by the default v1 and v2, by exact normality and by the jet fit; one colour scale per row.

    Captions give the Spearman rank correlation of each congruence map with the jet fit's.
    """
    from scipy.stats import spearmanr

    panels, row_labels, caps, cbars = [], [], [], []
    methods = [("v1", AnalysisSettings(normality=1)), ("v2", AnalysisSettings(normality=2)),
               ("exact", AnalysisSettings(normality=2, exact_normality=True)), ("jet", AnalysisSettings(method="jet"))]
    for name, path, cam, up, quantities in meshes:
        mesh, _ = load_mesh(path)
        res = {m: analyze(mesh, s) for m, s in methods}
        for q in quantities:
            # one scale per mesh and quantity, from the jet fit (the reference)
            ref = res["jet"].quantity(q)
            clim = auto_range(ref, symmetric=(q == "K"), percentile=2.0)
            for m in res:
                p = render(res[m], out / f"fig9_{name}_{q}_{m}.png", q, size, clim=clim, camera=cam, up=up)
                panels.append(p)
                vals = res[m].quantity(q)
                ok = np.isfinite(vals) & np.isfinite(ref)
                rho = spearmanr(vals[ok], ref[ok])[0] if m != "jet" else 1.0
                caps.append(f"{q} by {m}: median {np.nanmedian(vals):.3g}" + (f", rank corr. {rho:.2f}" if m != "jet"
                                                                                 else ""))
                if m != "jet":
                    _log(f"fig9 {name} {q} {m}: rank correlation with jet fit {rho:.3f}")
            row_labels.append(f"{name}: {q}")
            cbars.append(("coolwarm", clim[0], clim[1], q))
    compose(panels, out / "fig9.png", ncols=4, captions=caps, row_labels=row_labels,
            col_labels=["version 1 (default)", "version 2 (default)", "v2 exact normality", "jet fit (3rd order)"],
            panel_inches=3.0, cbars=cbars,
            title="Fig. 9 analogue: H and K by normal congruences vs. jet fit\n"
                  "(one colour scale per row; paper signs: outward normals, sphere H = -1/R)")
    return panels


# ------------------------------------------------------------------------------- Fig. 10
def fig10(out: Path, size) -> list[Path]:
    """Principal and asymptotic lines by jet, normal cycles, v1, v2 on the disk with holes."""
    mesh, _ = load_mesh(ASSETS / "disk_holes.obj")
    methods = [("jet fit", AnalysisSettings(method="jet")), ("normal cycles", AnalysisSettings(method="normal-cycles")),
               ("version 1", AnalysisSettings(normality=1)), ("version 2", AnalysisSettings(normality=2))]
    res = [(label, analyze(mesh, s)) for label, s in methods]
    clim = auto_range(res[0][1].K, symmetric=True, percentile=2.0)
    panels, caps = [], []
    opt = SceneOptions(cmap="coolwarm", lines_color="black")
    cam = "xy"
    for kind in ("principal", "asymptotic"):
        for label, r in res:
            lines = trace_overlay_lines(r, kind)
            tag = label.replace(" ", "_")
            p = render(r, out / f"fig10_{kind}_{tag}.png", "K", size, clim=clim, camera=cam, lines=lines,
                       options=opt)
            panels.append(p)
            caps.append(f"{kind}, {label}: {lines.n_lines} lines")
    compose(panels, out / "fig10.png", ncols=4, captions=caps, row_labels=["principal lines", "asymptotic lines"],
            col_labels=[m for m, _ in methods], panel_inches=3.4,
            cbars=[("coolwarm", clim[0], clim[1], "K")] * 2,
            title="Fig. 10 analogue (disk with holes, coloured by K): principal and asymptotic lines by four methods")
    return panels


# ------------------------------------------------------------------------------- Fig. 11
def fig11(out: Path, size) -> list[Path]:
    """Clean cylinder, noisy data with jet-fit lines, jointly optimised mesh and normals with principal lines."""
    try:
        from congviz.core.moving import optimize_mesh_and_normals
        from congviz.core.noise import add_noise
    except Exception as exc:
        _log(f"fig11: skipped: congviz.core.moving / congviz.core.noise not available ({exc})")
        return []
    mesh, _ = load_mesh(ASSETS / "cylinder.obj")
    clean = analyze(mesh, AnalysisSettings(normality=2))
    noisy_mesh, noisy_normals = add_noise(mesh, vertex_sigma=0.1, normal_sigma=0.1, seed=11)
    noisy_jet = analyze(noisy_mesh, AnalysisSettings(method="jet"))
    def joint(weights):
        # boundary normals free: they are noisy data too (fixed, they pin the noise: H error 150 %)
        t0 = time.perf_counter()
        rep = optimize_mesh_and_normals(noisy_mesh, noisy_normals, version=2, max_iterations=FIG11_ITERATIONS,
                                        weights=weights, free_boundary=True, **_solver_kw(optimize_mesh_and_normals))
        _log(f"fig11: joint optimisation ({weights} weights) {rep.iterations} iterations, "
             f"{time.perf_counter() - t0:.1f} s, c = {rep.c:.2e}, n = {rep.n:.2e}")
        fixed_mesh = noisy_mesh.with_vertices(rep.vertices)
        curv = face_curvatures(fixed_mesh.vertices, fixed_mesh.faces, rep.normals, 2)
        return rep, Analysis(mesh=fixed_mesh, settings=AnalysisSettings(normality=2, move_vertices=True),
                             normals_initial=rep.normals, normals=rep.normals, curvatures=curv, residual_c=rep.c,
                             residual_n=rep.n, iterations=rep.iterations, vertices_initial=rep.vertices_initial)

    rep, repaired = joint("paper")
    rep_d, repaired_d = joint("denoise")
    h_true = -0.5 / float(np.median(np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1])))

    def h_err(a):
        return float(np.sqrt(np.nanmean((a.H - h_true) ** 2)) / abs(h_true))

    clim = auto_range(clean.K, symmetric=True)
    clim = (-max(abs(clim[0]), 0.05), max(abs(clim[1]), 0.05))
    hlim = auto_range(clean.H, percentile=1.0)
    hlim = (min(hlim[0], -1.0) * 1.5, 0.0 + 0.5 * abs(hlim[0]))
    cam = [(4.5, -3.0, 2.2), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]
    panels, caps = [], []
    h = mesh.mean_edge_length
    items = [("a", clean, f"clean cylinder, principal lines (v2)\nH error {h_err(clean):.1%}"),
             ("b", noisy_jet, "noise on vertices (0.1 h) and normals (0.1 rad)\n"
                              f"jet-fit principal lines; H error {h_err(noisy_jet):.0%}"),
             ("c", repaired, f"(b) optimised jointly, paper weights, {rep.iterations} it.\n"
                             f"H error {h_err(repaired):.0%}, max displacement {rep.displacement_max / h:.2f} h"),
             ("d", repaired_d, f"(b) optimised jointly, 'denoise' weights, {rep_d.iterations} it.\n"
                               f"H error {h_err(repaired_d):.1%}, max displacement {rep_d.displacement_max / h:.2f} h")]
    for tag, r, cap in items:
        lines = trace_overlay_lines(r, "principal")
        p = render(r, out / f"fig11{tag}.png", "H", size, clim=hlim, camera=cam, lines=lines)
        panels.append(p)
        caps.append(f"({tag}) {cap}; {lines.n_lines} lines")
    compose(panels, out / "fig11.png", ncols=2, captions=caps, panel_inches=3.8,
            cbars=[("coolwarm", hlim[0], hlim[1], "H")] * 2,
            title="Fig. 11 analogue: a noisy cylinder repaired by optimising\n"
                  "mesh and normal congruence together (coloured by H, boundary normals free)")
    return panels


# ------------------------------------------------------------------------------- Figs. 2, 6, 7
def eq8_face(k1=0.5, k2=-0.35, a=0.6, b=0.4):
    """The adapted face of Eq. 8: corners 0, x, y; e_1 = z; version-2 normal by construction."""
    corners = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    e = np.array([[0.0, 0.0, 1.0], [-k1, 0.0, a + 1.0], [0.0, -k2, b + 1.0]])
    return corners, np.array([[0, 1, 2]]), e


def fig2_6_7(out: Path, size) -> list[Path]:
    from congviz.core.focal import face_geometry
    from congviz.scene.focal import add_scene, face_geometry_scene

    verts, faces, e = eq8_face()
    fg = face_geometry(verts, faces, e, 0, version=2)
    groups = [
        ("fig2a", "Fig. 2a: planes P_λ (blue), barycenter line, torsal planes, regression parabola",
         ["face", "planes_P", "barycenter_line", "normal_line", "torsal_planes", "regression_parabola"]),
        ("fig2b", "Fig. 2b: focal surface F (tangent surface of the cubic r) and focal points",
         ["face", "focal_surface", "regression_curve", "focal_points", "normal_line"]),
        ("fig6", "Fig. 6: principal trihedron of P_0 and the Monge cone",
         ["face", "trihedron", "monge_cone", "normal_line", "principal_directions"]),
        ("fig7", "Fig. 7: normals N_λ (green), their conic in P_0 (red), apex line (blue)",
         ["face", "normal_lines", "normals_conic", "apex_line", "apex_points", "planes_P"]),
    ]
    panels, caps = [], []
    center = verts.mean(axis=0)
    zoom = {"fig2a": 1.3, "fig2b": 1.3, "fig6": 1.2, "fig7": 1.8}
    for tag, cap, include in groups:
        scene = face_geometry_scene(fg, include=include)
        pl = pv.Plotter(off_screen=True, window_size=list(size))
        pl.set_background("white")
        add_scene(pl, scene)
        pl.add_axes()
        pl.camera_position = [tuple(center + np.array([4.0, -5.0, 3.5])), tuple(center + [0, 0, 0.6]), (0, 0, 1)]
        pl.reset_camera()
        pl.camera.zoom(zoom[tag])
        p = out / f"{tag}.png"
        pl.screenshot(str(p))
        pl.close()
        panels.append(p)
        caps.append(cap)
    dist = ", ".join(f"{x:.2f}" for x in fg.focal_distances["distance"])
    info = (f"k1 = {fg.k1:.2f}, k2 = {fg.k2:.2f}, focal distances {dist} (= 1/k_i, Prop. 4.2), "
            f"trihedron max |cos| = {fg.trihedron_orthogonality:.1e}")
    compose(panels, out / "fig2_6_7.png", ncols=2, captions=caps, panel_inches=4.2,
            title="Figs. 2, 6, 7 analogue: the congruence of one version-2-normal face (Eq. 8)\n" + info)
    return panels


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Render the paper's figure analogues off-screen.")
    ap.add_argument("--out", required=True, help="output folder (created)")
    ap.add_argument("--only", default=",".join(FIGURES), help=f"comma-separated subset of {', '.join(FIGURES)}")
    ap.add_argument("--size", default="640x480", metavar="WxH", help="panel size in pixels")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    w, h = (int(x) for x in args.size.lower().split("x"))
    only = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in only if s not in FIGURES]
    if bad:
        ap.error(f"unknown figure(s) {', '.join(bad)}; choose from {', '.join(FIGURES)}")
    t_all = time.perf_counter()
    for name in only:
        t0 = time.perf_counter()
        panels = globals()[name](out, (w, h))
        _log(f"{name}: {len(panels)} panels, {time.perf_counter() - t0:.1f} s")
    _log(f"all: {time.perf_counter() - t_all:.1f} s -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
