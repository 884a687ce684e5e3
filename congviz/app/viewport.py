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

Progressive frames: on a software renderer one frame of a big surface costs
~0.7 ms of CPU per 1000 faces (150-200 ms at 225k faces on llvmpipe), longer than the 100 ms the
window may stop reacting. A viewport made with ``progressive=True`` (the main window's) therefore
draws the frames it is asked for with :meth:`Viewport.render_soon` or ``show_analysis`` (a new
result, another quantity, colour map or range) in passes of at most :data:`PASS_FACES` faces, one
per turn of the event loop. The first pass clears the frame; each later one adds its piece of the
surface to the same colour and depth buffers (no erase); a final pass draws the rest (overlays,
colour bar, axes) and shows the frame. VTK's ``SwapBuffers`` is off before it, so the screen keeps
the last complete frame meanwhile. Each pass ends with ``glFinish`` (``WaitForCompletion``):
llvmpipe rasterises lazily, and without it every piece would be rasterised in the final pass.
The pieces are contiguous ranges of the faces (the mesh's own order, which keeps the rasteriser's
vertex cache warm) sharing the surface's points, normals, property and lookup table, so the
finished frame is the one a single render draws (tested pixel for pixel). Any other render while
the passes run (the user turning the view, a screenshot) draws the whole scene at once, and the
remaining passes are dropped; a camera moved between passes starts them over.
"""

from __future__ import annotations

import os

import numpy as np
from pyvistaqt import QtInteractor

from congviz.scene.mesh import SURFACE_NAME, SceneOptions, build_scene, mesh_polydata, set_camera

VIEWS = (("iso", "Isometric"), ("xy", "+Z (top)"), ("-xy", "−Z (bottom)"), ("xz", "−Y (front)"),
         ("-xz", "+Y (back)"), ("yz", "+X (right)"), ("-yz", "−X (left)"))


#: Substrings of the OpenGL renderer string of software rasterisers.
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "software rasterizer", "swiftshader")
ANTIALIASING_MODES = ("auto", "msaa", "fxaa", "none")
#: Above this many faces the automatic FXAA is switched off (see the module docstring).
BIG_MESH_FACES = 100_000
#: :meth:`Viewport.render_soon` renders after this delay (ms): a timer, not a posted event, so the
#: widget repaints queued by the slot that asked for the frame are handled (and input can be) first.
RENDER_DELAY_MS = 1
#: A progressive frame (see the module docstring) draws at most this many faces per pass ...
PASS_FACES = 20_000
#: ... when the surface has more than this many faces (fewer: one render).
PROGRESSIVE_FACES = 2 * PASS_FACES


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
        #: draw the frames of :meth:`render_soon` in passes on a software renderer (module docstring);
        #: ``CONGVIZ_PROGRESSIVE=0`` switches it off
        self.progressive = bool(progressive) and os.environ.get("CONGVIZ_PROGRESSIVE", "1") != "0"
        self._pieces = None  # (surface dataset, [piece actors]) of the progressive passes
        self._passes = None  # the progressive frame being drawn (a dict), or None
        self._renders = 0  # renders of the render window (started), to see a render not ours
        #: (pass count, faces per pass) of the last progressive frame started (for tests and benchmarks)
        self.last_passes: tuple[int, int] | None = None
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
        #: the axis pointing up in the isometric view (``congviz.scene.mesh.UP_AXES``)
        self.up = "z"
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
        self.plotter.ren_win.AddObserver("StartEvent", self._on_render_start)

    # ------------------------------------------------------------------ drawing
    def _choose_antialiasing(self) -> None:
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
        self._drop_pieces()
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
        self._choose_antialiasing()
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
        if self._progressive_ok():
            self._start_passes()
            return
        if getattr(self, "_render_pending", False):
            return
        self._render_pending = True
        from qtpy.QtCore import QTimer

        QTimer.singleShot(RENDER_DELAY_MS, self._render_now)

    def _render_now(self) -> None:
        self._render_pending = False
        if not self.closed:
            self.plotter.render()

    # ------------------------------------------------------------------ progressive frames
    @property
    def drawing(self) -> bool:
        """Whether a progressive frame is being drawn (its last pass not yet rendered)."""
        return self._passes is not None

    def _on_render_start(self, obj=None, event=None) -> None:
        self._renders += 1

    def _surface_data(self):
        """The surface actor's dataset (pyvista feeds it through a producer algorithm), or ``None``."""
        actor = self.plotter.actors.get(SURFACE_NAME)
        mapper = actor.GetMapper() if actor is not None else None
        if mapper is None:
            return None
        data = getattr(mapper, "dataset", None)
        if data is None and mapper.GetNumberOfInputConnections(0):
            data = mapper.GetInputDataObject(0, 0)
        return data if data is not None and data.IsA("vtkPolyData") else None

    def _surface_faces(self) -> int:
        data = self._surface_data()
        return 0 if data is None else int(data.GetNumberOfCells())

    def _progressive_ok(self) -> bool:
        """Passes only help a software renderer (no MSAA; FXAA is fine: the main renderer filters
        the whole finished frame in the final pass, the pieces included) with a big, opaque, visible
        surface in a shown widget."""
        if not self.progressive or self.closed or self.antialiasing in (None, "msaa"):
            return False
        actor = self.plotter.actors.get(SURFACE_NAME)
        if actor is None or not actor.GetVisibility() or self.surface_opacity != 1.0:
            return False
        if not self.plotter.isVisible() or self.plotter.ren_win.GetMultiSamples() > 0:
            return False
        return self._surface_faces() > PROGRESSIVE_FACES

    def _piece_plan(self):
        """The pieces of the current surface (contiguous face ranges; ``None`` if it is not a plain
        triangle mesh). Their actors are built lazily, one in each pass (:meth:`_piece`)."""
        from vtkmodules.util.numpy_support import vtk_to_numpy

        data = self._surface_data()
        if data is None:
            return None
        if self._pieces is not None and self._pieces["data"] is data:
            return self._pieces
        self._drop_pieces()
        n = int(data.GetNumberOfCells())
        polys = data.GetPolys()
        if polys is None or polys.GetNumberOfCells() != n or n == 0:
            return None
        offs = vtk_to_numpy(polys.GetOffsetsArray())
        if not np.all(np.diff(offs) == 3):
            return None
        k = -(-n // PASS_FACES)
        bounds = np.linspace(0, n, k + 1).round().astype(np.int64)
        self._pieces = {"data": data, "bounds": bounds, "actors": [None] * k, "renderers": [None] * k}
        return self._pieces

    def _piece(self, plan: dict, k: int):
        """Piece ``k``'s actor, set up to look exactly like the surface actor as it is now (its
        property, lookup table, scalar range and colour array); built on first use."""
        from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkRenderingCore import (
            VTK_SCALAR_MODE_USE_CELL_DATA,
            VTK_SCALAR_MODE_USE_CELL_FIELD_DATA,
            vtkActor,
            vtkPolyDataMapper,
        )

        data = plan["data"]
        actor = plan["actors"][k]
        if actor is None:
            a, b = int(plan["bounds"][k]), int(plan["bounds"][k + 1])
            n = int(data.GetNumberOfCells())
            tri = vtk_to_numpy(data.GetPolys().GetConnectivityArray()).reshape(-1, 3)
            piece = vtkPolyData()
            piece.SetPoints(data.GetPoints())  # shared, not copied
            piece.GetPointData().ShallowCopy(data.GetPointData())
            cells = vtkCellArray()
            cells.SetData(numpy_to_vtkIdTypeArray(np.arange(0, 3 * (b - a) + 1, 3, dtype=np.int64), deep=True),
                          numpy_to_vtkIdTypeArray(np.ascontiguousarray(tri[a:b], dtype=np.int64).ravel(), deep=True))
            piece.SetPolys(cells)
            cd = data.GetCellData()
            for i in range(cd.GetNumberOfArrays()):
                arr = cd.GetArray(i)
                if arr is None or arr.GetNumberOfTuples() != n:
                    continue
                sub = numpy_to_vtk(np.ascontiguousarray(vtk_to_numpy(arr)[a:b]), deep=True)
                sub.SetName(arr.GetName())
                piece.GetCellData().AddArray(sub)
            mapper = vtkPolyDataMapper()
            mapper.SetInputData(piece)
            actor = vtkActor()
            actor.SetMapper(mapper)
            actor.SetPickable(False)
            plan["actors"][k] = actor
            plan["renderers"][k] = self._piece_renderer(actor)
        surf = self.plotter.actors[SURFACE_NAME]
        sm, m = surf.GetMapper(), actor.GetMapper()
        active = data.GetCellData().GetScalars()
        name = sm.GetArrayName() or (active.GetName() if active is not None else "") or ""
        if actor.GetProperty() is not surf.GetProperty():
            actor.SetProperty(surf.GetProperty())
        if sm.GetLookupTable() is not m.GetLookupTable():
            m.SetLookupTable(sm.GetLookupTable())
        m.SetScalarVisibility(sm.GetScalarVisibility())
        m.SetScalarRange(sm.GetScalarRange())
        m.SetUseLookupTableScalarRange(sm.GetUseLookupTableScalarRange())
        m.SetColorMode(sm.GetColorMode())
        m.SetInterpolateScalarsBeforeMapping(sm.GetInterpolateScalarsBeforeMapping())
        m.SetResolveCoincidentTopology(sm.GetResolveCoincidentTopology())
        if sm.GetScalarMode() in (VTK_SCALAR_MODE_USE_CELL_DATA, VTK_SCALAR_MODE_USE_CELL_FIELD_DATA) and name:
            m.SetScalarModeToUseCellFieldData()
        else:
            m.SetScalarMode(sm.GetScalarMode())
        if name and m.GetArrayName() != name:
            m.SelectColorArray(name)
        return actor

    def _piece_renderer(self, actor):
        """A renderer of its own for one piece: drawn only in that piece's pass (``Draw`` off
        otherwise), with the main renderer's camera, lights and viewport. Nothing in the scene is
        hidden or shown for a pass: a prop's visibility is part of its modification time, and a
        changed actor re-uploads its buffers (and a colour bar lays its labels out again)."""
        from vtkmodules.vtkRenderingCore import vtkRenderer

        main = self.plotter.renderer
        ren = vtkRenderer()
        ren.SetLayer(main.GetLayer())
        ren.SetViewport(main.GetViewport())
        ren.SetActiveCamera(main.GetActiveCamera())
        ren.SetAutomaticLightCreation(False)
        ren.SetLightFollowCamera(main.GetLightFollowCamera())
        ren.SetTwoSidedLighting(main.GetTwoSidedLighting())
        lights = main.GetLights()
        for i in range(lights.GetNumberOfItems()):
            ren.AddLight(lights.GetItemAsObject(i))
        ren.SetBackground(main.GetBackground())
        ren.SetBackground2(main.GetBackground2())
        ren.SetGradientBackground(main.GetGradientBackground())
        ren.SetInteractive(False)  # the interactor's style keeps working on the main renderer
        ren.SetDraw(False)
        ren.AddActor(actor)
        self.plotter.ren_win.AddRenderer(ren)
        return ren

    def _drop_pieces(self) -> None:
        if self._pieces is not None:
            rw = self.plotter.ren_win
            for ren in self._pieces["renderers"]:
                if ren is not None and rw is not None:
                    ren.RemoveAllViewProps()
                    rw.RemoveRenderer(ren)
            self._pieces = None

    def _start_passes(self) -> None:
        """Draw the scene as it is now progressively, from the first pass (in the next turn)."""
        from qtpy.QtCore import QTimer

        gen = (self._passes or {}).get("gen", 0) + 1
        self._passes = {"gen": gen, "next": 0, "renders": self._renders, "camera": None}
        QTimer.singleShot(RENDER_DELAY_MS, lambda: self._next_pass(gen))

    def _next_pass(self, gen: int) -> None:
        """One pass of the progressive frame ``gen``: piece ``k`` of the surface, or (after the
        last piece) the rest of the scene and the frame shown; then the next one is scheduled."""
        from qtpy.QtCore import QTimer

        st = self._passes
        if st is None or st["gen"] != gen:
            return  # superseded by a newer frame, or dropped
        if self.closed:
            self._passes = None
            return
        if self._renders != st["renders"]:
            self._passes = None  # another render drew the whole scene meanwhile
            return
        plan = self._piece_plan() if self._progressive_ok() else None
        if plan is None:
            self._passes = None
            self.plotter.render()
            return
        cam = self._camera().GetMTime()
        if st["next"] > 0 and cam != st["camera"]:
            st["next"] = 0  # the camera moved between passes: the earlier pieces are stale
        k = st["next"]
        n = len(plan["actors"])
        self.last_passes = (n + 1, int(plan["bounds"][1] - plan["bounds"][0]))
        if k < n:
            self._piece(plan, k)
        self._render_pass(plan, k)
        st["renders"], st["camera"] = self._renders, cam
        if k >= n:
            self._passes = None
            return
        st["next"] = k + 1
        QTimer.singleShot(RENDER_DELAY_MS, lambda: self._next_pass(gen))

    def _render_pass(self, plan: dict, k: int) -> None:
        """Pass ``k``: piece ``k``'s renderer alone, into the kept colour and depth buffers (cleared
        by the first pass), not shown; ``k`` = the number of pieces: the final pass, the main
        renderer (everything but the surface) and the other renderers (the axes), and the frame shown."""
        ren = self.plotter.renderer
        rw = self.plotter.ren_win
        n = len(plan["actors"])
        last = k >= n
        mine = set(map(id, (r for r in plan["renderers"] if r is not None)))
        rens = rw.GetRenderers()
        others = [(r, r.GetDraw()) for r in (rens.GetItemAsObject(i) for i in range(rens.GetNumberOfItems()))
                  if id(r) not in mine]
        surf = self.plotter.actors.get(SURFACE_NAME)
        piece_ren = None if last else plan["renderers"][k]
        try:
            if last:
                ren.SetErase(False)
                if surf is not None:
                    surf.SetVisibility(False)  # drawn by the pieces (re-uploaded by its next full render)
            else:
                for r, _d in others:
                    r.SetDraw(False)
                piece_ren.SetErase(k == 0)
                piece_ren.SetDraw(True)
            rw.SetSwapBuffers(last)
            self.plotter.render()
            if not last:
                rw.WaitForCompletion()  # rasterise this piece now, not all of them in the last pass
        finally:
            if piece_ren is not None:
                piece_ren.SetDraw(False)
            if last and surf is not None:
                surf.SetVisibility(True)
            for r, d in others:
                r.SetDraw(d)
            ren.SetErase(True)
            rw.SetSwapBuffers(True)

    def show_analysis(self, analysis, options: SceneOptions, lines=None, *, reset_camera: bool = False,
                      render: bool = True) -> dict:
        """Draw ``analysis`` with ``options``; returns the scene (name → (dataset, style)).
        ``render=False``: the caller renders later (:meth:`render_soon`); a big surface of a
        progressive viewport is drawn in passes from the next turn of the event loop on."""
        if self.closed:
            return {}
        self._choose_antialiasing()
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
            if self._progressive_ok():
                self._start_passes()  # a big surface on a software renderer: in passes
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
        from vtkmodules.vtkRenderingCore import vtkCellPicker  # not ``import vtk``: 2 s on first use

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
        self._passes = None
        self._pieces = None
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
