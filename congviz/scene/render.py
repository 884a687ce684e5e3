"""Headless rendering of an :class:`~congviz.core.analysis.Analysis` to PNG (no X, no Qt).

Uses the app's scene code (:func:`congviz.scene.mesh.build_scene`) in an off-screen
``pyvista.Plotter``, so a scripted figure looks like the viewport::

    render_analysis(result, show="H", out="torus_H.png", size=(1200, 900), lines="principal")
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pyvista as pv

from congviz.core.atomic import atomic_write_encoded
from congviz.scene.mesh import SURFACE_NAME, SceneOptions, add_scene, build_scene, set_camera, trace_overlay_lines
from congviz.scene.up import analysis_up


def make_plotter(size=(1200, 900), background: str = "white") -> pv.Plotter:
    plotter = pv.Plotter(off_screen=True, window_size=[int(size[0]), int(size[1])])
    plotter.set_background(background)
    return plotter


def render_analysis(
    analysis,
    show: str = "H",
    out=None,
    size=(1200, 900),
    clim=None,
    camera=None,
    lines=None,
    *,
    options: SceneOptions | None = None,
    transparent: bool = False,
    background: str = "white",
    axes: bool = True,
    extra: dict | None = None,
    surface_opacity: float = 1.0,
    title: str | None = None,
    title_size: int = 12,
    up: str | None = None,
) -> np.ndarray:
    """Render ``analysis`` showing quantity ``show``; write ``out`` (PNG) when given.

    ``clim`` fixes the colour range (default: robust, symmetric for signed quantities);
    ``camera`` is None/"iso", a view name ("xy", "-xz", ...) or a camera position; ``lines`` is
    None, ``"principal"``/``"asymptotic"`` (traced here) or ready :class:`Polylines`.
    ``options`` gives the other overlays (edges, normals, crosses, offset); its ``show`` and
    ``clim`` are overridden by the arguments. ``extra`` are further objects (name → (dataset,
    style), e.g. the app's inspector objects) and ``surface_opacity`` the opacity of the surface;
    ``title`` is written at the top of the image; ``up`` is the axis pointing up in the isometric
    view (``None``: the mesh file's, :func:`congviz.scene.up.analysis_up`). Returns the image as an
    ``H×W×3`` (or ``×4``) array.
    """
    opt = options or SceneOptions()
    opt = SceneOptions(**{**opt.__dict__, "show": show, "clim": opt.clim if clim is None else tuple(clim)})
    plotter = make_plotter(size, background)
    try:
        draw_analysis(plotter, analysis, opt, lines, extra=extra, surface_opacity=surface_opacity, axes=axes,
                      title=title, title_size=title_size, camera=camera, up=up)
        img = plotter.screenshot(None, transparent_background=transparent, return_img=True)
    finally:
        plotter.close()
    if out is not None:
        write_png(out, img)
    return img


def draw_analysis(plotter: pv.Plotter, analysis, options: SceneOptions, lines=None, *, extra: dict | None = None,
                  surface_opacity: float = 1.0, axes: bool = True, title: str | None = None, title_size: int = 12,
                  camera=None, up: str | None = None, render: bool = True) -> dict:
    """Draw ``analysis`` into ``plotter`` (its active subplot): the scene of :func:`build_scene`, then
    ``extra`` objects, axes, a title and the camera (see :func:`render_analysis`). Returns the actors."""
    if isinstance(lines, str):
        lines = trace_overlay_lines(analysis, lines)
    actors = add_scene(plotter, build_scene(analysis, options, lines))
    if surface_opacity != 1.0:
        actors[SURFACE_NAME].GetProperty().SetOpacity(surface_opacity)
    if extra:
        actors.update(add_scene(plotter, extra))
    if axes:
        plotter.add_axes()
    if title:
        plotter.add_text(title, position="upper_edge", font_size=title_size, color="black", name="title")
    set_camera(plotter, camera, up=analysis_up(analysis) if up is None else up, render=render)
    return actors


def png_bytes(img: np.ndarray) -> bytes:
    """An ``H×W×3|4`` ``uint8`` image array encoded as PNG (in memory)."""
    import matplotlib.image as mpimg  # here: matplotlib (~0.3 s) loads with the first image written

    buf = io.BytesIO()
    mpimg.imsave(buf, np.ascontiguousarray(img), format="png")
    return buf.getvalue()


def write_png(path, img: np.ndarray) -> Path:
    """Write an ``H×W×3|4`` image array as a PNG, atomically (the old file survives any failure)."""
    return atomic_write_encoded(path, lambda: png_bytes(img))
