"""The figures of docs/vertex-curvatures.md and docs/minimal-surfaces.md (off-screen, deterministic).

    python scripts/vertex_minimal_figures.py [--out docs/figures]

* ``vertex_curvatures.png`` — K of the default analysis on an irregular torus (1200 faces), per face
  (Eq. 13 over the vertex-star patches) and at the vertices (Remark 4.3), smooth colouring;
* ``minimal_search.png`` — the H = 0 normal congruence search (μ 1e-8) on the samples of
  ``assets/minimal``: the normal turn it needs at every vertex (degrees), smooth samples from their
  exact normals (top), the Pinkall–Polthier (PP) surfaces from the jet fit (bottom); ``H*h`` is
  max |H_f| times the mean edge length.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pyvista as pv

from congviz import analyze
from congviz.core import surfaces as S
from congviz.core.minimal import SAMPLE_NAMES, analyze_minimal
from congviz.scene.export import minimal_to_pyvista
from congviz.scene.mesh import SceneOptions, set_camera
from congviz.scene.render import draw_analysis, write_png

ROOT = Path(__file__).resolve().parents[1]


def vertex_figure(out: Path) -> Path:
    r = analyze(S.irregular_torus_mesh(600))
    p = pv.Plotter(off_screen=True, shape=(1, 2), window_size=[1400, 560], border=False)
    p.set_background("white")
    clim = (-4.0, 4.0)
    for k, at in enumerate(("faces", "vertices")):
        p.subplot(0, k)
        draw_analysis(p, r, SceneOptions(show="K", at=at, clim=clim, edges=True), axes=False,
                      title=f"K per {'face' if at == 'faces' else 'vertex (smooth)'}", title_size=11, render=False)
        p.camera.zoom(1.5)
    img = p.screenshot(None, return_img=True)
    p.close()
    return write_png(out / "vertex_curvatures.png", img)


def minimal_figure(out: Path, assets: Path) -> Path:
    p = pv.Plotter(off_screen=True, shape=(2, 4), window_size=[1600, 820], border=False)
    p.set_background("white")
    for row, suffix in enumerate(("", "-pp")):
        for col, name in enumerate(SAMPLE_NAMES):
            res = analyze_minimal(assets / f"{name}{suffix}.obj")
            s = res.summary()
            poly = minimal_to_pyvista(res)
            p.subplot(row, col)
            p.add_mesh(poly, scalars="normal_turn", preference="point", cmap="magma_r", clim=[0, 30],
                       smooth_shading=True, ambient=0.35, diffuse=0.7,
                       show_scalar_bar=(row, col) == (1, 3),
                       scalar_bar_args={"title": "normal turn (deg)", "color": "black", "vertical": False,
                                        "position_x": 0.15, "position_y": 0.01, "height": 0.07, "width": 0.7})
            verdict = "FOUND" if s["found"] else "not found"
            label = f"{name}{' PP' if suffix else ' (exact normals)'}: {verdict}\n" \
                    f"max turn {s['normal_turn_max']:.1f} deg, max H*h {s['h_H_max']:.0e}"
            p.add_text(label, position="upper_edge", font_size=9, color="black")
            set_camera(p, "iso", render=False)
    img = p.screenshot(None, return_img=True)
    p.close()
    return write_png(out / "minimal_search.png", img)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures"))
    ap.add_argument("--assets", default=str(ROOT / "assets" / "minimal"))
    args = ap.parse_args(argv)
    pv.OFF_SCREEN = True
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for path in (vertex_figure(out), minimal_figure(out, Path(args.assets))):
        print(f"wrote {path}")
    np.seterr(all="warn")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
