"""
Curvature of a mesh in a few lines
==================================

Analyse a scan with the defaults (jet-fit vertex normals, optimised towards a discrete normal
congruence) and colour it by the mean curvature H of each face (Eq. 13). Signs are the paper's:
with outward normals a sphere has H = -1/R, so convex parts of the bunny are blue, saddle-shaped
and concave parts red.
"""

import os
from pathlib import Path

import congviz

mesh = Path(__file__).resolve().parents[1] / "assets" / "bunny.obj"
result = congviz.analyze(mesh)  # version 2 normality (Eq. 7*), jet-fit initial normals
print(f"{result.mesh.n_faces} faces: c = {result.residual_c:.3g}, {result.iterations} iterations, "
      f"median beta {result.summary()['beta_median']:.2f} deg")

poly = result.to_pyvista()  # a pyvista.PolyData with H, K, k1, k2, beta, residual, dir1, dir2
print(poly.cell_data.keys())

out = os.environ.get("CONGVIZ_EXAMPLES_OUT")  # the tests and docs/examples set this
congviz.plot(result, show="H", camera="iso", screenshot=out and f"{out}/curvature_of_a_mesh.png")
