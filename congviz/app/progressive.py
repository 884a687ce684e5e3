"""Progressive frames: a big surface drawn in passes on a software OpenGL renderer.

On a software renderer one frame of a big surface costs ~0.7 ms of CPU per 1000 faces (150-200 ms
at 225k faces on Mesa llvmpipe), longer than the 100 ms the window may stop reacting.
:class:`ProgressiveFrames` therefore draws the frames the viewport asks for (a new result, another
quantity, colour map or range) in passes of at most :data:`PASS_FACES` faces, one per turn of the
event loop. The first pass clears the frame; each later one adds its piece of the surface to the
same colour and depth buffers (no erase); a final pass draws the rest (overlays, colour bar, axes)
and shows the frame. VTK's ``SwapBuffers`` is off before it, so the screen keeps the last complete
frame meanwhile. Each pass ends with ``glFinish`` (``WaitForCompletion``): llvmpipe rasterises
lazily, and without it every piece would be rasterised in the final pass.

The pieces are contiguous ranges of the faces (the mesh's own order, which keeps the rasteriser's
vertex cache warm) sharing the surface's points, normals, property and lookup table, so the
finished frame is the one a single render draws. Any other render while the passes run (the user
turning the view, a screenshot) draws the whole scene at once, and the remaining passes are
dropped; a camera moved between passes starts them over.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np
from qtpy.QtCore import QTimer
from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
from vtkmodules.vtkRenderingCore import (
    VTK_SCALAR_MODE_USE_CELL_DATA,
    VTK_SCALAR_MODE_USE_CELL_FIELD_DATA,
    vtkActor,
    vtkPolyDataMapper,
    vtkRenderer,
)

from congviz.scene.mesh import SURFACE_NAME

#: A pass is scheduled after this delay (ms): a timer, not a posted event, so the widget repaints
#: queued by the slot that asked for the frame are handled (and input can be) first.
RENDER_DELAY_MS = 1
#: A progressive frame draws at most this many faces per pass ...
PASS_FACES = 20_000
#: ... when the surface has more than this many faces (fewer: one render).
PROGRESSIVE_FACES = 2 * PASS_FACES


class ProgressiveFrames:
    """The passes of a plotter's progressive frames (see the module docstring).

    ``allowed()`` says whether the owner's state permits passes now (not closed, no multisampling,
    an opaque surface); ``enabled=False`` (or ``CONGVIZ_PROGRESSIVE=0``) switches them off.
    """

    def __init__(self, plotter, enabled: bool, allowed: Callable[[], bool]):
        self.plotter = plotter
        #: draw frames in passes when they apply (:meth:`applies`)
        self.enabled = bool(enabled) and os.environ.get("CONGVIZ_PROGRESSIVE", "1") != "0"
        self._allowed = allowed
        self._pieces = None  # the pieces of the current surface (a dict, see _piece_plan), or None
        self._passes = None  # the frame being drawn (a dict), or None
        #: renders of the render window started (a render that is not a pass ends the passes)
        self.renders = 0
        #: (pass count, faces per pass) of the last progressive frame started
        self.last_passes: tuple[int, int] | None = None
        plotter.ren_win.AddObserver("StartEvent", self._on_render_start)

    # ------------------------------------------------------------------ state
    @property
    def drawing(self) -> bool:
        """Whether a progressive frame is being drawn (its last pass not yet rendered)."""
        return self._passes is not None

    @property
    def next_pass(self) -> int | None:
        """The index of the next pass of the frame being drawn (``None``: none is)."""
        return None if self._passes is None else int(self._passes["next"])

    @property
    def piece_renderers(self) -> list:
        """The renderers of the current surface's pieces (``None`` for a piece not built yet)."""
        return [] if self._pieces is None else list(self._pieces["renderers"])

    def _on_render_start(self, obj=None, event=None) -> None:
        self.renders += 1

    def applies(self) -> bool:
        """Passes only help a software renderer (no MSAA; FXAA is fine: the main renderer filters
        the whole finished frame in the final pass, the pieces included) with a big, opaque, visible
        surface in a shown widget."""
        if not self.enabled or not self._allowed():
            return False
        actor = self.plotter.actors.get(SURFACE_NAME)
        if actor is None or not actor.GetVisibility():
            return False
        if not self.plotter.isVisible() or self.plotter.ren_win.GetMultiSamples() > 0:
            return False
        return self._surface_faces() > PROGRESSIVE_FACES

    # ------------------------------------------------------------------ the surface and its pieces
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

    def _piece_plan(self):
        """The pieces of the current surface (contiguous face ranges; ``None`` if it is not a plain
        triangle mesh). Their actors are built lazily, one in each pass (:meth:`_piece`)."""
        data = self._surface_data()
        if data is None:
            return None
        if self._pieces is not None and self._pieces["data"] is data:
            return self._pieces
        self.drop()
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

    def drop(self) -> None:
        """Forget the pieces (their renderers leave the render window)."""
        if self._pieces is not None:
            rw = self.plotter.ren_win
            for ren in self._pieces["renderers"]:
                if ren is not None and rw is not None:
                    ren.RemoveAllViewProps()
                    rw.RemoveRenderer(ren)
            self._pieces = None

    def close(self) -> None:
        """No more passes (the render window is going away)."""
        self._passes = None
        self._pieces = None

    # ------------------------------------------------------------------ the passes
    def start(self) -> None:
        """Draw the scene as it is now progressively, from the first pass (in the next turn)."""
        gen = (self._passes or {}).get("gen", 0) + 1
        self._passes = {"gen": gen, "next": 0, "renders": self.renders, "camera": None}
        QTimer.singleShot(RENDER_DELAY_MS, lambda: self._next_pass(gen))

    def _next_pass(self, gen: int) -> None:
        """One pass of the progressive frame ``gen``: piece ``k`` of the surface, or (after the
        last piece) the rest of the scene and the frame shown; then the next one is scheduled."""
        st = self._passes
        if st is None or st["gen"] != gen:
            return  # superseded by a newer frame, or dropped (also by :meth:`close`)
        if self.renders != st["renders"]:
            self._passes = None  # another render drew the whole scene meanwhile
            return
        plan = self._piece_plan() if self.applies() else None
        if plan is None:
            self._passes = None
            self.plotter.render()
            return
        cam = self.plotter.renderer.GetActiveCamera().GetMTime()
        if st["next"] > 0 and cam != st["camera"]:
            st["next"] = 0  # the camera moved between passes: the earlier pieces are stale
        k = st["next"]
        n = len(plan["actors"])
        self.last_passes = (n + 1, int(plan["bounds"][1] - plan["bounds"][0]))
        if k < n:
            self._piece(plan, k)
        self._render_pass(plan, k)
        st["renders"], st["camera"] = self.renders, cam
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
