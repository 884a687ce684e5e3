"""The main window's camera: the view on screen (the single view, or compare mode's first view),
standard views, copy and paste, and the up axis each mesh opens with.

The up axis of a mesh: ``congviz view --up`` (:attr:`MainWindow.forced_up
<congviz.app.window.MainWindow.forced_up>`), else the user's choice for that file (View ▸ Up axis,
remembered by :class:`~congviz.app.settings.WindowPreferences`), else the sample's own, else the
file's (:func:`congviz.scene.up.up_axis_for`: +Y up, +Z for STL, or what the file declares).
"""

from __future__ import annotations

from qtpy.QtWidgets import QApplication

from congviz.app.sources import Source
from congviz.scene.session import SessionError, camera_from_text, camera_to_text
from congviz.scene.up import UP_AXES, UP_RULE, up_axis_for


class CameraControl:
    """The camera of the window ``win`` (``win.camera``)."""

    def __init__(self, win):
        self.win = win

    def _compare_view(self):
        """Compare mode's grid of views when it is on screen, else ``None``."""
        return self.win.compare_page.view if self.win.compare.showing else None

    def widget(self):
        """The Qt widget of the view on screen (compare mode: its first view)."""
        cv = self._compare_view()
        return cv.views[0].widget if cv is not None else self.win.viewport.widget

    def state(self) -> dict:
        """The camera of the view on screen as plain numbers (sessions, copy and paste)."""
        cv = self._compare_view()
        return cv.camera_state() if cv is not None else self.win.viewport.camera_state()

    def set_state(self, state: dict) -> None:
        cv = self._compare_view()
        if cv is not None:
            cv.set_camera_state(state)
        else:
            self.win.viewport.set_camera_state(state)

    def standard_view(self, name: str) -> None:
        """View ▸ Standard views (``"iso"`` with the up axis up)."""
        cv = self._compare_view()
        if cv is not None:
            cv.views[0].view(name)
            cv.render_all()
        else:
            self.win.viewport.view(name)

    def reset(self) -> None:
        self.standard_view("iso")

    def copy(self) -> str:
        """View ▸ Copy camera: the camera as text on the clipboard (and returned)."""
        text = camera_to_text(self.state())
        QApplication.clipboard().setText(text)
        self.win.statusBar().showMessage("camera copied", 3000)
        return text

    def paste(self, text: str | None = None) -> bool:
        """View ▸ Paste camera (``text``, default the clipboard); a bad text is an error line."""
        if text is None:
            text = QApplication.clipboard().text()
        try:
            state = camera_from_text(text)
        except SessionError as exc:
            self.win.report_error(str(exc))
            return False
        self.set_state(state)
        return True

    # ------------------------------------------------------------------ the up axis
    def up_axis(self) -> str:
        return self.win.viewport.up

    def set_up_axis(self, axis: str) -> None:
        """View ▸ Up axis: ``axis`` up in the isometric view, the camera reset to it, and remembered
        for the file open."""
        if axis not in UP_AXES:
            return
        self._apply_up(axis, "your choice for this file")
        if self.win.source is not None:
            self.win.prefs.remember_up(self.win.source.path, axis)
        self.reset()

    def open_with_up(self, source: Source) -> None:
        """The up axis ``source`` opens with (see the module docstring); the camera is reset to it
        when the mesh is first drawn."""
        win = self.win
        if win.forced_up is not None:
            axis, why = win.forced_up, "--up"
        elif win.prefs.up_choice(source.path) is not None:
            axis, why = win.prefs.up_choice(source.path), "your choice for this file"
        elif source.up is not None:
            axis, why = source.up, "the sample's axis"
        elif source.path:
            axis, why = up_axis_for(source.path)
        else:
            axis, why = self.up_axis(), "as before"
        self._apply_up(axis, why)

    def _apply_up(self, axis: str, why: str) -> None:
        """``axis`` up in every view, checked in View ▸ Up axis and shown in the status bar with
        ``why`` (the camera is not moved)."""
        win = self.win
        win.viewport.up = axis
        for vp in win.compare.views():
            vp.up = axis
        act = win.up_actions.get(axis)
        if act is not None and not act.isChecked():
            act.setChecked(True)
        win.status.show_up(axis, f"+{axis.upper()} up: {why} (View ▸ Up axis; a file opens {UP_RULE})")
