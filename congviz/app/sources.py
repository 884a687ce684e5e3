"""Where meshes come from: files and the bundled samples (numpy only, safe in the worker)."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from congviz.core import surfaces
from congviz.core.io import SUPPORTED_EXTENSIONS, MeshError, load_mesh
from congviz.core.mesh import TriMesh
from congviz.core.scale import drawing_problem


@dataclass(frozen=True)
class Source:
    """A mesh to open: a file (``path``) or a generated sample (``factory``).

    ``key`` identifies the mesh content for the result cache (a file's key includes its
    modification time and size, so an edited file is analysed again). ``up``: the axis the mesh is
    shown with, when it is the source's own (the generated surfaces are built around +Z); ``None``:
    the file's (:func:`congviz.scene.up.up_axis_for`).
    """

    key: tuple
    label: str
    path: str | None = None
    factory: Callable[[], TriMesh] | None = None
    up: str | None = None

    def load(self) -> tuple[TriMesh, list[str]]:
        """The mesh and the loader's warnings (runs in the worker thread)."""
        if self.factory is not None:
            mesh = self.factory()
            return TriMesh(mesh.vertices, mesh.faces, name=self.label), []
        mesh, warnings = load_mesh(self.path)
        problem = drawing_problem(mesh)  # the viewport would stay empty: say why instead
        if problem:
            raise MeshError(self.path, problem)
        return mesh, warnings


def file_source(path) -> Source:
    p = Path(path).expanduser()
    try:
        p = p.resolve()
        st = p.stat()
        stamp = (st.st_mtime_ns, st.st_size)
    except (OSError, RuntimeError):  # missing, unreadable, a symlink loop: the loader says which
        p = Path(os.path.abspath(p))
        stamp = (0, 0)
    return Source(key=("file", str(p), *stamp), label=p.name, path=str(p))


def _generated() -> dict[str, Callable[[], TriMesh]]:
    return {
        "torus (generated)": lambda: surfaces.torus_mesh(96, 48),
        "sphere (generated)": lambda: surfaces.icosphere_mesh(4),
        "ellipsoid (generated)": lambda: surfaces.ellipsoid_mesh(4),
        "cylinder, open (generated)": lambda: surfaces.cylinder_mesh(64, 32),
        "saddle, open (generated)": lambda: surfaces.saddle_mesh(40),
    }


def asset_dirs() -> list[Path]:
    """Folders searched for bundled sample meshes: ``congviz/assets`` and the repository's ``assets``."""
    here = Path(__file__).resolve().parent.parent
    dirs = [here / "assets", here.parent / "assets"]
    extra = os.environ.get("CONGVIZ_ASSETS")
    if extra:
        dirs.insert(0, Path(extra))
    return [d for d in dirs if d.is_dir()]


def sample_sources() -> list[Source]:
    """The Samples menu: bundled asset files (``*.obj``, ``*.ply``, ...) then generated surfaces."""
    out: list[Source] = []
    seen: set[str] = set()
    for d in asset_dirs():
        for p in sorted(d.iterdir()):
            if p.suffix.lower() in SUPPORTED_EXTENSIONS and p.is_file() and p.name not in seen:
                seen.add(p.name)
                out.append(file_source(p))
    for label, factory in _generated().items():
        out.append(Source(key=("sample", label), label=label, factory=factory, up="z"))
    return out


def default_sample() -> Source:
    """The mesh shown by ``congviz`` without arguments: a bundled torus if any, else the generated one."""
    samples = sample_sources()
    for s in samples:
        if s.path and "torus" in s.label.lower():
            return s
    return next(s for s in samples if s.factory is not None and s.label.startswith("torus"))
