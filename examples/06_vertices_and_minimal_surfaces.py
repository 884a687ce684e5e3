"""
Curvatures at the vertices, and the search for an H = 0 normal congruence
=========================================================================

Two things the paper leaves open (Remark 4.3 and its closing question), in a few lines:

* ``result.vertex``: H, K, k1, k2 and principal directions at every vertex, the Steiner ratios of
  the congruence over each vertex's star; here on a catenoid, where the exact H is 0 everywhere;
* ``analyze_minimal``: on the fixed mesh, look for a normal congruence with H = 0 on every face
  near the normals. The catenoid's grid has one, the helicoid's has none (it would have to turn
  the normals by ~50°).
"""

import os
from pathlib import Path

import numpy as np
import pyvista as pv

import congviz
from congviz.core.minimal import analyze_minimal, minimal_text
from congviz.scene.export import minimal_to_pyvista

assets = Path(__file__).resolve().parents[1] / "assets" / "minimal"
result = congviz.analyze(assets / "catenoid.obj")
vq = result.vertex  # V rows, read-only
K_true = -1.0 / np.cosh(result.mesh.vertices[:, 2]) ** 4  # the catenoid's Gauss curvature
inner = ~result.mesh.boundary_vertex_mask
print(f"catenoid: max |H| at vertices {np.nanmax(np.abs(vq.H[inner])):.4f}, "
      f"K error {100 * np.sqrt(np.mean((vq.K - K_true)[inner] ** 2)) / np.abs(K_true).max():.3f} % RMS")

for name in ("catenoid", "helicoid"):
    search = analyze_minimal(assets / f"{name}.obj")  # from the file's exact normals
    print(f"{name}: " + minimal_text(search.summary()).replace("\n", "\n  "))

out = os.environ.get("CONGVIZ_EXAMPLES_OUT")  # the tests and docs/examples set this
p = pv.Plotter(off_screen=True, shape=(1, 2), window_size=[1200, 520])
p.set_background("white")
p.subplot(0, 0)
p.add_mesh(result.to_pyvista(), scalars="K", preference="point", cmap="coolwarm", clim=[-1, 1],
           scalar_bar_args={"title": "K at the vertices", "color": "black"})
p.add_text("catenoid: K at the vertices", font_size=10, color="black")
p.subplot(0, 1)
helicoid = analyze_minimal(assets / "helicoid.obj")
p.add_mesh(minimal_to_pyvista(helicoid), scalars="normal_turn", preference="point", cmap="magma_r",
           scalar_bar_args={"title": "normal turn (deg)", "color": "black"})
p.add_text("helicoid: the turn an H = 0 congruence needs", font_size=10, color="black")
if out:
    p.screenshot(f"{out}/vertices_and_minimal_surfaces.png")
p.close()
