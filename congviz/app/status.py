"""The main window's status bar: the mesh, its degrees of freedom, the residuals, the run time,
the up axis (why it was chosen as the tooltip) and the hint shown when the vertices look noisy."""

from __future__ import annotations

from qtpy.QtCore import Qt
from qtpy.QtWidgets import QLabel

from congviz.scene.mesh import analysis_summary


class StatusBar:
    """The permanent labels of ``window.statusBar()`` (``window.status``)."""

    def __init__(self, bar):
        # shown only when the run found the vertices noisy: points at Analysis ▸ Denoise
        self.noise = QLabel("")
        self.noise.setStyleSheet("color: #b00000; font-weight: bold")
        self.noise.setVisible(False)
        bar.addPermanentWidget(self.noise)
        self.up = QLabel("")
        self.mesh = QLabel("no mesh")
        self.dof = QLabel("")
        self.res = QLabel("")
        self.time = QLabel("")
        for w in (self.up, self.mesh, self.dof, self.res, self.time):
            w.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
            bar.addPermanentWidget(w)

    def show_mesh(self, mesh) -> None:
        self.mesh.setText(f"{mesh.name or 'mesh'}: {mesh.n_faces} faces, {mesh.n_vertices} vertices")
        try:
            dof = mesh.degrees_of_freedom
        except Exception:  # noqa: BLE001 - a status label must never break the window
            dof = "?"
        self.dof.setText(f"d.o.f. 2χ−b = {dof}")

    def show_residuals(self, c: float, n: float) -> None:
        self.res.setText(f"c = {c:.3e}  n = {n:.3e}")

    def show_result(self, analysis, seconds: bool = True) -> None:
        """The mesh, residuals and noise hint of ``analysis`` (and its run time unless ``seconds=False``)."""
        self.show_mesh(analysis.mesh)
        self.show_residuals(analysis.residual_c, analysis.residual_n)
        noisy = bool(analysis_summary(analysis)["noisy"]) and not analysis.settings.move_vertices
        self.noise.setText("noisy vertices: try Analysis ▸ Denoise" if noisy else "")
        self.noise.setToolTip(next((w for w in analysis.warnings if "--denoise" in w), ""))
        self.noise.setVisible(noisy)
        if seconds:
            self.time.setText(f"last run {analysis.seconds:.2f} s")

    def show_up(self, axis: str, why: str) -> None:
        self.up.setText(f"+{axis.upper()} up")
        self.up.setToolTip(why)
