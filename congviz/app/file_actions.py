"""The window's File-menu actions: sessions (save, open, finish restoring), results, data,
lines and screenshots. Every output goes through :mod:`congviz.core.atomic`; a failure is one
line in an error dialog naming the target, and the old file is intact.

:class:`FileActions` is a mixin of :class:`~congviz.app.window.MainWindow`: it uses the window's
public state (``source``, ``analysis``, ``lines``, ``report``, ``colours``, ``viewport``, the
panels) and reports through ``report_error``.
"""

from __future__ import annotations

from pathlib import Path

from qtpy.QtWidgets import QCheckBox, QDialog, QDialogButtonBox, QFileDialog, QFormLayout, QSpinBox

from congviz.core.analysis import AnalysisError


def _output_message(path, exc: BaseException) -> str:
    """One line for a failed output: :class:`~congviz.core.atomic.OutputError` already names the target."""
    from congviz.core.atomic import OutputError, output_error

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
    """Sessions, saves and exports of :class:`~congviz.app.window.MainWindow` (a mixin)."""

    def _write(self, path, write) -> bool:
        """Run ``write()``; a failure is one error line naming ``path`` (the old file is intact),
        success a "wrote" message in the status bar."""
        try:
            write()
        except (AnalysisError, OSError) as exc:
            self.report_error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    # ================================================================== sessions
    def save_session_dialog(self) -> None:
        if self.source is None:
            self.report_error("nothing to save: no mesh is open")
            return
        stem = Path(self.source.label).stem
        path, _ = QFileDialog.getSaveFileName(self, "Save session", f"{stem}.congviz.json",
                                              "congviz sessions (*.json)")
        if path:
            self.save_session(path)

    def save_session(self, path) -> bool:
        from congviz.app.session import session_from_window
        from congviz.scene.session import SessionError, write_session

        try:
            write_session(session_from_window(self, path), path)
        except AnalysisError as exc:  # the panel holds an invalid setting: nothing is written
            self.report_error(f"{path}: not saved: {exc}")
            return False
        except (SessionError, OSError) as exc:
            self.report_error(_output_message(path, exc))
            return False
        self.statusBar().showMessage(f"wrote {path}", 5000)
        return True

    def open_session_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open session", "", "congviz sessions (*.json);;All files (*)")
        if path:
            self.open_session(path)

    def open_session(self, path) -> bool:
        """Reopen a session file; a changed mesh opens with a warning, a bad file is an error."""
        from congviz.app.session import apply_to_window
        from congviz.scene.session import SessionError, read_session

        try:
            data = read_session(path)
            warnings = apply_to_window(self, data, path)
        except SessionError as exc:
            self.report_error(str(exc))
            return False
        for w in warnings:
            self.report_warning(w)
        return True

    def _session_shown(self, analysis) -> None:
        """Finish opening a session once its analysis is on screen: ranges, face, λ, camera, compare."""
        data = self.pending_session
        if data is None or self.source is None or self.source.key != data["source_key"]:
            return
        self.defer_session(None)
        self.colours.add_user_ranges(data["user_ranges"])
        self.set_quantity(data["quantity"])
        self.show_colour_flags(data["quantity"])
        ins = data["inspector"]
        if ins["face"] is not None:
            if self.select_face(ins["face"]):
                self.inspector_panel.set_lam(ins["lambda"])
        self.refresh()
        if data["camera"] is not None:
            self.viewport.set_camera_state(data["camera"])
        if data["compare"]["enabled"]:
            self.set_compare_mode(True)
        elif self.compare_mode:
            self.set_compare_mode(False)
        self.maybe_idle()

    def export_lines_dialog(self) -> None:
        if self.lines is None or self.lines.n_lines == 0:
            self.report_error("no lines to export: choose principal or asymptotic lines in the Overlays panel")
            return
        stem = Path(self.analysis.mesh.name or "lines").stem
        path, _ = QFileDialog.getSaveFileName(self, "Export lines", f"{stem}_{self.overlay_panel.lines_kind()}.vtp",
                                              "VTK poly data (*.vtp)")
        if path:
            self.export_lines(path)

    def export_lines(self, path) -> bool:
        from congviz.scene.lines import save_vtp

        if self.lines is None:
            self.report_error("no lines to export")
            return False
        path = Path(path)
        if path.suffix.lower() != ".vtp":
            path = path.with_suffix(".vtp")
        lines = self.lines
        return self._write(path, lambda: save_vtp(lines, path))

    # ================================================================== output
    def save_dialog(self) -> None:
        if self.analysis is None:
            self.report_error("nothing to save: no analysis yet")
            return
        stem = Path(self.analysis.mesh.name or "result").stem
        path, _ = QFileDialog.getSaveFileName(self, "Save results", f"{stem}.npz",
                                              "congviz results (*.npz);;PLY with face attributes (*.ply)")
        if path:
            self.save_results(path)

    def save_results(self, path) -> bool:
        if self.analysis is None:
            self.report_error("nothing to save: no analysis yet")
            return False
        return self._write(path, lambda: self.analysis.save(path))

    #: File ▸ Export data: file dialog filters and their suffixes (the formats of ``analyze --out``).
    DATA_FILTERS = {"VTK poly data, cell data and point normals, for ParaView (*.vtp)": ".vtp",
                    "CSV, one row per face (*.csv)": ".csv"}

    def export_data_dialog(self) -> None:
        if self.analysis is None:
            self.report_error("nothing to export: no analysis yet")
            return
        stem = Path(self.analysis.mesh.name or "result").stem
        path, chosen = QFileDialog.getSaveFileName(self, "Export data", f"{stem}.vtp", ";;".join(self.DATA_FILTERS))
        if path:
            if Path(path).suffix.lower() not in self.DATA_FILTERS.values():
                path = str(Path(path).with_suffix(self.DATA_FILTERS.get(chosen, ".vtp")))
            self.export_data(path)

    def export_data(self, path) -> bool:
        """Write the analysis on screen as ``.vtp`` or ``.csv`` (:func:`congviz.core.export.write_result`)."""
        from congviz.core.export import write_result

        if self.analysis is None:
            self.report_error("nothing to export: no analysis yet")
            return False
        return self._write(path, lambda: write_result(self.analysis, path))

    def export_dialog(self) -> None:
        if self.analysis is None:
            self.report_error("nothing to export: no analysis yet")
            return
        w = self.viewport.widget
        dlg = ExportDialog(self, (w.width(), w.height()))
        if dlg.exec() != QDialog.DialogCode.Accepted:
            return
        stem = Path(self.analysis.mesh.name or "congviz").stem
        path, _ = QFileDialog.getSaveFileName(self, "Export screenshot", f"{stem}_{self.quantity()}.png",
                                              "PNG images (*.png)")
        if path:
            self.export_screenshot(path, (dlg.width_box.value(), dlg.height_box.value()),
                                   dlg.transparent.isChecked())

    def export_screenshot(self, path, size=None, transparent: bool = False) -> bool:
        """The viewport (current camera and overlays) rendered off-screen at ``size`` to a PNG."""
        from congviz.scene.render import render_analysis

        if self.analysis is None:
            return False
        if size is None:
            size = (self.viewport.widget.width(), self.viewport.widget.height())
        path = Path(path)
        if path.suffix.lower() != ".png":
            path = path.with_suffix(".png")
        opt = self.scene_options().resolved(self.analysis)

        def write():
            if self.report is None:
                render_analysis(self.analysis, opt.show, out=path, size=size, clim=opt.clim,
                                camera=self.viewport.camera_position(), lines=self.lines, options=opt,
                                transparent=transparent)
            else:
                from congviz.scene.session import render_view

                render_view(self.analysis, opt, self.lines, self.inspector_objects(), self.viewport.camera_state(),
                            size, path, transparent=transparent, surface_opacity=self.viewport.surface_opacity)

        return self._write(path, write)

    def save_window_screenshot(self, path) -> bool:
        """The whole window (panels included) as a PNG, written atomically; raises
        :class:`~congviz.core.atomic.OutputError` naming ``path`` and the reason."""
        from qtpy.QtCore import QBuffer, QByteArray, QIODevice

        from congviz.core.atomic import OutputError, atomic_write_bytes

        self.viewport.plotter.render()
        data = QByteArray()
        buf = QBuffer(data)
        buf.open(QIODevice.WriteOnly)
        ok = self.grab().save(buf, "PNG")
        buf.close()
        if not ok or data.size() == 0:
            raise OutputError(f"{path}: cannot write: Qt could not encode the window as PNG")
        atomic_write_bytes(path, bytes(data))
        return True

