"""
Noisy data repaired
===================

Fig. 11 of the paper: a cylinder (radius 0.5, so H = -1 with outward normals) whose vertices and
normals are perturbed (0.1 mean edge lengths, 0.1 rad). Eq. 13 on the noisy normals alone is
useless; optimising the normals with the vertices fixed helps; moving the vertices too with the
``denoise`` weights (and the boundary normals free, since they are noisy as well) repairs it.
"""

import os
from pathlib import Path

import numpy as np
import pyvista as pv

import congviz
from congviz.core.io import load_mesh
from congviz.core.noise import add_noise

clean, _ = load_mesh(Path(__file__).resolve().parents[1] / "assets" / "cylinder.obj")
noisy, _ = add_noise(clean, vertex_sigma=0.1, normal_sigma=0.1, seed=11)  # normals kept as "file" normals

runs = {
    "noisy normals, Eq. 13": congviz.analyze(noisy, normals="file", max_iterations=0, patch="face"),
    "normals optimised": congviz.analyze(noisy, normals="file", free_boundary=True),
    "vertices and normals (denoise)": congviz.analyze(noisy, normals="file", move_vertices=True,
                                                      weights="denoise", free_boundary=True),
}
plotter = pv.Plotter(shape=(1, 3), off_screen=pv.OFF_SCREEN, window_size=[1500, 600], border=False)
plotter.set_background("white")
for column, (label, r) in enumerate(runs.items()):
    error = np.sqrt(np.mean((r.H + 1.0) ** 2))  # RMS error against the exact H = -1
    print(f"{label:32s} H RMS error {100 * error:6.1f} %")
    plotter.subplot(0, column)
    congviz.plot(r, show="H", plotter=plotter, clim=(-2.0, 0.0), camera="xz", axes=False,
                 colorbar=column == 2, title=f"{label}\nH error {100 * error:.0f} %")
plotter.link_views()

out = os.environ.get("CONGVIZ_EXAMPLES_OUT")
plotter.show(screenshot=out and f"{out}/noisy_data_repaired.png")
