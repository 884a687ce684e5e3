"""``congviz.plot``: one call from a result (or a file) to a picture, in a notebook, a script or a window.

    import congviz
    congviz.plot("assets/torus.obj", show="K", lines="principal")       # analyse, then draw
    congviz.plot(result, show="beta", screenshot="beta.png")            # an Analysis
    congviz.plot("result.npz")                                          # a saved analyze --out

The picture is drawn by the app's scene code (:func:`congviz.scene.render.draw_analysis`:
:func:`congviz.scene.mesh.build_scene`, colour maps, ranges, overlays, camera presets), so it
looks like the app's viewport and ``congviz render``. Where it goes:

* in a Jupyter notebook, through PyVista's notebook backends: interactive (trame) when
  ``congviz[jupyter]`` is installed, else a static image; ``jupyter_backend`` chooses;
* off screen (``pyvista.OFF_SCREEN``, ``off_screen=True``, or no display): the image as an array;
* otherwise an interactive VTK window;
* into a given ``plotter`` (e.g. one subplot of a grid): drawn there, not shown.
"""

from __future__ import annotations

import importlib.util
import math
import os
import sys
from pathlib import Path

import numpy as np
import pyvista as pv

from congviz.core.analysis import Analysis, analyze
from congviz.core.atomic import atomic_write
from congviz.core.mesh import TriMesh
from congviz.scene.mesh import SceneOptions
from congviz.scene.render import draw_analysis, write_png

DEFAULT_SIZE = (1024, 768)


def as_analysis(result_or_path, **analysis_options):
    """An :class:`~congviz.core.analysis.Analysis` from an analysis, a ``TriMesh``, a result ``.npz``
    or a mesh file (the last two analysed with ``analysis_options``, the keywords of ``analyze``)."""
    if isinstance(result_or_path, Analysis):
        if analysis_options:
            raise TypeError(f"analysis options {sorted(analysis_options)} given with a finished analysis")
        return result_or_path
    if isinstance(result_or_path, TriMesh) or (hasattr(result_or_path, "vertices")
                                                and hasattr(result_or_path, "faces")):
        return analyze(result_or_path, **analysis_options)
    if not isinstance(result_or_path, (str, os.PathLike)):
        raise TypeError(f"expected an Analysis, a mesh (TriMesh, trimesh.Trimesh) or the path of a mesh or "
                        f"result file, got {type(result_or_path).__name__}")
    path = Path(result_or_path)
    if path.suffix.lower() == ".npz" and not analysis_options:
        return Analysis.load(path)
    return analyze(path, **analysis_options)


def _checked_clim(clim):
    """``clim`` as ``(low, high)`` floats, finite, low below high; ``ValueError`` (one line) otherwise."""
    if clim is None:
        return None
    try:
        lo, hi = (float(x) for x in clim)
    except (TypeError, ValueError):
        raise ValueError(f"clim must be (low, high), got {clim!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"clim must be two finite numbers with low < high, got {clim!r}")
    return lo, hi


def in_notebook() -> bool:
    """True inside a Jupyter (IPython kernel) session."""
    shell = sys.modules.get("IPython")
    if shell is None:
        return False
    ip = shell.get_ipython() if hasattr(shell, "get_ipython") else None
    return ip is not None and "IPKernelApp" in getattr(ip, "config", {})


def trame_available() -> bool:
    """Whether PyVista's interactive notebook backend can run (``pip install 'congviz[jupyter]'``)."""
    return all(importlib.util.find_spec(m) is not None for m in ("trame", "trame_vtk", "trame_vuetify"))


def notebook_backend(requested: str | None = None) -> str:
    """The PyVista ``jupyter_backend``: ``requested``, else ``"trame"`` when available, else ``"static"``."""
    if requested is not None:
        return requested
    return "trame" if trame_available() else "static"


def _has_display() -> bool:
    return sys.platform in ("win32", "darwin") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def plot(result_or_path, show: str = "H", lines=None, *, plotter: pv.Plotter | None = None,
         size=DEFAULT_SIZE, clim=None, camera=None, up: str | None = None, edges: bool = False, normals: bool = False,
         crosses: bool = False, cmap: str | None = None, colorbar: bool = True, colorbar_title: str | None = None,
         axes: bool = True, title: str | None = None, extra: dict | None = None, surface_opacity: float = 1.0,
         screenshot=None, notebook: bool | None = None, jupyter_backend: str | None = None,
         off_screen: bool | None = None, return_plotter: bool = False, **analysis_options):
    """Draw one face quantity (``show``: H, K, k1, k2, beta, residual, asymmetry) of an analysis.

    ``result_or_path``: see :func:`as_analysis` (``analysis_options`` such as ``normality=1`` go to
    ``analyze``). ``lines``: ``"principal"``, ``"asymptotic"`` or traced ``Polylines``. ``clim``,
    ``camera`` (``"iso"``, ``"xy"``, ``"-yz"``, ... or a camera position), ``up`` (``None``: the
    mesh file's axis, +Z for a mesh made in memory), ``edges``,
    ``normals``, ``crosses``, ``cmap``, ``colorbar``, ``axes``, ``title`` as in ``congviz render``;
    ``extra``: further ``{name: (dataset, add_mesh kwargs)}`` objects (e.g.
    :func:`congviz.scene.focal.face_geometry_scene`), ``surface_opacity`` the surface's opacity.
    ``screenshot``: also write a PNG there (atomically).

    Returns the plotter when ``plotter`` is given or ``return_plotter`` is set (not shown); in a
    notebook what PyVista's backend returns (a trame widget, or a PIL image for ``"static"``);
    off screen the image (``H×W×3`` array); after an interactive window closes, ``None``.
    """
    clim = _checked_clim(clim)
    analysis = as_analysis(result_or_path, **analysis_options)
    opt = SceneOptions(show=show, clim=clim, cmap=cmap,
                       edges=edges, normals=normals, crosses=crosses, colorbar=colorbar,
                       colorbar_title=colorbar_title)
    if plotter is not None:
        draw_analysis(plotter, analysis, opt, lines, extra=extra, surface_opacity=surface_opacity, axes=axes,
                      title=title, camera=camera, up=up, render=False)
        return plotter
    notebook = in_notebook() if notebook is None else bool(notebook)
    if off_screen is None:
        off_screen = bool(pv.OFF_SCREEN) or notebook or not _has_display()  # notebooks render off screen
    pl = pv.Plotter(off_screen=off_screen, notebook=notebook, window_size=[int(size[0]), int(size[1])])
    pl.set_background("white")
    draw_analysis(pl, analysis, opt, lines, extra=extra, surface_opacity=surface_opacity, axes=axes, title=title,
                  camera=camera, up=up, render=False)
    if return_plotter:
        return pl
    if notebook:
        backend = notebook_backend(jupyter_backend)
        shown = pl.show(jupyter_backend=backend, return_viewer=True)
        if screenshot is not None:
            _save(screenshot, pl.last_image if pl.last_image is not None else pl.screenshot(None, return_img=True))
        if backend == "static":  # the image is taken: free the render window (PyVista keeps notebook ones open)
            pl.close()
        return shown
    if off_screen:
        try:
            img = pl.screenshot(None, return_img=True)
        finally:
            pl.close()
        if screenshot is not None:
            _save(screenshot, img)
        return img
    pl.show(auto_close=False)  # an interactive window; the image is kept for the screenshot
    if screenshot is not None and pl.last_image is not None:
        _save(screenshot, pl.last_image)
    pl.close()
    return None


def save_image(path, img) -> Path:
    """Write an image array as a PNG through :func:`congviz.core.atomic.atomic_write`."""

    return atomic_write(path, lambda tmp: write_png(tmp, np.asarray(img)))


_save = save_image
