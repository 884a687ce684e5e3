"""
Normality versions compared
===========================

The three discrete normality conditions of the paper — version 1 (Eq. 7, the barycenter line),
version 2 (Eq. 7*, the normal line) and version 3 (Eq. 11, per edge) — on an ellipsoid with
semi-axes 1, 0.75, 0.5, whose exact curvatures are known. Each panel shows the error of H against
the true value at the face barycenters, on one shared colour range.
"""

import os
from dataclasses import replace
from pathlib import Path

import pyvista as pv

import congviz
from congviz.core.surfaces import ellipsoid, relative_rms_error

mesh = Path(__file__).resolve().parents[1] / "assets" / "ellipsoid.obj"
results = {v: congviz.analyze(mesh, normality=v, exact_normality=True) for v in (1, 2, 3)}  # the paper's set-up
surface = ellipsoid(1.0, 0.75, 0.5)
H_true, _ = surface.curvature(surface.project(results[2].mesh.face_barycenters))

plotter = pv.Plotter(shape=(1, 3), off_screen=pv.OFF_SCREEN, window_size=[1500, 560], border=False)
plotter.set_background("white")
for column, (v, r) in enumerate(results.items()):
    error = relative_rms_error(r.H, H_true)
    print(f"version {v}: c = {r.residual_c:.3g}, H error {100 * error:.2f} %, "
          f"max beta {r.beta.max():.2f} deg")
    shown = replace(r, curvatures=replace(r.curvatures, H=r.H - H_true))  # colour by the error of H
    plotter.subplot(0, column)
    congviz.plot(shown, show="H", plotter=plotter, clim=(-0.05, 0.05), camera="iso",
                 colorbar=column == 2, colorbar_title="H - H_true", axes=False,
                 title=f"version {v}: {100 * error:.2f} % RMS")
plotter.link_views()

out = os.environ.get("CONGVIZ_EXAMPLES_OUT")
plotter.show(screenshot=out and f"{out}/normality_versions.png")
