"""The side panels: analysis settings (with Run/Cancel, progress, live residual plot), display
(quantity, colour map, range, histogram) and overlays. Widgets only: the window wires them."""

from __future__ import annotations

from qtpy.QtCore import Qt, Signal
from qtpy.QtGui import QDoubleValidator
from qtpy.QtWidgets import (
    QCheckBox,
    QComboBox,
    QFormLayout,
    QHBoxLayout,
    QLabel,
    QLineEdit,
    QProgressBar,
    QPushButton,
    QSlider,
    QSpinBox,
    QVBoxLayout,
    QWidget,
)

from congviz.app.histogram import HistogramWidget, ResidualPlot
from congviz.core.analysis import SETTINGS, AnalysisError, AnalysisSettings, parse_weights
from congviz.core.moving import WEIGHT_PRESETS
from congviz.scene.mesh import CMAPS, QUANTITIES
from congviz.scene.session import OFFSET_STEPS

#: The choices' labels; the choices themselves, their order and the ranges are the settings' own
#: (congviz.core.settings.SETTINGS), the default first.
_LABELS = {
    "normals": {"jet": "jet fit (default)", "area": "area-weighted", "angle": "angle-weighted",
                "uniform": "uniform", "max": "Max (1999)", "file": "from the file"},
    "normality": {2: "2 (Eq. 7*, linear)", 1: "1 (Eq. 7, projected)", 3: "3 (Eq. 11, per edge)"},
    "method": {"congruence": "congruence (paper)", "jet": "jet fitting", "normal-cycles": "normal cycles"},
}


def _choices(name: str) -> tuple:
    """``(value, label)`` pairs of a setting's choices, the default first."""
    default = getattr(AnalysisSettings(), name)
    values = sorted(SETTINGS[name].choices, key=lambda c: c != default)
    return tuple((c, _LABELS.get(name, {}).get(c, str(c))) for c in values)


NORMALS = _choices("normals")
NORMALITY = _choices("normality")
METHODS = _choices("method")
#: Weight presets of the moving-vertex functional (congviz.core.moving.WEIGHT_PRESETS), menu order.
WEIGHT_PRESET_ITEMS = (("paper", "paper (Fig. 11)"), ("denoise", "denoise (noisy data)"),
                       ("weak-proximity", "weak proximity (Table 1)"))
QUANTITY_LABELS = {"H": "H  mean curvature", "K": "K  Gaussian curvature", "k1": "k1  max principal",
                   "k2": "k2  min principal", "beta": "β  congruence angle (deg)", "residual": "normality residual",
                   "asymmetry": "shape operator asymmetry"}


def split_weight_preset(weights: dict) -> tuple[str, dict]:
    """``(preset, overrides)`` that reproduce ``weights``: a preset whose full expansion ``weights``
    contains, with the fewest overrides; plain overrides (not all names given) are on the paper's."""
    best = ("paper", dict(weights))
    for name, w in WEIGHT_PRESETS.items():
        if set(w) - set(weights):
            continue  # not a full expansion of this preset
        diff = {k: v for k, v in weights.items() if w[k] != v}
        if len(diff) < len(best[1]):
            best = (name, diff)
    return best


def _combo(items) -> QComboBox:
    c = QComboBox()
    for data, label in items:
        c.addItem(label, data)
    return c


def _select(combo: QComboBox, data) -> None:
    i = combo.findData(data)
    if i >= 0:
        combo.setCurrentIndex(i)


class SettingsPanel(QWidget):
    """Analysis settings, Run/Cancel, progress bar and the residual plot."""

    settingsChanged = Signal()
    runRequested = Signal()
    cancelRequested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.method = _combo(METHODS)
        self.normals = _combo(NORMALS)
        self.normality = _combo(NORMALITY)
        self.regularization = QLineEdit("")
        self.regularization.setPlaceholderText("auto")
        v = QDoubleValidator(0.0, 1e12, 12)
        v.setNotation(QDoubleValidator.Notation.ScientificNotation)
        self.regularization.setValidator(v)
        self.regularization.setToolTip(f"{SETTINGS['regularization'].help}; empty = auto: 100 on clean meshes, "
                                       "down to 1e-3 by the white noise the vertices carry")
        self.exact_normality = QCheckBox("exact normality (paper)")
        self.exact_normality.setToolTip("μ = 1e-4, then a projection onto exact normality (every face's relative "
                                        "residual ≤ 1e-7, so the inspector's trihedra are orthogonal; boundary "
                                        "normals free, vertices moved slightly where the normals alone cannot, "
                                        "with a warning) and per-face curvatures (Eq. 13 on each face); less "
                                        "accurate curvatures on irregular meshes")
        self.max_iterations = QSpinBox()
        spec = SETTINGS["max_iterations"]
        self.max_iterations.setRange(int(spec.minimum), int(spec.maximum))
        self.max_iterations.setValue(AnalysisSettings().max_iterations)
        self.max_iterations.setToolTip(spec.help)
        self.free_boundary = QCheckBox("free boundary normals")
        self.move_vertices = QCheckBox("move vertices too (Sect. 5)")
        self.weight_preset = _combo(WEIGHT_PRESET_ITEMS)
        self.weight_preset.setToolTip("weights of the moving-vertex functional: the paper's (Fig. 11), strong "
                                      "fairing that denoises (on open noisy meshes free the boundary normals "
                                      "too: Analysis ▸ Denoise does both), or weak proximity (the vertices "
                                      "remove the residual of meshes with d.o.f. ≤ 0)")
        self.weight_preset.setEnabled(False)
        self.weights = QLineEdit()
        self.weights.setPlaceholderText("overrides, e.g. proximity=0.1")
        self.weights.setToolTip("NAME=VALUE,... on top of the preset: normality, unit, proximity, normal_proximity, "
                                "mesh_fairing, normal_fairing, orthogonality (unit average edge length)")
        self.weights.setEnabled(False)
        self.auto_run = QCheckBox("run when a setting changes")
        self.auto_run.setChecked(True)
        self.run_button = QPushButton("Run")
        self.cancel_button = QPushButton("Cancel")
        self.cancel_button.setEnabled(False)
        self.progress = QProgressBar()
        self.progress.setRange(0, 1)
        self.progress.setValue(0)
        self.progress.setFormat("idle")
        self.progress.setTextVisible(True)
        self.plot = ResidualPlot()
        self.status = QLabel("")
        self.status.setWordWrap(True)

        form = QFormLayout()
        form.addRow("curvatures", self.method)
        form.addRow("initial normals", self.normals)
        form.addRow("normality", self.normality)
        form.addRow("regularisation μ", self.regularization)
        form.addRow(self.exact_normality)
        form.addRow("max iterations", self.max_iterations)
        form.addRow(self.free_boundary)
        form.addRow(self.move_vertices)
        form.addRow("weights", self.weight_preset)
        form.addRow("", self.weights)
        buttons = QHBoxLayout()
        buttons.addWidget(self.run_button)
        buttons.addWidget(self.cancel_button)
        lay = QVBoxLayout(self)
        lay.addLayout(form)
        lay.addWidget(self.auto_run)
        lay.addLayout(buttons)
        lay.addWidget(self.progress)
        lay.addWidget(self.plot)
        lay.addWidget(self.status)
        lay.addStretch(1)

        for c in (self.method, self.normals, self.normality):
            c.currentIndexChanged.connect(self._changed)
        self.max_iterations.valueChanged.connect(self._changed)
        self.regularization.editingFinished.connect(self._changed)
        self.weights.editingFinished.connect(self._changed)
        self.weight_preset.currentIndexChanged.connect(self._changed)
        self.free_boundary.toggled.connect(self._changed)
        self.exact_normality.toggled.connect(self._changed)
        self.move_vertices.toggled.connect(self._update_enabled)
        self.move_vertices.toggled.connect(self._changed)
        self.method.currentIndexChanged.connect(self._update_enabled)
        self.run_button.clicked.connect(self.runRequested)
        self.cancel_button.clicked.connect(self.cancelRequested)
        self._last = None
        self._update_enabled()

    def _update_enabled(self) -> None:
        congruence = self.method.currentData() == "congruence"
        for w in (self.regularization, self.max_iterations, self.free_boundary, self.move_vertices,
                  self.exact_normality):
            w.setEnabled(congruence)
        moving = congruence and self.move_vertices.isChecked()
        self.weights.setEnabled(moving)
        self.weight_preset.setEnabled(moving)
        self.regularization.setEnabled(congruence and not moving)  # μ is the fixed-vertex proximity

    def _changed(self, *args) -> None:
        try:
            s = self.settings()
        except AnalysisError:
            return
        if s != self._last:
            self._last = s
            self.settingsChanged.emit()

    def settings(self) -> AnalysisSettings:
        """The settings shown (raises :class:`AnalysisError` on an invalid entry)."""
        text = self.regularization.text().strip()
        try:
            mu = float(text) if text and text.lower() != "auto" else None
        except ValueError:
            raise AnalysisError(f"regularisation: not a number: {text!r}") from None
        return AnalysisSettings(
            normality=int(self.normality.currentData()),
            normals=str(self.normals.currentData()),
            regularization=mu,
            free_boundary=self.free_boundary.isChecked(),
            method=str(self.method.currentData()),
            max_iterations=int(self.max_iterations.value()),
            move_vertices=self.move_vertices.isChecked(),
            weights=self._weights() if self.move_vertices.isChecked() else (),
            exact_normality=self.exact_normality.isChecked(),
        )

    def _weights(self) -> tuple:
        preset = str(self.weight_preset.currentData())
        text = self.weights.text()
        # the paper's weights are the default: no preset entry, so the settings equal the CLI's
        return parse_weights(text if preset == "paper" else f"{preset},{text}")

    def set_settings(self, s: AnalysisSettings) -> None:
        widgets = (self.method, self.normals, self.normality, self.max_iterations, self.regularization,
                   self.free_boundary, self.move_vertices, self.weights, self.weight_preset, self.exact_normality)
        for w in widgets:
            w.blockSignals(True)
        try:
            _select(self.method, s.method)
            _select(self.normals, s.normals)
            _select(self.normality, s.normality)
            self.max_iterations.setValue(s.max_iterations)
            self.regularization.setText("" if s.regularization is None else f"{s.regularization:g}")
            self.exact_normality.setChecked(s.exact_normality)
            self.free_boundary.setChecked(s.free_boundary)
            self.move_vertices.setChecked(s.move_vertices)
            preset, overrides = split_weight_preset(dict(s.weights))
            _select(self.weight_preset, preset)
            self.weights.setText(",".join(f"{k}={v:g}" for k, v in sorted(overrides.items())))
        finally:
            for w in widgets:
                w.blockSignals(False)
        self._last = s
        self._update_enabled()

    # ------------------------------------------------------------------ run state
    def set_running(self, running: bool) -> None:
        self.cancel_button.setEnabled(running)
        if running:
            self.progress.setRange(0, 0)  # busy until the first iteration
            self.progress.setFormat("loading…")
        else:
            self.progress.setRange(0, 1)
            self.progress.setValue(1)
            self.progress.setFormat("done")

    def show_progress(self, iteration: int, max_iterations: int, c: float, n: float) -> None:
        self.progress.setRange(0, max(max_iterations, 1))
        self.progress.setValue(min(iteration, max_iterations))
        self.progress.setFormat(f"iteration {iteration}/{max_iterations}")
        self.plot.max_iterations = max(max_iterations, 1)
        self.plot.add_point(c, n)


class DisplayPanel(QWidget):
    """Displayed quantity, colour map, symmetric/user/locked range and the histogram."""

    quantityChanged = Signal(str)
    cmapChanged = Signal(str)
    symmetricChanged = Signal(bool)
    rangeEdited = Signal(float, float)  # user range (typed or dragged)
    autoRangeRequested = Signal()
    lockChanged = Signal(bool)
    atChanged = Signal(str)  # "faces" or "vertices"

    def __init__(self, parent=None):
        super().__init__(parent)
        self.quantity = QComboBox()
        for q in QUANTITIES:
            self.quantity.addItem(QUANTITY_LABELS[q], q)
        self.cmap = QComboBox()
        self.cmap.addItem("automatic", "")
        for c in CMAPS:
            self.cmap.addItem(c, c)
        self.symmetric = QCheckBox("symmetric range (0 in the middle)")
        self.symmetric.setChecked(True)
        self.lo = QLineEdit()
        self.hi = QLineEdit()
        for e in (self.lo, self.hi):
            val = QDoubleValidator()
            val.setNotation(QDoubleValidator.Notation.ScientificNotation)
            e.setValidator(val)
            e.setMaximumWidth(110)
        self.auto_button = QPushButton("Auto")
        self.auto_button.setToolTip("robust range from the data (1st–99th percentile)")
        self.lock = QCheckBox("lock range (share one scale between meshes and methods)")
        self.at_vertices = QCheckBox("colour at vertices (smooth: curvatures at the vertices)")
        self.at_vertices.setToolTip("H, K, k1, k2 from the Steiner ratios over each vertex's star (Remark 4.3), "
                                    "interpolated across the faces; the other quantities stay per face")
        self.histogram = HistogramWidget()
        self.legend = QLabel("")
        self.legend.setWordWrap(True)

        form = QFormLayout()
        form.addRow("quantity", self.quantity)
        form.addRow("colour map", self.cmap)
        rng = QHBoxLayout()
        rng.addWidget(self.lo)
        rng.addWidget(QLabel("to"))
        rng.addWidget(self.hi)
        rng.addWidget(self.auto_button)
        form.addRow("range", rng)
        lay = QVBoxLayout(self)
        lay.addLayout(form)
        lay.addWidget(self.symmetric)
        lay.addWidget(self.lock)
        lay.addWidget(self.at_vertices)
        lay.addWidget(self.histogram)
        lay.addWidget(self.legend)
        lay.addStretch(1)

        self.quantity.currentIndexChanged.connect(lambda _: self.quantityChanged.emit(self.current_quantity()))
        self.cmap.currentIndexChanged.connect(lambda _: self.cmapChanged.emit(self.cmap.currentData() or ""))
        self.symmetric.toggled.connect(self.symmetricChanged)
        self.lock.toggled.connect(self.lockChanged)
        self.at_vertices.toggled.connect(lambda _: self.atChanged.emit(self.colour_at()))
        self.auto_button.clicked.connect(self.autoRangeRequested)
        self.lo.editingFinished.connect(self._typed)
        self.hi.editingFinished.connect(self._typed)
        self.histogram.rangeCommitted.connect(self.rangeEdited)

    def current_quantity(self) -> str:
        return str(self.quantity.currentData())

    def set_quantity(self, q: str) -> None:
        _select(self.quantity, q)

    def colour_at(self) -> str:
        """``"vertices"`` when the smooth vertex colouring is on, else ``"faces"`` (SceneOptions.at)."""
        return "vertices" if self.at_vertices.isChecked() else "faces"

    def _typed(self) -> None:
        try:
            lo, hi = float(self.lo.text()), float(self.hi.text())
        except ValueError:
            return
        if hi > lo and (lo, hi) != getattr(self, "_shown", None):
            self.rangeEdited.emit(lo, hi)

    def show_range(self, lo: float, hi: float) -> None:
        self._shown = (float(f"{lo:.6g}"), float(f"{hi:.6g}"))
        self.lo.setText(f"{lo:.6g}")
        self.hi.setText(f"{hi:.6g}")

    def set_lock(self, locked: bool) -> None:
        self.lock.blockSignals(True)
        self.lock.setChecked(locked)
        self.lock.blockSignals(False)

    def set_symmetric(self, on: bool) -> None:
        self.symmetric.blockSignals(True)
        self.symmetric.setChecked(on)
        self.symmetric.blockSignals(False)


class OverlayPanel(QWidget):
    """Mesh edges, normal glyphs, principal crosses, traced lines and the offset mesh ``A^t``."""

    changed = Signal()
    linesChanged = Signal()

    SLIDER = OFFSET_STEPS

    def __init__(self, parent=None):
        super().__init__(parent)
        self.edges = QCheckBox("mesh edges")
        self.normals = QCheckBox("congruence vectors e_i")
        self.crosses = QCheckBox("principal directions (k1 black, k2 brown)")
        self.lines = QComboBox()
        self.lines.addItem("no lines", "")
        self.lines.addItem("principal lines", "principal")
        self.lines.addItem("asymptotic lines (K < 0)", "asymptotic")
        self.density = QSpinBox()
        self.density.setRange(5, 200)
        self.density.setValue(30)
        self.density.setSuffix(" per diagonal")
        self.density.setToolTip("line spacing = bounding-box diagonal / this number")
        self.offset = QCheckBox("offset mesh A^t = a + t e")
        self.t_slider = QSlider(Qt.Orientation.Horizontal)
        self.t_slider.setRange(-self.SLIDER, self.SLIDER)
        self.t_slider.setValue(self.SLIDER // 10)
        self.t_label = QLabel("t = 0")
        self.t_max = 1.0
        self.lines_status = QLabel("")

        form = QFormLayout()
        form.addRow(self.lines)
        form.addRow("density", self.density)
        lay = QVBoxLayout(self)
        lay.addWidget(self.edges)
        lay.addWidget(self.normals)
        lay.addWidget(self.crosses)
        lay.addLayout(form)
        lay.addWidget(self.lines_status)
        lay.addWidget(self.offset)
        row = QHBoxLayout()
        row.addWidget(self.t_slider)
        row.addWidget(self.t_label)
        lay.addLayout(row)
        lay.addStretch(1)

        for c in (self.edges, self.normals, self.crosses, self.offset):
            c.toggled.connect(self.changed)
        self.t_slider.valueChanged.connect(self._t_moved)
        self.lines.currentIndexChanged.connect(self.linesChanged)
        self.density.valueChanged.connect(self.linesChanged)
        self._t_moved()

    def set_t_max(self, t_max: float) -> None:
        self.t_max = float(t_max)
        self._update_t_label()

    def t(self) -> float:
        return self.t_slider.value() / self.SLIDER * self.t_max

    def _update_t_label(self) -> None:
        self.t_label.setText(f"t = {self.t():.3g}")

    def _t_moved(self, *args) -> None:
        self._update_t_label()
        if self.offset.isChecked():
            self.changed.emit()

    def lines_kind(self) -> str:
        return str(self.lines.currentData() or "")

    def set_lines_kind(self, kind: str | None) -> None:
        _select(self.lines, kind or "")
