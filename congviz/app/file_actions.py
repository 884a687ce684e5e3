"""The window's File-menu actions: sessions (save, open, finish restoring), results, data,
lines and screenshots. Every output goes through :mod:`congviz.core.atomic`; a failure is one
line in an error dialog naming the target, and the old file is intact.

:class:`FileActions` is the window's ``files``: it uses the window's public state (``source``,
``analysis``, ``lines``, ``report``, ``colours``, ``viewport``, the panels) and reports through its
``report_error``.
"""

from __future__ import annotations

from pathlib import Path

from qtpy.QtCore import QBuffer, QByteArray, QIODevice
from qtpy.QtWidgets import QCheckBox, QDialog, QDialogButtonBox, QFileDialog, QFormLayout, QSpinBox

from congviz.app.session import apply_to_window, session_from_window
from congviz.core.analysis import AnalysisError
from congviz.core.atomic import OutputError, atomic_write_bytes, output_error
from congviz.core.export import write_result
from congviz.scene.lines import save_vtp
from congviz.scene.render import render_analysis
from congviz.scene.session import SessionError, read_session, render_view, write_session


def _output_message(path, exc: BaseException) -> str:
    """One line for a failed output: :class:`~congviz.core.atomic.OutputError` already names the target."""
    if isinstance(exc, OutputError) or not isinstance(exc, OSError):
        return str(exc)
    return str(output_error(path, exc))


class ExportDialog(QDialog):
    """Screenshot export options: resolution and transparent background."""

    def __init__(self, parent, size):
        super().__init__(parent)
        self.setWindowTitle("Export screenshot")
        self.width_box, self.height_box = QSpinBox(), QSpinBox()
        for b, v in ((self.width_box, size[0]), (self.height_box, size[1])):
            b.setRange(64, 8192)
            b.setValue(int(v))
        self.transparent = QCheckBox("transparent background")
        form = QFormLayout(self)
        form.addRow("width", self.width_box)
        form.addRow("height", self.height_box)
        form.addRow(self.transparent)
        bb = QDialogButtonBox(QDialogButtonBox.StandardButton.Ok | QDialogButtonBox.StandardButton.Cancel)
        bb.accepted.connect(self.accept)
        bb.rejected.connect(self.reject)
        form.addRow(bb)



class FileActions:
    """Sessions, saves and exports of the window ``win`` (a :class:`~congviz.app.window.MainWindow`,
    as ``win.files``); a session being opened is finished when its analysis is shown."""

    def __init__(self, win):
        self.win = win
        win.analysisShown.connect(self._session_shown)

    def _write(self, path, write) -> bool:
        """Run ``write()``; a failure is one error line naming ``path`` (the old file is intact),
        success a "wrote" message in the status bar."""
        try:
            write()
        except (AnalysisError, OSError) as exc:
            self.win.report_error(_output_message(path, exc))
            return False
        self.win.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    # ================================================================== sessions
    def save_session_dialog(self) -> None:
        if self.win.source is None:
            self.win.report_error("nothing to save: no mesh is open")
            return
        stem = Path(self.win.source.label).stem
        path, _ = QFileDialog.getSaveFileName(self.win, "Save session", f"{stem}.congviz.json",
                                              "congviz sessions (*.json)")
        if path:
            self.save_session(path)

    def save_session(self, path) -> bool:
        try:
            write_session(session_from_window(self.win, path), path)
        except AnalysisError as exc:  # the panel holds an invalid setting: nothing is written
            self.win.report_error(f"{path}: not saved: {exc}")
            return False
        except (SessionError, OSError) as exc:
            self.win.report_error(_output_message(path, exc))
            return False
        self.win.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    def open_session_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self.win, "Open session", "", "congviz sessions (*.json);;All files (*)")
        if path:
            self.open_session(path)

    def open_session(self, path) -> bool:
        """Reopen a session file; a changed mesh opens with a warning, a bad file is an error."""
        try:
            data = read_session(path)
            warnings = apply_to_window(self.win, data, path)
        except SessionError as exc:
            self.win.report_error(str(exc))
            return False
        for w in warnings:
            self.win.report_warning(w)
        return True

    def _session_shown(self, analysis) -> None:
        """Finish opening a session once its analysis is on screen: ranges, face, λ, camera, compare."""
        data = self.win.pending_session
        if data is None or self.win.source is None or self.win.source.key != data["source_key"]:
            return
        self.win.defer_session(None)
        self.win.colours.add_user_ranges(data["user_ranges"])
        self.win.set_quantity(data["quantity"])
        self.win.show_colour_flags(data["quantity"])
        ins = data["inspector"]
        if ins["face"] is not None:
            if self.win.select_face(ins["face"]):
                self.win.inspector_panel.set_lam(ins["lambda"])
        self.win.refresh()
        if data["camera"] is not None:
            self.win.viewport.set_camera_state(data["camera"])
        if data["compare"]["enabled"]:
            self.win.set_compare_mode(True)
        elif self.win.compare_mode:
            self.win.set_compare_mode(False)
        self.win.maybe_idle()

    def export_lines_dialog(self) -> None:
        if self.win.lines is None or self.win.lines.n_lines == 0:
            self.win.report_error("no lines to export: choose principal or asymptotic lines in the Overlays panel")
            return
        stem = Path(self.win.analysis.mesh.name or "lines").stem
        kind = self.win.overlay_panel.lines_kind()
        path, _ = QFileDialog.getSaveFileName(self.win, "Export lines", f"{stem}_{kind}.vtp", "VTK poly data (*.vtp)")
        if path:
            self.export_lines(path)

    def export_lines(self, path) -> bool:
        if self.win.lines is None:
            self.win.report_error("no lines to export")
            return False
        path = Path(path)
        if path.suffix.lower() != ".vtp":
            path = path.with_suffix(".vtp")
        lines = self.win.lines
        return self._write(path, lambda: save_vtp(lines, path))

    # ================================================================== output
    def save_dialog(self) -> None:
        if self.win.analysis is None:
            self.win.report_error("nothing to save: no analysis yet")
            return
        stem = Path(self.win.analysis.mesh.name or "result").stem
        path, _ = QFileDialog.getSaveFileName(self.win, "Save results", f"{stem}.npz",
                                              "congviz results (*.npz);;PLY with face attributes (*.ply)")
        if path:
            self.save_results(path)

    def save_results(self, path) -> bool:
        if self.win.analysis is None:
            self.win.report_error("nothing to save: no analysis yet")
            return False
        return self._write(path, lambda: self.win.analysis.save(path))

    #: File ▸ Export data: file dialog filters and their suffixes (the formats of ``analyze --out``).
    DATA_FILTERS = {"VTK poly data, cell data and point normals, for ParaView (*.vtp)": ".vtp",
                    "CSV, one row per face (*.csv)": ".csv"}

    def export_data_dialog(self) -> None:
        if self.win.analysis is None:
            self.win.report_error("nothing to export: no analysis yet")
            return
        stem = Path(self.win.analysis.mesh.name or "result").stem
        path, chosen = QFileDialog.getSaveFileName(self.win, "Export data", f"{stem}.vtp", ";;".join(self.DATA_FILTERS))
        if path:
            if Path(path).suffix.lower() not in self.DATA_FILTERS.values():
                path = str(Path(path).with_suffix(self.DATA_FILTERS.get(chosen, ".vtp")))
            self.export_data(path)

    def export_data(self, path) -> bool:
        """Write the analysis on screen as ``.vtp`` or ``.csv`` (:func:`congviz.core.export.write_result`)."""

        if self.win.analysis is None:
            self.win.report_error("nothing to export: no analysis yet")
            return False
        return self._write(path, lambda: write_result(self.win.analysis, path))

    def export_dialog(self) -> None:
        if self.win.analysis is None:
            self.win.report_error("nothing to export: no analysis yet")
            return
        w = self.win.viewport.widget
        dlg = ExportDialog(self.win, (w.width(), w.height()))
        if dlg.exec() != QDialog.DialogCode.Accepted:
            return
        stem = Path(self.win.analysis.mesh.name or "congviz").stem
        path, _ = QFileDialog.getSaveFileName(self.win, "Export screenshot", f"{stem}_{self.win.quantity()}.png",
                                              "PNG images (*.png)")
        if path:
            self.export_screenshot(path, (dlg.width_box.value(), dlg.height_box.value()),
                                   dlg.transparent.isChecked())

    def export_screenshot(self, path, size=None, transparent: bool = False) -> bool:
        """The viewport (current camera and overlays) rendered off-screen at ``size`` to a PNG."""

        if self.win.analysis is None:
            return False
        if size is None:
            size = (self.win.viewport.widget.width(), self.win.viewport.widget.height())
        path = Path(path)
        if path.suffix.lower() != ".png":
            path = path.with_suffix(".png")
        opt = self.win.scene_options().resolved(self.win.analysis)

        def write():
            if self.win.report is None:
                render_analysis(self.win.analysis, opt.show, out=path, size=size, clim=opt.clim,
                                camera=self.win.viewport.camera_position(), lines=self.win.lines, options=opt,
                                transparent=transparent)
            else:
                vp = self.win.viewport
                render_view(self.win.analysis, opt, self.win.lines, self.win.inspector_objects(), vp.camera_state(),
                            size, path, transparent=transparent, surface_opacity=vp.surface_opacity)

        return self._write(path, write)

    def save_window_screenshot(self, path) -> bool:
        """The whole window (panels included) as a PNG, written atomically; raises
        :class:`~congviz.core.atomic.OutputError` naming ``path`` and the reason."""
        self.win.viewport.plotter.render()
        data = QByteArray()
        buf = QBuffer(data)
        buf.open(QIODevice.WriteOnly)
        ok = self.win.grab().save(buf, "PNG")
        buf.close()
        if not ok or data.size() == 0:
            raise OutputError(f"{path}: cannot write: Qt could not encode the window as PNG")
        atomic_write_bytes(path, bytes(data))
        return True

