"""Mesh input and output: read a mesh file, validate it and repair it into a manifold :class:`TriMesh`.

By concern:

- :mod:`~congviz.core.io.readers`: :func:`load_mesh` — paths and bytes, the OBJ and OFF parsers
  (trimesh silently mangles awkward files: BOM, CR-only line ends, tabs, OBJ index 0, two-number
  ``v`` lines, OFF faces with more than four vertices), PLY/STL/GLB/GLTF through trimesh's public
  loaders (``process=False``);
- :mod:`~congviz.core.io.fast`: the common PLY layouts and binary STL read with numpy alone (no
  trimesh import, ~0.3 s of a command's start-up); everything else goes to trimesh;
- :mod:`~congviz.core.io.repair`: :func:`repair_mesh` — validation and the repairs (polygons
  triangulated, duplicate vertices merged, degenerate and duplicate faces removed, unreferenced
  vertices dropped, bow-ties split, winding fixed per component, closed components oriented
  outward); every tolerance is relative to the size of the mesh;
- :mod:`~congviz.core.io.triangulation`: ear clipping in each polygon's best-fit plane;
- :mod:`~congviz.core.io.writers`: :func:`write_obj` (atomic).

Rejections raise :class:`MeshError` (``str(err)`` is one line ``"<path>: <problem>"``); repairs are
announced as one-line warning strings and the loading goes on. Imports neither Qt nor VTK.
"""

from congviz.core.io.common import DEGENERATE_TOLERANCE, MERGE_TOLERANCE, SUPPORTED_EXTENSIONS, MeshError
from congviz.core.io.readers import load_mesh
from congviz.core.io.repair import repair_mesh
from congviz.core.io.writers import write_obj

__all__ = ["DEGENERATE_TOLERANCE", "MERGE_TOLERANCE", "SUPPORTED_EXTENSIONS", "MeshError", "load_mesh",
           "repair_mesh", "write_obj"]
