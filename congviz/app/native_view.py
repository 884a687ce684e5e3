"""A PyVista plotter in a *native* child window (VTK's own ``QVTKRenderWindowInteractor`` on a
``QWidget``), for the face lab.

pyvistaqt's ``QtInteractor`` is a ``QOpenGLWidget``: VTK renders into an offscreen framebuffer that
Qt then blits and composes, with every other widget of the top-level window, into one OpenGL
surface. On software OpenGL (llvmpipe) that compose is a copy of every pixel of the whole window
per frame, and it is most of the cost of a drag frame in the lab. Here VTK renders straight into an
X11 child window of the viewport's size and swaps it itself; the rest of the window is painted by
Qt's raster backing store only when its widgets change.

:class:`NativeViewport` is a :class:`pyvista.BasePlotter` (``add_mesh``, ``add_sphere_widget``,
``screenshot``, the camera, ...) with the slice of pyvistaqt's ``QtInteractor`` API the lab uses
(``render``, ``close``, ``ren_win``/``render_window``, ``iren``). Its ``render()`` renders now (no
deferred signal). :func:`make_viewport` picks it where native child windows work (X11) and falls
back to pyvistaqt's ``QtInteractor`` elsewhere (Wayland, macOS, Windows, offscreen Qt platforms).
"""

from __future__ import annotations

import contextlib
import importlib
import os
import sys

import pyvista as pv
import qtpy
import vtkmodules.qt
from pyvista.plotting.plotter import BasePlotter
from pyvista.plotting.render_window_interactor import RenderWindowInteractor
from pyvistaqt import QtInteractor
from qtpy.QtWidgets import QApplication


def native_supported() -> bool:
    """True where the lab can use a native VTK child window: Qt on the xcb platform (X11) on Linux,
    and not disabled by ``CONGVIZ_LAB_VIEWPORT=qt``."""
    if os.environ.get("CONGVIZ_LAB_VIEWPORT", "").lower() in ("qt", "pyvistaqt"):
        return False
    if not sys.platform.startswith("linux"):
        return False
    app = QApplication.instance()
    return app is not None and app.platformName() == "xcb"


@contextlib.contextmanager
def _no_base_init():
    """Qt's cooperative ``__init__`` chain would call ``BasePlotter.__init__()`` with no arguments
    from inside ``QWidget.__init__``; make that call a no-op while the Qt half is built."""
    orig = BasePlotter.__init__
    BasePlotter.__init__ = lambda *a, **k: None
    try:
        yield
    finally:
        BasePlotter.__init__ = orig


def _ignore(*_args, **_kwargs) -> None:
    return None


class _ClosedInteractor:
    """What a closed :class:`NativeViewport` forwards Qt's events to: the methods VTK's
    ``QVTKRenderWindowInteractor`` calls on its interactor, all doing nothing."""

    AddObserver = CharEvent = ConfigureEvent = EnterEvent = KeyPressEvent = KeyReleaseEvent = _ignore
    LeaveEvent = LeftButtonPressEvent = LeftButtonReleaseEvent = MiddleButtonPressEvent = _ignore
    MiddleButtonReleaseEvent = MouseMoveEvent = MouseWheelBackwardEvent = MouseWheelForwardEvent = _ignore
    Render = RightButtonPressEvent = RightButtonReleaseEvent = SetEventInformation = _ignore
    SetRenderWindow = SetSize = TimerEvent = _ignore

    def GetRenderWindow(self):  # noqa: N802 - VTK's name
        return None


def _qvtk_module():
    """VTK's ``QVTKRenderWindowInteractor`` module on qtpy's Qt binding. VTK picks its binding once,
    at import: the first of PySide6, PyQt6, PyQt5, ... already in ``sys.modules``. In a process
    where PySide6 has merely been imported (a test's ``importorskip``) while qtpy runs PyQt5, its
    widget would be a PySide6 ``QWidget`` with a PyQt5 parent: a ``TypeError``."""
    vtkmodules.qt.PyQtImpl = qtpy.API_NAME
    mod = importlib.import_module("vtkmodules.qt.QVTKRenderWindowInteractor")
    if mod.PyQtImpl != qtpy.API_NAME:  # imported earlier on another binding
        mod = importlib.reload(mod)
    return mod


def _native_class():
    qvtk_module = _qvtk_module()

    if qvtk_module.QVTKRWIBase != "QWidget":  # pragma: no cover - someone changed VTK's default
        raise ImportError("VTK's QVTKRenderWindowInteractor is not a native QWidget here")
    Base = qvtk_module.QVTKRenderWindowInteractor

    class NativeViewport(Base, BasePlotter):
        """A :class:`pyvista.BasePlotter` drawing into VTK's native-window Qt widget."""

        def __init__(self, parent=None, multi_samples: int = 0, **kwargs):
            with _no_base_init():
                Base.__init__(self, parent)
            BasePlotter.__init__(self, **kwargs)
            self.interactor = self
            rw = self.GetRenderWindow()
            try:
                self.render_window = rw
            except AttributeError:  # pyvista < 0.50: read-only property, the attribute is ren_win
                self.ren_win = rw
            rw.SetMultiSamples(int(multi_samples))
            for r in self.renderers:
                r.view_isometric()
                rw.AddRenderer(r)
            self.background_color = pv.global_theme.background
            self._off_screen = False
            self.iren = RenderWindowInteractor(self, interactor=rw.GetInteractor())
            self.iren.interactor.RemoveObservers("MouseMoveEvent")
            self.iren.initialize()
            self.enable_trackball_style()
            self._observers = {}
            self.iren.add_observer("KeyPressEvent", self.key_press_event)
            self.reset_key_events()
            self._first_time = False  # BasePlotter.render renders only after this
            self._closed = False

        def render(self) -> None:
            """Render now (VTK draws and swaps the native window itself)."""
            if self._closed or not self.isVisible():
                return
            self._rendered = True
            BasePlotter.render(self)

        def paintEvent(self, ev) -> None:  # noqa: N802 - Qt API
            if not self._closed:
                super().paintEvent(ev)

        def resizeEvent(self, ev) -> None:  # noqa: N802 - Qt API
            if not self._closed:
                super().resizeEvent(ev)

        def close(self) -> None:
            """Finalize the plotter and the render window, then close the widget. Qt may still send
            the widget events (enter/leave, a last paint, a timer) until it is deleted: from here on
            they reach a stand-in that does nothing, never the finalized VTK objects."""
            if getattr(self, "_closed", True):
                return
            self._closed = True
            self._Timer.stop()
            rw = self._RenderWindow
            BasePlotter.close(self)
            if rw is not None:
                rw.Finalize()
            self._Iren = _ClosedInteractor()
            Base.close(self)  # (its closeEvent finalizes the render window again: harmless)
            self._RenderWindow = None
            self.deleteLater()

        def closeEvent(self, ev) -> None:  # noqa: N802 - Qt API
            if self._RenderWindow is not None:
                super().closeEvent(ev)

    return NativeViewport


def make_viewport(parent=None, native: bool | None = None):
    """The lab's viewport: a :class:`NativeViewport` where :func:`native_supported` (or when
    ``native`` is True), else pyvistaqt's ``QtInteractor`` (no multisampling either way)."""
    if native is None:
        native = native_supported()
    if native:
        return _native_class()(parent)
    view = QtInteractor(parent, auto_update=False, off_screen=False)
    # no multisampling: on software OpenGL (llvmpipe) it multiplies the cost of every frame
    view.ren_win.SetMultiSamples(0)
    return view


__all__ = ["make_viewport", "native_supported"]
