"""Compare mode: two to four linked viewports, each one estimator on one shared colour range.

Each view is its own :class:`~congviz.app.viewport.Viewport` (a separate ``QtInteractor``: picking
does not work across PyVista subplots). The views share one ``vtkCamera``, so they always look
from the same place; a camera interaction in one view re-renders the others. Clicking a face in
any view emits :attr:`CompareView.facePicked` and the window selects it in all of them.

The variants, :func:`compare_job` (the worker's computation) and the shared colour range live in
:mod:`congviz.scene.compare` (no Qt there).
"""

from __future__ import annotations

from qtpy.QtCore import Qt, Signal
from qtpy.QtWidgets import QCheckBox, QGridLayout, QHBoxLayout, QLabel, QSizePolicy, QVBoxLayout, QWidget

from congviz.app.viewport import Viewport
from congviz.scene.compare import (  # noqa: F401 - re-exported for the app's modules
    DEFAULT_VARIANTS,
    MAX_VIEWS,
    VARIANT_LABELS,
    VARIANTS,
    CompareResult,
    compare_job,
    compare_options,
    grid_shape,
    shared_range,
    variant_settings,
)


class CompareView(QWidget):
    """Up to :data:`MAX_VIEWS` linked viewports in a grid, each titled with its variant."""

    facePicked = Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        self.views: list[Viewport] = []
        self.titles: list[QLabel] = []
        self.cells: list[QWidget] = []
        self.variants: tuple = ()
        self.result: CompareResult | None = None
        self._syncing = False
        self.grid = QGridLayout(self)
        self.grid.setContentsMargins(0, 0, 0, 0)
        self.grid.setSpacing(2)
        for i in range(MAX_VIEWS):
            cell = QWidget(self)
            lay = QVBoxLayout(cell)
            lay.setContentsMargins(0, 0, 0, 0)
            lay.setSpacing(0)
            title = QLabel("")
            title.setAlignment(Qt.AlignmentFlag.AlignCenter)
            title.setStyleSheet("font-weight: bold; padding: 2px;")
            vp = Viewport(cell)
            lay.addWidget(title)
            lay.addWidget(vp.widget, 1)
            vp.pick_callbacks.append(self.facePicked.emit)
            vp.interaction_callbacks.append(lambda i=i: self._interacted(i))
            if i > 0:  # one camera for all views
                vp.plotter.renderer.camera = self.views[0].plotter.camera
            self.views.append(vp)
            self.titles.append(title)
            self.cells.append(cell)
        self.set_variants(DEFAULT_VARIANTS)

    # ------------------------------------------------------------------ layout
    def set_variants(self, variants) -> None:
        variants = tuple(variants)[:MAX_VIEWS]
        self.variants = variants
        n = len(variants)
        cols, _ = grid_shape(n)
        for i, cell in enumerate(self.cells):
            self.grid.removeWidget(cell)
            if i < n:
                self.grid.addWidget(cell, i // cols, i % cols)
                cell.show()
                self.titles[i].setText(VARIANT_LABELS.get(variants[i], variants[i]))
            else:
                cell.hide()

    def active_views(self) -> list[Viewport]:
        return self.views[: len(self.variants)]

    # ------------------------------------------------------------------ drawing
    def show_result(self, result: CompareResult, options: list, lines=None, reset_camera: bool = False) -> None:
        """Draw ``result.analyses[i]`` in view ``i`` with ``options[i]`` (SceneOptions, shared clim;
        see :func:`compare_options`) and ``lines[i]`` (Polylines) if given."""
        self.result = result
        lines = list(lines) if lines is not None else [None] * len(result.analyses)
        for vp, a, opt, pl in zip(self.active_views(), result.analyses, options, lines, strict=False):
            vp.show_analysis(a, opt, pl)
        if reset_camera:
            self.views[0].view("iso")
        self.render_all()

    def show_extra(self, scenes: list) -> None:
        for vp, scene in zip(self.active_views(), scenes, strict=False):
            vp.show_extra(scene, render=False)
        self.render_all()

    def render_all(self, skip: int | None = None) -> None:
        if self._syncing:
            return
        self._syncing = True
        try:
            for i, vp in enumerate(self.active_views()):
                if i != skip and not vp.closed:
                    vp.plotter.renderer.ResetCameraClippingRange()
                    vp.plotter.render()
        finally:
            self._syncing = False

    def _interacted(self, i: int) -> None:
        self.render_all(skip=i)

    # ------------------------------------------------------------------ camera
    def camera_state(self) -> dict:
        return self.views[0].camera_state()

    def set_camera_state(self, state: dict) -> None:
        self.views[0].set_camera_state(state, render=False)
        self.render_all()

    def close_views(self) -> None:
        for vp in self.views:
            vp.close()


class VariantChooser(QWidget):
    """Check boxes choosing the compared variants (two to four)."""

    changed = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QHBoxLayout(self)
        lay.setContentsMargins(4, 0, 4, 0)
        lay.addWidget(QLabel("compare:"))
        self.boxes: dict[str, QCheckBox] = {}
        for key, label in VARIANTS:
            b = QCheckBox(label)
            b.setChecked(key in DEFAULT_VARIANTS)
            b.toggled.connect(self._toggled)
            self.boxes[key] = b
            lay.addWidget(b)
        lay.addStretch(1)

    def variants(self) -> tuple:
        return tuple(k for k, b in self.boxes.items() if b.isChecked())

    def set_variants(self, variants) -> None:
        want = set(variants)
        for k, b in self.boxes.items():
            b.blockSignals(True)
            b.setChecked(k in want)
            b.blockSignals(False)
        self._update_enabled()
        self.changed.emit()

    def _toggled(self, *args) -> None:
        self._update_enabled()
        self.changed.emit()

    def _update_enabled(self) -> None:
        on = self.variants()
        for b in self.boxes.values():
            b.setEnabled(not (b.isChecked() and len(on) <= 2))  # at least two views


class ComparePage(QWidget):
    """The central widget of compare mode: the variant chooser above the linked views."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.chooser = VariantChooser(self)
        self.view = CompareView(self)
        self.status = QLabel("")
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        # the chooser keeps its width; the status text gets what is left (elided by Qt if short)
        self.chooser.setMinimumWidth(self.chooser.sizeHint().width())
        self.status.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self.status.setAlignment(Qt.AlignmentFlag.AlignRight | Qt.AlignmentFlag.AlignVCenter)
        top = QHBoxLayout()
        top.addWidget(self.chooser)
        top.addWidget(self.status, 1)
        lay.addLayout(top)
        lay.addWidget(self.view, 1)
        self.chooser.changed.connect(lambda: self.view.set_variants(self.chooser.variants()))
