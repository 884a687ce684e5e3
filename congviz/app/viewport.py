"""The 3D viewport: a pyvistaqt ``QtInteractor`` drawing the scene of :mod:`congviz.scene.mesh`.

All VTK calls of the app are here and run on the GUI thread only. Updates are incremental: an
object whose dataset and style did not change is left alone, and a change of the colour range
only retunes the surface's lookup table (cheap while dragging the histogram handles).

Anti-aliasing: multisampling (VTK's default, 4 samples) triples the cost of a frame on software
OpenGL (Mesa llvmpipe: 120 ms instead of 40 ms for a 100k-face torus at 1000×800), so on a
software renderer the viewport uses FXAA instead (50 ms). ``CONGVIZ_ANTIALIASING=msaa|fxaa|none``
overrides the choice.

Big meshes (more than :data:`BIG_MESH_FACES` faces) are drawn without FXAA on a software renderer:
their triangles are about a pixel wide, so FXAA's pass (15-20 ms of a ~100 ms llvmpipe frame at
225k faces) smooths little, and every event-loop block stays shorter.

A viewport made with ``progressive=True`` (the main window's) draws the frames it is asked for with
:meth:`Viewport.render_soon` or ``show_analysis`` in passes on a software renderer: see
:mod:`congviz.app.progressive`.
"""

from __future__ import annotations

import os

import numpy as np
from pyvistaqt import QtInteractor
from qtpy.QtCore import QTimer
from vtkmodules.vtkRenderingCore import vtkCellPicker

from congviz.app.progressive import RENDER_DELAY_MS, ProgressiveFrames
from congviz.scene.mesh import SURFACE_NAME, SceneOptions, build_scene, mesh_polydata, set_camera
from congviz.scene.up import DEFAULT_UP

VIEWS = (("iso", "Isometric"), ("xy", "+Z (top)"), ("-xy", "−Z (bottom)"), ("xz", "−Y (front)"),
         ("-xz", "+Y (back)"), ("yz", "+X (right)"), ("-yz", "−X (left)"))


#: Substrings of the OpenGL renderer string of software rasterisers.
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer", "swiftshader")
ANTIALIASING_MODES = ("auto", "msaa", "fxaa", "none")
#: Above this many faces the automatic FXAA is switched off (see the module docstring).
BIG_MESH_FACES = 100_000


def choose_antialiasing(capabilities: str, requested: str = "auto") -> str:
    """``"msaa"`` on a GPU, ``"fxaa"`` on a software renderer, or ``requested`` if not ``"auto"``."""
    requested = (requested or "auto").lower()
    if requested not in ANTIALIASING_MODES:
        raise ValueError(f"CONGVIZ_ANTIALIASING must be one of {', '.join(ANTIALIASING_MODES)}, not {requested!r}")
    if requested != "auto":
        return requested
    caps = (capabilities or "").lower()
    return "fxaa" if any(s in caps for s in SOFTWARE_RENDERERS) else "msaa"


def _signature(data, style: dict) -> tuple:
    """Identity of what is drawn (by ``id``). The viewport keeps the objects alive next to their
    signature (``_keepalive``): a freed object's ``id`` can be reused by a new one, and an
    unchanged-looking signature would then skip the redraw."""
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

    def __init__(self, parent=None, progressive: bool = False):
        self.plotter = QtInteractor(parent, auto_update=False, off_screen=False)  # never the global pv.OFF_SCREEN
        #: the passes of big frames on a software renderer (:mod:`congviz.app.progressive`)
        self.frames = ProgressiveFrames(self.plotter, progressive, self._frames_allowed)
        self.widget = self.plotter
        self.plotter.set_background("white")
        self.plotter.add_axes()
        self._sigs: dict[str, tuple] = {}
        self._cache: dict = {}
        self._mesh_only = None
        self._extra: dict[str, tuple] = {}  # inspector objects: name -> signature
        self._keepalive: dict[str, tuple] = {}  # name -> (data, style) behind each signature
        self.surface_opacity = 1.0
        self.closed = False
        #: the axis pointing up in the isometric view (:data:`congviz.scene.up.UP_AXES`)
        self.up = DEFAULT_UP
        #: ``"msaa"``, ``"fxaa"`` or ``"none"`` once chosen (before the first frame), else ``None``
        self.antialiasing: str | None = None
        #: whether FXAA is on now (off for big meshes when it was chosen automatically)
        self.fxaa_on = False
        self._aa_auto = True
        #: the OpenGL renderer string (e.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"``), once known
        self.renderer_name = ""
        #: ``callback(face)`` for every face picked by a click (press and release without a drag)
        self.pick_callbacks: list = []
        #: ``callback()`` after every camera interaction (compare mode keeps the views in sync)
        self.interaction_callbacks: list = []
        self._press = None
        iren = self.plotter.iren
        iren.add_observer("LeftButtonPressEvent", self._on_press)
        iren.add_observer("LeftButtonReleaseEvent", self._on_release)
        for ev in ("InteractionEvent", "EndInteractionEvent"):
            iren.add_observer(ev, self._on_interaction)

    # ------------------------------------------------------------------ drawing
    def init_antialiasing(self) -> None:
        """Pick the anti-aliasing for this OpenGL context (once, before the first frame)."""
        if self.antialiasing is not None:
            return
        requested = os.environ.get("CONGVIZ_ANTIALIASING", "auto")
        try:
            caps = self.plotter.ren_win.ReportCapabilities() or ""
            mode = choose_antialiasing(caps, requested)
        except ValueError:
            caps, mode = "", "msaa"  # a bad override: keep VTK's default rather than fail to draw
        for line in caps.splitlines():
            if "renderer string" in line.lower():
                self.renderer_name = line.split(":", 1)[1].strip()
        ren_win = self.plotter.ren_win
        if mode in ("fxaa", "none"):
            ren_win.SetMultiSamples(0)
        if mode == "fxaa":
            self.plotter.renderer.enable_anti_aliasing("fxaa")
            self.fxaa_on = True
        self.antialiasing = mode
        self._aa_auto = (requested or "auto").lower() == "auto"

    def _fit_antialiasing(self, n_faces: int) -> None:
        """Automatic FXAA off above :data:`BIG_MESH_FACES` faces, back on below."""
        if self.antialiasing != "fxaa" or not self._aa_auto:
            return
        want = n_faces <= BIG_MESH_FACES
        if want != self.fxaa_on:
            if want:
                self.plotter.renderer.enable_anti_aliasing("fxaa")
            else:
                self.plotter.renderer.disable_anti_aliasing()
            self.fxaa_on = want

    def clear(self) -> None:
        self.frames.drop()
        for name in list(self._sigs):
            self.plotter.remove_actor(name, render=False)
        self._remove_scalar_bars()
        self._sigs.clear()
        self._keepalive = {k: v for k, v in self._keepalive.items() if k[0] != "scene"}
        self.show_extra({}, render=False)

    def show_extra(self, scene: dict, render: bool = True) -> None:
        """Objects drawn on top of the analysis (the inspector's): replaces the previous ones."""
        if self.closed:
            return
        for name in list(self._extra):
            if name not in scene:
                self.plotter.remove_actor(name, render=False)
                del self._extra[name]
                self._keepalive.pop(("extra", name), None)
        for name, (data, style) in scene.items():
            sig = _signature(data, style)
            if self._extra.get(name) != sig:
                self.plotter.add_mesh(data, name=name, render=False, **style)
                self._extra[name] = sig
                self._keepalive[("extra", name)] = (data, style)
        if render:
            self.plotter.render()

    def set_surface_opacity(self, opacity: float, render: bool = True) -> None:
        """Opacity of the analysed surface (the inspector's see-through mode); kept across redraws."""
        self.surface_opacity = float(opacity)
        actor = self.plotter.actors.get(SURFACE_NAME)
        if actor is not None and actor.GetProperty().GetOpacity() != self.surface_opacity:
            actor.GetProperty().SetOpacity(self.surface_opacity)
            if render:
                self.plotter.render()

    def extra_names(self) -> list[str]:
        return list(self._extra)

    def _remove_scalar_bars(self) -> None:
        for title in list(self.plotter.scalar_bars.keys()):
            self.plotter.remove_scalar_bar(title, render=False)

    def show_mesh(self, mesh, reset_camera: bool = True, render: bool = True, preview=None) -> None:
        """The bare mesh, before its analysis is ready (the first frame of a big mesh), or its
        coarser ``preview`` (``PolyData``, :func:`~congviz.scene.mesh.preview_polydata`).
        ``render=False``: the caller renders later (:meth:`render_soon`)."""
        if self.closed:
            return
        self.init_antialiasing()
        self._fit_antialiasing(mesh.n_faces)
        self.clear()
        self._cache.clear()
        self._mesh_only = mesh
        data = preview if preview is not None else mesh_polydata(mesh)
        self.plotter.add_mesh(data, name=SURFACE_NAME, color="lightgray", reset_camera=False, render=False)
        self._sigs[SURFACE_NAME] = ("bare", id(mesh))
        self._keepalive[("scene", SURFACE_NAME)] = (mesh, None)
        if reset_camera:
            set_camera(self.plotter, "iso", render=False, up=self.up)
            self._camera_is_set()
        if render:
            self.plotter.render()

    def render_soon(self) -> None:
        """Render in the next turn of the event loop (once, however often it is asked): a big mesh's
        frame is then not added to the block of the slot that built the scene. A big surface on a
        software renderer is drawn in passes, one per turn (progressive, see the module docstring)."""
        if self.frames.applies():
            self.frames.start()
            return
        if getattr(self, "_render_pending", False):
            return
        self._render_pending = True
        QTimer.singleShot(RENDER_DELAY_MS, self._render_now)

    def _render_now(self) -> None:
        self._render_pending = False
        if not self.closed:
            self.plotter.render()

    # ------------------------------------------------------------------ progressive frames
    def _frames_allowed(self) -> bool:
        """Whether this viewport's state lets :attr:`frames` draw in passes: open, anti-aliasing
        chosen and not MSAA, an opaque surface."""
        return not self.closed and self.antialiasing not in (None, "msaa") and self.surface_opacity == 1.0

    @property
    def progressive(self) -> bool:
        """Whether big frames are drawn in passes (``CONGVIZ_PROGRESSIVE=0``: never)."""
        return self.frames.enabled

    @progressive.setter
    def progressive(self, on: bool) -> None:
        self.frames.enabled = bool(on)

    @property
    def drawing(self) -> bool:
        """Whether a progressive frame is being drawn (its last pass not yet rendered)."""
        return self.frames.drawing

    @property
    def last_passes(self) -> tuple[int, int] | None:
        """(pass count, faces per pass) of the last progressive frame started."""
        return self.frames.last_passes

    def show_analysis(self, analysis, options: SceneOptions, lines=None, *, reset_camera: bool = False,
                      render: bool = True) -> dict:
        """Draw ``analysis`` with ``options``; returns the scene (name → (dataset, style)).
        ``render=False``: the caller renders later (:meth:`render_soon`); a big surface of a
        progressive viewport is drawn in passes from the next turn of the event loop on."""
        if self.closed:
            return {}
        self.init_antialiasing()
        self._fit_antialiasing(analysis.mesh.n_faces)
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
                    self._keepalive.pop(("scene", name), None)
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
                    self._keepalive[("scene", name)] = (data, style)
                    continue
            if name == SURFACE_NAME:
                self._remove_scalar_bars()
            self.plotter.add_mesh(data, name=name, render=False, **style)
            self._sigs[name] = sig
            self._keepalive[("scene", name)] = (data, style)
        self._mesh_only = None
        if self.surface_opacity != 1.0:
            self.set_surface_opacity(self.surface_opacity, render=False)
        if reset_camera:
            set_camera(self.plotter, "iso", render=False, up=self.up)
            self._camera_is_set()
        if render:
            if self.frames.applies():
                self.frames.start()  # a big surface on a software renderer: in passes
            else:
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

    # ------------------------------------------------------------------ picking
    def _event_position(self) -> tuple[int, int]:
        return tuple(self.plotter.iren.interactor.GetEventPosition())

    def _on_press(self, obj, event) -> None:
        self._press = self._event_position()

    def _on_release(self, obj, event) -> None:
        start, self._press = self._press, None
        x, y = self._event_position()
        if start is None or abs(x - start[0]) > 3 or abs(y - start[1]) > 3:
            return  # a drag (camera rotation), not a click
        face = self.pick_face(x, y)
        if face is not None:
            for cb in list(self.pick_callbacks):
                cb(face)

    def pick_face(self, x: int, y: int) -> int | None:
        """The face of the surface under the VTK display position ``(x, y)`` (origin bottom left)."""
        actor = self.plotter.actors.get(SURFACE_NAME)
        if actor is None or self.closed or not actor.GetVisibility():
            return None
        picker = vtkCellPicker()
        picker.SetTolerance(0.0005)
        picker.PickFromListOn()
        picker.AddPickList(actor)
        if not picker.Pick(float(x), float(y), 0.0, self.plotter.renderer):
            return None
        cell = int(picker.GetCellId())
        return cell if cell >= 0 else None

    def display_position(self, point) -> tuple[float, float]:
        """VTK display coordinates (origin bottom left, device pixels) of a world point."""
        r = self.plotter.renderer
        r.SetWorldPoint(float(point[0]), float(point[1]), float(point[2]), 1.0)
        r.WorldToDisplay()
        x, y, _ = r.GetDisplayPoint()
        return float(x), float(y)

    def _on_interaction(self, obj, event) -> None:
        for cb in list(self.interaction_callbacks):
            cb()

    # ------------------------------------------------------------------ camera
    def view(self, name: str) -> None:
        set_camera(self.plotter, name, up=self.up)
        self._camera_is_set()

    def _camera(self):
        """The renderer's camera, as it is. (``Plotter.camera`` resets a camera pyvista has not
        marked as set to the bounds of everything drawn, the inspector's long lines included: just
        reading the camera for Copy camera, a session or compare mode then moved the view.)"""
        return self.plotter.renderer.GetActiveCamera()

    def _camera_is_set(self) -> None:
        self.plotter.renderer.camera_set = True

    def camera_state(self) -> dict:
        """The camera as plain numbers (sessions, copy/paste)."""
        cam = self._camera()
        return {"position": [float(x) for x in cam.GetPosition()],
                "focal_point": [float(x) for x in cam.GetFocalPoint()],
                "view_up": [float(x) for x in cam.GetViewUp()],
                "view_angle": float(cam.GetViewAngle()),
                "parallel_projection": bool(cam.GetParallelProjection()),
                "parallel_scale": float(cam.GetParallelScale())}

    def set_camera_state(self, state: dict, render: bool = True) -> None:
        cam = self._camera()
        cam.SetPosition(*state["position"])
        cam.SetFocalPoint(*state["focal_point"])
        cam.SetViewUp(*state["view_up"])
        if "view_angle" in state:
            cam.SetViewAngle(float(state["view_angle"]))
        if "parallel_projection" in state:
            cam.SetParallelProjection(bool(state["parallel_projection"]))
        if "parallel_scale" in state:
            cam.SetParallelScale(float(state["parallel_scale"]))
        cam.OrthogonalizeViewUp()
        self.plotter.renderer.camera_set = True
        self.plotter.renderer.ResetCameraClippingRange()
        if render:
            self.plotter.render()

    def zoom_to(self, view: dict, render: bool = True) -> None:
        """Camera at ``view`` (``position``, ``focal_point``, ``view_up``; see ``inspector.face_view``)."""
        self.set_camera_state({k: [float(x) for x in view[k]] for k in ("position", "focal_point", "view_up")},
                              render=render)

    def view_direction(self) -> np.ndarray:
        """Unit vector from the focal point towards the camera."""
        cam = self._camera()
        d = np.asarray(cam.GetPosition()) - np.asarray(cam.GetFocalPoint())
        return d / max(float(np.linalg.norm(d)), 1e-300)

    def screenshot(self) -> np.ndarray:
        """The viewport as it is on screen (H×W×3 uint8)."""
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(None, return_img=True))

    def reset_camera(self) -> None:
        self.plotter.renderer.reset_camera(render=False)  # Plotter.reset_camera would render
        self._camera_is_set()
        self.plotter.render()

    def camera_position(self):
        return self.plotter.camera_position

    def close(self) -> None:
        """Release the VTK render window (call before the Qt widget goes away)."""
        if self.closed:
            return
        self.closed = True
        self.frames.close()
        self._cache.clear()
        self._sigs.clear()
        self._extra.clear()
        self._keepalive.clear()
        self.pick_callbacks.clear()
        self.interaction_callbacks.clear()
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
