"""``scipy.sparse`` as ``sp``, first imported without the NumPy submodules it does not use.

The core's modules take it from here (``from congviz.core.scipy_sparse import sp``), so that the
first of them to be imported makes the import below.

SciPy (1.15 and later) builds an array-API view of NumPy when ``scipy.sparse`` is first imported:
``scipy._lib.array_api_compat.numpy`` copies every public NumPy attribute (``from numpy import *``
and ``getattr`` over ``dir(numpy)``), and so imports the submodules NumPy otherwise loads on first
use: ``numpy.testing`` (with ``importlib.metadata`` and ``email``), ``numpy.f2py``, ``numpy.ma``,
``numpy.random``, ``numpy.polynomial``. That is 60-80 ms of every command's start-up, a third of
the interpreter's imports, most of it for modules no command uses. :func:`import_scipy_sparse` makes that first
import with those submodules hidden from ``numpy.__all__`` and ``dir(numpy)`` and restores both
at once; the submodules stay importable (``numpy.random`` loads when it is first used), only SciPy's
array-API view of NumPy goes without them (SciPy uses them there for its own tests' assertions).
"""

from __future__ import annotations

import sys

#: NumPy submodules that NumPy loads on first attribute access and that the array-API view copies.
LAZY_NUMPY_SUBMODULES = frozenset(
    {"char", "ctypeslib", "f2py", "ma", "polynomial", "random", "rec", "strings", "testing", "typing"}
)


def import_scipy_sparse():
    """``scipy.sparse``, imported with :data:`LAZY_NUMPY_SUBMODULES` out of sight if SciPy is not
    imported yet; NumPy's ``__all__`` and ``__dir__`` are restored whatever the import raises."""
    if "scipy" in sys.modules:
        import scipy.sparse

        return scipy.sparse
    import numpy as np

    names, module_dir = np.__all__, np.__dict__.get("__dir__")
    if module_dir is None:  # a NumPy without a module __dir__: leave its import as it is
        import scipy.sparse

        return scipy.sparse

    def lean_dir():
        return [n for n in module_dir() if n not in LAZY_NUMPY_SUBMODULES]

    np.__all__ = [n for n in names if n not in LAZY_NUMPY_SUBMODULES]
    np.__dir__ = lean_dir
    try:
        import scipy.sparse
    finally:
        np.__all__ = names
        np.__dir__ = module_dir
    return scipy.sparse


sp = import_scipy_sparse()
