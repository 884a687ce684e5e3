import subprocess
import sys


def _fresh(code: str) -> str:
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    return r.stdout.strip().splitlines()[-1]


def test_the_lean_scipy_sparse_import_restores_numpy_and_leaves_its_submodules_importable():
    out = _fresh(
        "import numpy as np; before = (list(np.__all__), sorted(dir(np))); "
        "import congviz.core.mesh, sys; assert 'scipy.sparse' in sys.modules; "
        "assert (list(np.__all__), sorted(dir(np))) == before; "
        "assert 'numpy.testing' not in sys.modules; "
        "import numpy.testing; np.random.default_rng(0).normal(); "
        "import scipy.sparse as sp; print(sp.eye(3).tocsr() @ np.ones(3))")
    assert out == "[1. 1. 1.]"


def test_the_lean_scipy_sparse_import_does_nothing_once_scipy_is_imported():
    out = _fresh(
        "import sys, scipy.sparse; loaded = set(sys.modules); "
        "import congviz.core.scipy_sparse; "
        "print(sorted(set(sys.modules) - loaded - {'congviz', 'congviz.core', 'congviz.core.scipy_sparse'}))")
    assert out == "[]"


def test_the_lean_scipy_sparse_import_restores_numpy_when_the_import_fails():
    out = _fresh(
        "import sys, numpy as np; before = list(np.__all__); sys.modules['scipy.sparse'] = None\n"
        "try:\n    import congviz.core.mesh\n"
        "except ImportError:\n    print(np.__all__ == before and 'f2py' in dir(np))")
    assert out == "True"
