"""congviz: vertex normals, discrete normal congruences and face curvatures of triangle meshes.

Implements Sun, Jiang, Wallner, Pottmann, *Vertex Normals and Face Curvatures of Triangle
Meshes*. The geometry core (:mod:`congviz.core`) is pure numpy/scipy; the scene layer
(:mod:`congviz.scene`) builds PyVista objects; :mod:`congviz.app` is the PyQt5 viewer.

The top-level names are imported lazily so that ``import congviz`` stays cheap.
"""

__version__ = "0.1.0"

_LAZY = {
    "Analysis": "congviz.core.analysis",
    "AnalysisError": "congviz.core.analysis",
    "AnalysisSettings": "congviz.core.analysis",
    "analyze": "congviz.core.analysis",
    "MeshError": "congviz.core.io",
    "load_mesh": "congviz.core.io",
    "TriMesh": "congviz.core.mesh",
    "plot": "congviz.scene.plot",
}

__all__ = [*_LAZY, "__version__"]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'congviz' has no attribute {name!r}")


def __dir__():
    return sorted({*globals(), *__all__})
