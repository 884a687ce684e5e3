"""Mesh-first call forms for the core's public functions (like trimesh's ``f(mesh, ...)``).

The numerical functions take ``(vertices, faces, ...)`` arrays (the kernels and the tests use that
form); :func:`mesh_first` lets the same function be called as ``f(mesh, ...)`` with a
:class:`~congviz.core.mesh.TriMesh` (or anything with ``vertices`` and ``faces``, e.g. a
``trimesh.Trimesh``), and fills keyword arguments the function can take from the mesh's cached
combinatorics (``edges=mesh.edges``) so that they are not recomputed::

    face_curvatures(mesh, normals, version=2)      # ≡ face_curvatures(mesh.vertices, mesh.faces, normals, 2)
    optimize_normals(mesh, e0, regularization=1e-3)
"""

from __future__ import annotations

import functools

import numpy as np

from congviz.core.mesh import TriMesh


def _is_mesh(x) -> bool:
    return not isinstance(x, np.ndarray) and hasattr(x, "vertices") and hasattr(x, "faces")


def mesh_first(fn=None, *, fill: dict[str, str] | None = None):
    """Decorate ``fn(vertices, faces, *args, **kw)`` so that ``fn(mesh, *args, **kw)`` works too.

    ``fill`` maps keyword arguments of ``fn`` to attributes of a :class:`~congviz.core.mesh.TriMesh`
    (e.g. ``{"edges": "edges"}``); they are passed from the mesh when the caller gives none (or
    ``None``). Only a ``TriMesh`` fills them (another mesh type's attributes may mean other things).
    """

    def decorate(f):
        @functools.wraps(f)
        def wrapper(*args, **kwargs):
            if args and _is_mesh(args[0]):
                mesh, rest = args[0], args[1:]
                if isinstance(mesh, TriMesh):
                    for name, attr in (fill or {}).items():
                        if kwargs.get(name) is None:
                            kwargs[name] = getattr(mesh, attr)
                return f(np.asarray(mesh.vertices), np.asarray(mesh.faces), *rest, **kwargs)
            return f(*args, **kwargs)

        wrapper.__doc__ = (f.__doc__ or "").rstrip() + (
            "\n\n    Also callable mesh-first, ``" + f.__name__ + "(mesh, ...)`` with a ``TriMesh`` in place of "
            "``vertices, faces`` (:func:`congviz.core.signatures.mesh_first`).\n")
        wrapper.mesh_first = True
        return wrapper

    return decorate(fn) if fn is not None else decorate
