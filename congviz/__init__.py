"""congviz: vertex normals, discrete normal congruences and face curvatures of triangle meshes.

Implements Sun, Jiang, Wallner, Pottmann, *Vertex Normals and Face Curvatures of Triangle
Meshes*. The geometry core (:mod:`congviz.core`) is pure numpy/scipy; the scene layer
(:mod:`congviz.scene`) builds PyVista objects; :mod:`congviz.app` is the PyQt5 viewer.
"""

__version__ = "0.1.0"

from congviz.core.analysis import Analysis, AnalysisSettings, analyze  # noqa: E402
from congviz.core.io import MeshError, load_mesh  # noqa: E402
from congviz.core.mesh import TriMesh  # noqa: E402

__all__ = ["Analysis", "AnalysisSettings", "MeshError", "TriMesh", "analyze", "load_mesh", "__version__"]
