"""The 3D viewport: a pyvistaqt ``QtInteractor`` drawing the scene of :mod:`congviz.scene.mesh`.

All VTK calls of the app are here and run on the GUI thread only. Updates are incremental: an
object whose dataset and style did not change is left alone, and a change of the colour range
only retunes the surface's lookup table (cheap while dragging the histogram handles).
"""

from __future__ import annotations

import numpy as np
import pyvista as pv
from pyvistaqt import QtInteractor

from congviz.scene.mesh import SURFACE_NAME, SceneOptions, build_scene, mesh_polydata, set_camera

VIEWS = (("iso", "Isometric"), ("xy", "+Z (top)"), ("-xy", "−Z (bottom)"), ("xz", "−Y (front)"),
         ("-xz", "+Y (back)"), ("yz", "+X (right)"), ("-yz", "−X (left)"))


def _signature(data, style: dict) -> tuple:
    items = []
    for k, v in sorted(style.items()):
        if isinstance(v, np.ndarray):
            v = ("array", id(v))
        elif isinstance(v, dict):
            v = tuple(sorted(v.items()))
        elif isinstance(v, list):
            v = tuple(v)
        items.append((k, v))
    return id(data), tuple(items)


class Viewport:
    """Owns the ``QtInteractor`` (``self.plotter``, a Qt widget) and what is drawn in it."""

    def __init__(self, parent=None):
        self.plotter = QtInteractor(parent, auto_update=False)
        self.widget = self.plotter
        self.plotter.set_background("white")
        self.plotter.add_axes()
        self._sigs: dict[str, tuple] = {}
        self._cache: dict = {}
        self._mesh_only = None
        self.closed = False

    # ------------------------------------------------------------------ drawing
    def clear(self) -> None:
        for name in list(self._sigs):
            self.plotter.remove_actor(name, render=False)
        self._remove_scalar_bars()
        self._sigs.clear()

    def _remove_scalar_bars(self) -> None:
        for title in list(self.plotter.scalar_bars.keys()):
            self.plotter.remove_scalar_bar(title, render=False)

    def show_mesh(self, mesh, reset_camera: bool = True) -> None:
        """The bare mesh, before its analysis is ready (the first frame of a big mesh)."""
        if self.closed:
            return
        self.clear()
        self._cache.clear()
        self._mesh_only = mesh
        self.plotter.add_mesh(mesh_polydata(mesh), name=SURFACE_NAME, color="lightgray", reset_camera=False)
        self._sigs[SURFACE_NAME] = ("bare", id(mesh))
        if reset_camera:
            set_camera(self.plotter, "iso", render=False)
        self.plotter.render()

    def show_analysis(self, analysis, options: SceneOptions, lines=None, *, reset_camera: bool = False) -> dict:
        """Draw ``analysis`` with ``options``; returns the scene (name → (dataset, style))."""
        if self.closed:
            return {}
        scene = build_scene(analysis, options, lines, cache=self._cache)
        for name in list(self._sigs):
            if name not in scene:
                # hide rather than remove: toggling an overlay back on is then free
                actor = self.plotter.actors.get(name)
                if actor is not None and name != SURFACE_NAME:
                    actor.SetVisibility(False)
                else:
                    self.plotter.remove_actor(name, render=False)
                    del self._sigs[name]
        for name, (data, style) in scene.items():
            sig = _signature(data, style)
            old = self._sigs.get(name)
            if old == sig:
                actor = self.plotter.actors.get(name)
                if actor is not None and not actor.GetVisibility():
                    actor.SetVisibility(True)
                continue
            if name == SURFACE_NAME and old is not None and self._only_clim_differs(old, sig):
                actor = self.plotter.actors.get(SURFACE_NAME)
                if actor is not None:
                    actor.mapper.scalar_range = tuple(style["clim"])
                    self._sigs[name] = sig
                    continue
            if name == SURFACE_NAME:
                self._remove_scalar_bars()
            self.plotter.add_mesh(data, name=name, render=False, **style)
            self._sigs[name] = sig
        self._mesh_only = None
        if reset_camera:
            set_camera(self.plotter, "iso", render=False)
        self.plotter.render()
        return scene

    def visible(self, name: str) -> bool:
        """Whether the object ``name`` (surface, edges, normals, crosses, lines, offset) is drawn."""
        actor = self.plotter.actors.get(name)
        return actor is not None and bool(actor.GetVisibility())

    @staticmethod
    def _only_clim_differs(a: tuple, b: tuple) -> bool:
        if a[0] != b[0] or len(a) != 2 or len(b) != 2:
            return False
        da, db = dict(a[1]), dict(b[1])
        if da.keys() != db.keys():
            return False
        return all(da[k] == db[k] for k in da if k != "clim")

    def surface_dataset(self) -> pv.PolyData | None:
        hit = self._cache.get(SURFACE_NAME)
        return None if hit is None else hit[2]

    # ------------------------------------------------------------------ camera
    def view(self, name: str) -> None:
        set_camera(self.plotter, name)

    def reset_camera(self) -> None:
        self.plotter.reset_camera(render=False)
        self.plotter.render()

    def camera_position(self):
        return self.plotter.camera_position

    def close(self) -> None:
        """Release the VTK render window (call before the Qt widget goes away)."""
        if self.closed:
            return
        self.closed = True
        self._cache.clear()
        self._sigs.clear()
        self.plotter.close()  # finalizes the VTK render window while its GL context is alive
        # pyvistaqt connects Python slots to the GL context's destroyed/aboutToBeDestroyed
        # signals; when Qt later deletes the widget those slots can run on freed slot proxies
        # (a segfault seen when several windows come and go). The render window is finalized,
        # so nothing is left for them to do: disconnect them and drop the context wrappers now.
        ctx = getattr(self.plotter, "_ctx", None)
        if ctx is not None:
            for sig in (ctx.destroyed, ctx.aboutToBeDestroyed):
                try:
                    sig.disconnect()
                except (TypeError, RuntimeError):
                    pass
            forget = getattr(self.plotter, "_forget_context", None)
            if forget is not None:
                forget()
