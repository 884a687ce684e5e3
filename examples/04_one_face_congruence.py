"""
One face's congruence geometry
==============================

The lines ``a_i + λ e_i`` through the corners of one face of a torus span a discrete line
congruence. Its focal points lie at the distances 1/k1 and 1/k2 from the face (Prop. 4.2), and
where the congruence is normal the principal trihedron exists (Sect. 3). ``face_geometry``
computes all of it; the app's inspector draws it with the same ``face_geometry_scene``.
"""

import os
from pathlib import Path

import numpy as np
import pyvista as pv

import congviz
from congviz.core.focal import face_geometry
from congviz.scene.focal import face_geometry_scene

result = congviz.analyze(Path(__file__).resolve().parents[1] / "assets" / "torus.obj")  # R = 1, r = 0.4
face = int(result.mesh.face_barycenters[:, 0].argmax())  # on the outer equator: k1 = -1/1.4, k2 = -1/0.4
fg = face_geometry(result.mesh.vertices, result.mesh.faces, result.normals, face)
print(f"face {face}: H = {fg.H:.4f}, K = {fg.K:.4f}, k1 = {fg.k1:.4f}, k2 = {fg.k2:.4f}")
fd = fg.focal_distances
print(f"focal distances (Prop. 4.2): 1/k = {np.round(fd['expected'], 4)}, measured {np.round(fd['measured'], 4)}")

# the normal line, the principal directions and the planes P_lambda spanned by a_i + lambda e_i,
# and the focal points (on the tube's core circle and on the torus' axis), drawn larger
scene = face_geometry_scene(fg, extent=1.6, include=("face", "planes_P", "normal_line", "principal_directions"))
for k, (_lam, point) in enumerate(fg.focal_points):
    if point is not None:
        scene[f"focal point {k}"] = (pv.Sphere(radius=0.04, center=point), {"color": "red"})
out = os.environ.get("CONGVIZ_EXAMPLES_OUT")
congviz.plot(result, show="K", extra=scene, surface_opacity=0.3, camera=[(2.6, -2.8, 2.4), (0.7, 0.0, 0.0), (0, 0, 1)],
             title=f"face {face}: its normal line and focal points at 1/k1, 1/k2",
             screenshot=out and f"{out}/one_face_congruence.png")
