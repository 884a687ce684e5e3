"""The face inspector panel (Qt): one face's numbers, the diagnostics toggles, the λ slider and the size.

The numbers and the viewport objects come from :mod:`congviz.scene.inspector` (no Qt there, so
``congviz render --session`` draws the same objects headlessly).
"""

from __future__ import annotations

import json
import math

import numpy as np
from qtpy.QtCore import Qt, Signal
from qtpy.QtWidgets import (
    QApplication,
    QCheckBox,
    QDoubleSpinBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QPushButton,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from congviz.app.qtutil import check_only
from congviz.scene.inspector import (  # noqa: F401 - re-exported for the app's modules
    DEFAULT_DIAGNOSTICS,
    DIAGNOSTIC_KEYS,
    DIAGNOSTICS,
    HIGHLIGHT_COLOR,
    LAMBDA_STEPS,
    MAX_EXTENT,
    NEAR_EXTENT,
    NEAR_OBJECTS,
    PREFIX,
    FaceReport,
    FaceReportError,
    face_report,
    face_view,
    format_number,
    inspector_scene,
    report_rows,
    trihedron_at,
)


class InspectorPanel(QWidget):
    """Face index, the face's numbers, the diagnostics toggles, the λ slider and the size."""

    faceRequested = Signal(int)  # -1: clear the selection
    zoomRequested = Signal()
    diagnosticsChanged = Signal()
    lamChanged = Signal(float)
    labRequested = Signal()  # "Open in lab": the face lab on this face's a_i, e_i

    SLIDER = LAMBDA_STEPS
    MAX_EXTENT = MAX_EXTENT

    def __init__(self, parent=None):
        super().__init__(parent)
        self.report: FaceReport | None = None
        self.values: dict = {}
        self.rows: list[tuple[str, str]] = []
        self.lam_max = 1.0
        self.face = QSpinBox()
        self.face.setRange(-1, 2**31 - 1)
        self.face.setSpecialValueText("none (click a face)")
        self.face.setValue(-1)
        self.face.setKeyboardTracking(False)
        self.zoom_button = QPushButton("Zoom")
        self.zoom_button.setToolTip("zoom the camera to the selected face")
        self.clear_button = QPushButton("Clear")
        self.copy_button = QPushButton("Copy JSON")
        self.copy_button.setToolTip("copy the face's numbers (congviz.core.focal.face_geometry) as JSON")
        self.lab_button = QPushButton("Open in lab")
        self.lab_button.setToolTip("open the face lab on this face's a_i and e_i (drag them, make it normal)")
        self.lab_button.clicked.connect(self.labRequested)
        self.grid = QGridLayout()
        self.grid.setColumnStretch(1, 1)
        self.notes = QLabel("")
        self.notes.setWordWrap(True)
        self.checks: dict[str, QCheckBox] = {}
        box = QGroupBox("show")
        bl = QVBoxLayout(box)
        for key, label, _, on in DIAGNOSTICS:
            c = QCheckBox(label)
            c.setChecked(on)
            c.toggled.connect(self.diagnosticsChanged)
            self.checks[key] = c
            bl.addWidget(c)
        self.lam_slider = QSlider(Qt.Orientation.Horizontal)
        self.lam_slider.setRange(-self.SLIDER, self.SLIDER)
        self.lam_slider.setValue(0)
        self.lam_label = QLabel("λ = 0")
        self.lam_label.setMinimumWidth(90)
        self.extent = QDoubleSpinBox()
        self.extent.setRange(0.0, self.MAX_EXTENT)
        self.extent.setDecimals(1)
        self.extent.setSingleStep(1.0)
        self.extent.setSpecialValueText("auto")
        self.extent.setSuffix(" face sizes")
        self.extent.setToolTip("half size of the drawn lines, planes and cones (auto: reach the focal points)")
        self.see_through = QCheckBox("see-through surface (focal points inside the solid)")
        self.see_through.toggled.connect(self.diagnosticsChanged)

        top = QHBoxLayout()
        top.addWidget(self.face, 1)
        top.addWidget(self.zoom_button)
        top.addWidget(self.clear_button)
        lay = QVBoxLayout(self)
        lay.addLayout(top)
        lay.addLayout(self.grid)
        lay.addWidget(self.notes)
        row_b = QHBoxLayout()
        row_b.addWidget(self.copy_button)
        row_b.addWidget(self.lab_button)
        lay.addLayout(row_b)
        lay.addWidget(box)
        lay.addWidget(self.see_through)
        form = QFormLayout()
        row = QHBoxLayout()
        row.addWidget(self.lam_slider, 1)
        row.addWidget(self.lam_label)
        form.addRow("trihedron λ", row)
        form.addRow("size", self.extent)
        lay.addLayout(form)
        lay.addStretch(1)

        self.face.valueChanged.connect(self._face_typed)
        self.zoom_button.clicked.connect(self.zoomRequested)
        self.clear_button.clicked.connect(lambda: self.faceRequested.emit(-1))
        self.copy_button.clicked.connect(self.copy_json)
        self.lam_slider.valueChanged.connect(self._lam_moved)
        self.extent.valueChanged.connect(self.diagnosticsChanged)
        self.show_report(None)

    # ------------------------------------------------------------------ state
    def diagnostics(self) -> frozenset:
        return frozenset(k for k, c in self.checks.items() if c.isChecked())

    def set_diagnostics(self, keys) -> None:
        check_only(self.checks, keys)
        self.diagnosticsChanged.emit()

    def extent_faces(self) -> float | None:
        return float(self.extent.value()) or None

    def lam(self) -> float:
        return self.lam_slider.value() / self.SLIDER * self.lam_max

    def set_lam(self, lam: float) -> None:
        """Move the slider to ``lam`` (clamped to the slider's range)."""
        v = float(lam) / max(self.lam_max, 1e-300) * self.SLIDER
        v = 0.0 if math.isnan(v) else float(np.clip(v, -self.SLIDER, self.SLIDER))  # ±inf clamps too
        self.lam_slider.setValue(int(round(v)))

    def _lam_moved(self, *args) -> None:
        self.lam_label.setText(f"λ = {self.lam():.3g}")
        self.lamChanged.emit(self.lam())

    def _face_typed(self, value: int) -> None:
        if self.report is None or value != self.report.face:
            self.faceRequested.emit(int(value))

    # ------------------------------------------------------------------ display
    def show_report(self, rep: FaceReport | None) -> None:
        self.report = rep
        while self.grid.count():
            w = self.grid.takeAt(0).widget()
            if w is not None:
                w.deleteLater()
        self.face.blockSignals(True)
        self.face.setValue(-1 if rep is None else rep.face)
        self.face.blockSignals(False)
        for w in (self.zoom_button, self.clear_button, self.copy_button, self.lab_button, self.lam_slider):
            w.setEnabled(rep is not None)
        if rep is None:
            self.values, self.rows = {}, []
            self.notes.setText("Click a face in the viewport (without dragging) to inspect it.")
            return
        self.values = dict(rep.values)
        self.rows = report_rows(rep)
        for i, (label, text) in enumerate(self.rows):
            name = QLabel(label)
            value = QLabel(text)
            value.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
            value.setObjectName(f"value_{label}")
            self.grid.addWidget(name, i, 0)
            self.grid.addWidget(value, i, 1)
        self.notes.setText("\n".join(rep.fg.notes))
        old = self.lam()
        self.lam_max = max(rep.lam_max, 1e-12)
        self.lam_slider.blockSignals(True)
        self.set_lam(old)
        self.lam_slider.blockSignals(False)
        self.lam_label.setText(f"λ = {self.lam():.3g}")

    def text(self, label: str) -> str:
        """The text shown next to ``label`` (tests and the clipboard)."""
        return dict(self.rows).get(label, "")

    def copy_json(self) -> None:
        if self.report is not None:
            QApplication.clipboard().setText(json.dumps(self.report.to_dict(), indent=1))
