"""The face lab window (``congviz lab``, Tools ▸ Face lab, the inspector's "Open in lab").

One face ``a_1 a_2 a_3`` with vectors ``e_i`` in a VTK viewport: sphere widgets on the tips
``b_i = a_i + e_i`` (and, optionally, on the ``a_i``) drag the congruence; the objects of
:mod:`congviz.scene.lab` follow live (updates coalesced on a zero-delay timer, the latest position
wins; while dragging the render runs in the next event-loop turn and the numbers in the turn after
it, so the loop is never blocked by a whole update in one piece); the viewport is a native VTK
window where Qt runs on X11 (:mod:`congviz.app.native_view`: no compose of the whole window per
frame); the numbers of
:func:`congviz.core.lab.lab_numbers` sit in a side panel that paints them itself (no relayout);
"Make it normal" animates :func:`congviz.core.lab.make_normal`; the guided tour
(:data:`congviz.core.lab.TOUR`) steps through Sect. 2-3. Qt imports go through ``qtpy``.
"""

from __future__ import annotations

import time

import numpy as np
from qtpy.QtCore import QPoint, QRect, Qt, QTimer, Signal
from qtpy.QtGui import QImage, QPainter
from qtpy.QtWidgets import (
    QApplication,
    QCheckBox,
    QComboBox,
    QDockWidget,
    QFileDialog,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QLabel,
    QMainWindow,
    QMessageBox,
    QPushButton,
    QSlider,
    QTextBrowser,
    QVBoxLayout,
    QWidget,
)

from congviz.app.lab_numbers import NumbersPanel, numbers_rows
from congviz.app.native_view import make_viewport
from congviz.app.qtutil import check_only
from congviz.core import lab as core_lab
from congviz.core.atomic import OutputError, atomic_write
from congviz.core.lab import LAB_OBJECTS, PRESET_NAMES, PRESETS, TOUR, LabState, lab_numbers, make_normal
from congviz.scene.lab import LabScene, apply_camera, camera_of, default_camera, parabola_camera, parabola_lambda
from congviz.scene.render import write_png

TOUR_INTRO = ("Guided tour",
              f"<p>{len(TOUR)} short steps through Sections 2-3 of the paper, one object at a time. Each step "
              "shows its objects and sets the view; you can drag the handles and move λ at any point. "
              "Press <b>Next</b> to begin.</p>")
LAM_RANGE = 3.0  #: the λ slider spans ±LAM_RANGE (in units where |e| = 1)
SLIDER = 600
ANIMATION_MS = 600
ANIMATION_STEPS = 12
HANDLE_RESOLUTION = 30  #: the handle spheres' theta and phi resolution (pyvista's default) ...
HANDLE_DRAG_RESOLUTION = 8  #: ... and while dragging (llvmpipe pays per triangle: 12 cost ~1 ms more a frame)


class LabWindow(QMainWindow):
    """The face lab. ``state`` is the current :class:`~congviz.core.lab.LabState`."""

    stateChanged = Signal()

    def __init__(self, state: LabState | None = None, parent=None, mesh_face=None, native: bool | None = None):
        super().__init__(parent)

        self.setWindowTitle("congviz — face lab")
        self.state = state if state is not None else LabState.from_preset("generic")
        core_lab.check_face(self.state.a, self.state.e, "lab")
        #: (a, e) of a face of the loaded mesh (the "mesh face" preset), if any
        self.mesh_face = mesh_face
        # a native VTK child window where Qt runs on X11 (no compose of the whole window per frame),
        # else pyvistaqt's QtInteractor; no multisampling either way (llvmpipe pays per sample)
        self.plotter = make_viewport(self, native)
        self.plotter.set_background("white")
        self.plotter.add_axes()
        self.plotter.setMinimumWidth(480)  # the picture first: the docks give way in small windows
        self.setCentralWidget(self.plotter)

        self.scene = LabScene(self.plotter)
        self.numbers: dict = {}
        self.rows: list = []
        self.update_times: list[float] = []
        self.update_split: list[tuple[float, float]] = []
        self.closed = False
        self._pending = False
        self._anim = None
        self._timer = QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(0)
        self._timer.timeout.connect(self._do_update)
        self._render_pending = False
        self._t_compute = 0.0
        self._render_timer = QTimer(self)
        self._render_timer.setSingleShot(True)
        self._render_timer.setInterval(0)
        self._render_timer.timeout.connect(self._do_render)
        self._numbers_pending = False
        self.numbers_times: list[float] = []
        self._numbers_timer = QTimer(self)
        self._numbers_timer.setSingleShot(True)
        self._numbers_timer.setInterval(0)
        self._numbers_timer.timeout.connect(self._do_numbers)
        self._anim_timer = QTimer(self)
        self._anim_timer.timeout.connect(self._anim_step)
        self._build_panels()
        self._build_menus()
        self.tip_widgets: list = []
        self.base_widgets: list = []
        self._make_widgets()
        self.refresh()

        apply_camera(self.plotter, self.state.camera or default_camera(self.state))
        self.plotter.render()

    # ------------------------------------------------------------------ layout
    def _build_panels(self) -> None:
        side = QWidget()
        lay = QVBoxLayout(side)
        top = QFormLayout()
        self.preset = QComboBox()
        for name in PRESET_NAMES:
            self.preset.addItem(f"{name}: {PRESETS[name][0]}", name)
        self.preset.addItem("mesh face: the face opened from the app", "mesh")
        if self.mesh_face is None:
            self.preset.model().item(self.preset.count() - 1).setEnabled(False)
        self.preset.setCurrentIndex(max(0, self.preset.findData(self.state.preset or "generic")))
        self.preset.activated.connect(lambda i: self.load_preset(self.preset.itemData(i)))
        top.addRow("preset", self.preset)
        self.version = QComboBox()
        for v, label in ((1, "version 1 (Eqs. 6, 7)"), (2, "version 2 (Eqs. 6*, 7*)"), (3, "version 3 (Eq. 11)")):
            self.version.addItem(label, v)
        self.version.setCurrentIndex(self.state.version - 1)
        self.version.currentIndexChanged.connect(self._version_changed)
        top.addRow("normality", self.version)
        self.line = QComboBox()
        self.line.addItem("barycenter line L(1/3, 1/3)", "barycenter")
        self.line.addItem("normal line N_λ ⟂ P_λ", "normal")
        self.line.setCurrentIndex(core_lab.LINES.index(self.state.line))
        self.line.currentIndexChanged.connect(self._line_changed)
        top.addRow("focal points on", self.line)
        self.lam_slider = QSlider(Qt.Horizontal)
        self.lam_slider.setRange(-SLIDER, SLIDER)
        self.lam_label = QLabel()
        self.lam_label.setMinimumWidth(70)
        row = QHBoxLayout()
        row.addWidget(self.lam_slider, 1)
        row.addWidget(self.lam_label)
        top.addRow("λ of P_λ", row)
        self._set_slider(self.state.lam)
        self.lam_slider.valueChanged.connect(self._lam_moved)
        self.lam_slider.sliderPressed.connect(lambda: self.set_dragging(True))
        self.lam_slider.sliderReleased.connect(lambda: self.set_dragging(False))
        lay.addLayout(top)

        self.normal_button = QPushButton("Make it normal")
        self.normal_button.setToolTip("smallest change of the e_i (least squares, unit length kept) after which the "
                                      "chosen normality condition holds exactly; animated")
        self.normal_button.clicked.connect(lambda: self.make_normal())
        self.move_bases = QCheckBox("handles on the a_i too")
        self.move_bases.toggled.connect(self._toggle_bases)
        row = QHBoxLayout()
        row.addWidget(self.normal_button)
        row.addWidget(self.move_bases)
        lay.addLayout(row)

        box = QGroupBox("show")
        bl = QVBoxLayout(box)
        self.checks: dict[str, QCheckBox] = {}
        for key, label, _ in LAB_OBJECTS:
            c = QCheckBox(label)
            c.setChecked(key in set(self.state.visible))
            c.toggled.connect(self._visible_changed)
            self.checks[key] = c
            bl.addWidget(c)
        lay.addWidget(box)
        self.numbers_panel = NumbersPanel()
        nb = QGroupBox("numbers")
        QVBoxLayout(nb).addWidget(self.numbers_panel)
        lay.addWidget(nb)
        lay.addStretch(1)
        side.setMaximumWidth(460)
        dock = QDockWidget("Lab", self)
        dock.setObjectName("lab_controls")
        dock.setWidget(side)
        dock.setFeatures(QDockWidget.DockWidgetMovable | QDockWidget.DockWidgetFloatable)
        self.addDockWidget(Qt.LeftDockWidgetArea, dock)

        tour = QWidget()
        tl = QVBoxLayout(tour)
        self.tour_text = QTextBrowser()
        self.tour_text.setOpenExternalLinks(False)
        tl.addWidget(self.tour_text, 1)
        row = QHBoxLayout()
        self.tour_prev = QPushButton("◀ Back")
        self.tour_next = QPushButton("Next ▶")
        self.tour_step_label = QLabel()
        row.addWidget(self.tour_prev)
        row.addWidget(self.tour_step_label, 1, Qt.AlignCenter)
        row.addWidget(self.tour_next)
        tl.addLayout(row)
        self.tour_prev.clicked.connect(lambda: self.tour_go(self.tour_step - 1))
        self.tour_next.clicked.connect(lambda: self.tour_go(self.tour_step + 1))
        tour.setMaximumWidth(340)
        self.tour_dock = QDockWidget("Guided tour", self)
        self.tour_dock.setObjectName("lab_tour")
        self.tour_dock.setWidget(tour)
        self.addDockWidget(Qt.RightDockWidgetArea, self.tour_dock)
        self.tour_step = -1  # the introduction; the steps are 0 .. len(TOUR) - 1
        self._show_tour_text()

    def _build_menus(self) -> None:
        m = self.menuBar().addMenu("&File")
        m.addAction("&Save state…", self.save_state_dialog, "Ctrl+S")
        m.addAction("&Open state…", self.open_state_dialog, "Ctrl+O")
        m.addAction("&Export screenshot…", self.export_dialog, "Ctrl+E")
        m.addSeparator()
        m.addAction("&Close", self.close, "Ctrl+W")
        m = self.menuBar().addMenu("&Lab")
        for v in (1, 2, 3):
            m.addAction(f"Make it normal, version {v}", lambda v=v: self.make_normal(v))
        m.addAction("&Reset view", self.reset_view, "R")
        m.addAction("Show the guided &tour", self.tour_dock.show)

    # ------------------------------------------------------------------ handles
    def _make_widgets(self) -> None:
        L = float(np.mean(np.linalg.norm(self.state.a - np.roll(self.state.a, 1, axis=0), axis=1)))
        r = 0.06 * L
        a, e = self.state.a, self.state.e
        self.tip_widgets = [self.plotter.add_sphere_widget(
            self._tip_moved, center=a[i] + e[i], radius=r, color="crimson", selected_color="yellow",
            indices=[i], pass_widget=False, test_callback=False, interaction_event="always") for i in range(3)]
        for w in self.tip_widgets:
            self._observe_drag(w)
        self.base_widgets = []

    def _observe_drag(self, w) -> None:
        w.AddObserver("StartInteractionEvent", lambda *_: self.set_dragging(True))
        w.AddObserver("EndInteractionEvent", lambda *_: self.set_dragging(False))

    def set_dragging(self, on: bool) -> None:
        """A drag starts (coarse, wireframe heavy surfaces) or ends (full detail, redrawn)."""
        if bool(on) == self.dragging:
            return
        self.dragging = bool(on)
        self.scene.set_interactive(self.dragging)
        # coarser handle spheres while dragging (3 lit 30×30 spheres cost ~2 ms per llvmpipe frame, 12×12 ~1 ms)
        res = HANDLE_DRAG_RESOLUTION if self.dragging else HANDLE_RESOLUTION
        for w in self.tip_widgets + self.base_widgets:
            w.SetThetaResolution(res)
            w.SetPhiResolution(res)
        if not self.dragging:
            self.request_update()

    dragging = False

    def _toggle_bases(self, on: bool) -> None:
        if on and not self.base_widgets:
            L = float(np.mean(np.linalg.norm(self.state.a - np.roll(self.state.a, 1, axis=0), axis=1)))
            self.base_widgets = [self.plotter.add_sphere_widget(
                self._base_moved, center=self.state.a[i], radius=0.05 * L, color="steelblue",
                selected_color="yellow", indices=[i], test_callback=False, interaction_event="always")
                for i in range(3)]
            for w in self.base_widgets:
                self._observe_drag(w)
        for w in self.base_widgets:
            w.On() if on else w.Off()
        self.plotter.render()

    def _sync_widgets(self) -> None:
        a, e = self.state.a, self.state.e
        for i, w in enumerate(self.tip_widgets):
            w.SetCenter(*(a[i] + e[i]))
        for i, w in enumerate(self.base_widgets):
            w.SetCenter(*a[i])

    def _tip_moved(self, point, index=None) -> None:
        i = int(index) if index is not None else 0
        b = np.asarray(point, dtype=float)
        e = self.state.e.copy()
        e[i] = b - self.state.a[i]
        if np.linalg.norm(e[i]) <= 1e-9:
            return
        self.state.e = e
        self.state.preset = None
        self.request_update()

    def _base_moved(self, point, index=None) -> None:
        i = int(index) if index is not None else 0
        a = self.state.a.copy()
        b = a[i] + self.state.e[i]
        a[i] = np.asarray(point, dtype=float)
        try:
            core_lab.check_face(a, self.state.e)
        except core_lab.LabStateError:
            return  # a degenerate triangle: ignore this position
        self.state.a = a
        self.state.e = self.state.e.copy()
        self.state.e[i] = b - a[i]  # keep the tip where it is
        self.state.preset = None
        self.request_update()

    def move_handle(self, i: int, point, base: bool = False) -> None:
        """Move handle ``i`` (a tip ``b_i``, or ``a_i`` with ``base``) as a drag would (tests, scripts)."""
        w = (self.base_widgets if base else self.tip_widgets)[i]
        w.SetCenter(*np.asarray(point, dtype=float))
        (self._base_moved if base else self._tip_moved)(w.GetCenter(), i)

    # ------------------------------------------------------------------ updates
    def request_update(self) -> None:
        """Coalesce updates: one refresh per event-loop turn however many drag events arrive."""
        if not self._pending:
            self._pending = True
            self._timer.start()

    def _do_update(self) -> None:
        self._pending = False
        # while dragging, the render and then the numbers run in the next event-loop turns: the loop
        # is never blocked by a whole update in one piece, and mouse moves in between are taken in
        self.refresh(render=not self.dragging)

    @property
    def busy(self) -> bool:
        """An update, its render or its numbers are still queued."""
        return self._pending or self._render_pending or self._numbers_pending

    def refresh(self, render: bool = True) -> None:
        """Recompute the objects and numbers of :attr:`state` and render (the update timed by the bench);
        ``render=False`` (a drag frame): only the objects now, the render in the next event-loop turn
        and the numbers in the turn after it (the picture first; the numbers follow within a turn)."""
        if self.closed:
            return
        t0 = time.perf_counter()
        self.scene.update(self.state)
        self._t_compute = time.perf_counter() - t0
        if render:
            self._numbers_timer.stop()
            self._numbers_pending = False
            self._update_numbers()
            self._render_timer.stop()
            self._do_render()
        elif not self._render_pending:
            self._render_pending = True
            self._render_timer.start()
        self.stateChanged.emit()

    def _update_numbers(self) -> None:
        """The numbers of :attr:`state` into :attr:`numbers`, :attr:`rows` and the panel."""
        t0 = time.perf_counter()
        self.numbers = lab_numbers(self.state)
        self.rows = numbers_rows(self.numbers, self.state.version)
        self.numbers_panel.set_rows(self.rows)
        self.numbers_times.append(time.perf_counter() - t0)

    def _do_numbers(self) -> None:
        self._numbers_pending = False
        if not self.closed:
            self._update_numbers()

    def _do_render(self) -> None:
        self._render_pending = False
        if self.closed:
            return
        t1 = time.perf_counter()
        self.plotter.render()
        t2 = time.perf_counter()
        self.update_times.append(self._t_compute + t2 - t1)
        self.update_split.append((self._t_compute, t2 - t1))  # (objects, render)
        if self.dragging and not self._numbers_pending:  # the numbers of this frame, next turn
            self._numbers_pending = True
            self._numbers_timer.start()

    def text(self, label: str) -> str:
        return dict(self.rows).get(label, "")

    def _set_slider(self, lam: float) -> None:
        self.lam_slider.blockSignals(True)
        self.lam_slider.setValue(int(round(np.clip(lam / LAM_RANGE, -1, 1) * SLIDER)))
        self.lam_slider.blockSignals(False)
        self.lam_label.setText(f"λ = {lam:.3g}")

    def set_lam(self, lam: float) -> None:
        self.state.lam = float(lam)
        self._set_slider(self.state.lam)
        self.request_update()

    def _lam_moved(self, value: int) -> None:
        self.state.lam = value / SLIDER * LAM_RANGE
        self.lam_label.setText(f"λ = {self.state.lam:.3g}")
        self.request_update()

    def _visible_changed(self, *_):
        self.state.visible = tuple(k for k, c in self.checks.items() if c.isChecked())
        self.request_update()

    def set_visible(self, keys) -> None:
        check_only(self.checks, keys)
        self._visible_changed()

    def _version_changed(self, i: int) -> None:
        self.state.version = int(self.version.itemData(i))
        self.request_update()

    def _line_changed(self, i: int) -> None:
        self.state.line = self.line.itemData(i)
        self.request_update()

    # ------------------------------------------------------------------ presets, state
    def set_state(self, state: LabState, camera: bool = True) -> None:
        core_lab.check_face(state.a, state.e, "lab")
        self._stop_animation()
        self.state = state.copy()
        self._set_slider(self.state.lam)
        for w, val in ((self.version, self.state.version - 1), (self.line, core_lab.LINES.index(self.state.line))):
            w.blockSignals(True)
            w.setCurrentIndex(val)
            w.blockSignals(False)
        check_only(self.checks, self.state.visible)
        if self.state.preset in PRESET_NAMES:
            self.preset.setCurrentIndex(self.preset.findData(self.state.preset))
        self._sync_widgets()
        self.refresh()
        if camera:
            self.reset_view(self.state.camera)

    def load_preset(self, name: str) -> None:
        if name == "mesh":
            if self.mesh_face is None:
                return
            a, e = self.mesh_face
            st = self.state.copy(preset=None)
            st.a, st.e = np.array(a, dtype=float), np.array(e, dtype=float)
        else:
            a, e = core_lab.preset_face(name, self.state.seed)
            st = self.state.copy(preset=name)
            st.a, st.e = a, e
        st.camera = None
        self.set_state(st)

    def current_state(self) -> LabState:
        """The state with the current camera (what File ▸ Save state writes)."""
        return self.state.copy(camera=camera_of(self.plotter))

    def reset_view(self, camera=None) -> None:
        apply_camera(self.plotter, camera or default_camera(self.state))
        self.plotter.render()

    def save_state(self, path) -> None:
        core_lab.save_state(self.current_state(), path)

    def save_state_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Save lab state", "lab.json", "Lab state (*.json)")
        if path:
            try:
                self.save_state(path)
            except OSError as exc:
                QMessageBox.critical(self, "Save state", str(exc))

    def open_state_dialog(self) -> None:
        path, _ = QFileDialog.getOpenFileName(self, "Open lab state", "", "Lab state (*.json)")
        if path:
            try:
                self.set_state(core_lab.load_state(path))
            except core_lab.LabStateError as exc:
                QMessageBox.critical(self, "Open state", str(exc))

    def export_dialog(self) -> None:
        path, _ = QFileDialog.getSaveFileName(self, "Export screenshot", "lab.png", "PNG (*.png)")
        if path:
            img = self.screenshot()
            try:
                atomic_write(path, lambda tmp: write_png(tmp, img))
            except OutputError as exc:
                QMessageBox.critical(self, "Export screenshot", str(exc))

    def screenshot(self) -> np.ndarray:
        self.plotter.render()
        return np.asarray(self.plotter.screenshot(None, return_img=True))

    def grab_window(self):
        """The whole window as a ``QImage``, the 3D view included (``QWidget.grab`` cannot read a
        native GL child window: its area is painted from :meth:`screenshot`)."""
        img = self.grab().toImage()
        shot = np.ascontiguousarray(self.screenshot()[:, :, :3], dtype=np.uint8)
        h, w = shot.shape[:2]
        view = QImage(shot.data, w, h, 3 * w, QImage.Format_RGB888)
        ratio = img.devicePixelRatio() if hasattr(img, "devicePixelRatio") else 1.0
        at = self.plotter.mapTo(self, QPoint(0, 0))
        p = QPainter(img)
        p.drawImage(QRect(at.x(), at.y(), int(round(w / ratio)), int(round(h / ratio))), view)
        p.end()
        return img

    # ------------------------------------------------------------------ make it normal
    def make_normal(self, version: int | None = None, animate: bool = True) -> core_lab.MakeNormalResult:
        """Solve :func:`~congviz.core.lab.make_normal` for ``version`` (default: the chosen one) and move
        the vectors there (animated over :data:`ANIMATION_MS` unless ``animate`` is False)."""
        v = int(version or self.state.version)
        if v != self.state.version:
            self.version.setCurrentIndex(v - 1)
        self._stop_animation()
        res = make_normal(self.state.a, self.state.e, v)
        if not res.converged:
            QMessageBox.warning(self, "Make it normal", f"the solver did not converge (residual {res.residual:.2e})")
        e_old = self.state.e.copy()
        self.state.preset = None  # no longer the preset's face
        if animate:
            self._anim = (e_old, res.e, 0)
            self._anim_timer.start(ANIMATION_MS // ANIMATION_STEPS)
        else:
            self.state.e = res.e.copy()
            self._sync_widgets()
            self.refresh()
        self.last_make_normal = res
        return res

    @property
    def animating(self) -> bool:
        return self._anim is not None

    def _anim_step(self) -> None:
        if self._anim is None:
            self._anim_timer.stop()
            return
        e_old, e_new, k = self._anim
        k += 1
        t = k / ANIMATION_STEPS
        self.state.e = core_lab.interpolate_vectors(e_old, e_new, t)
        self._anim = None if k >= ANIMATION_STEPS else (e_old, e_new, k)
        if self._anim is None:
            self._anim_timer.stop()
            self.state.e = e_new.copy()
        self._sync_widgets()
        self.refresh()

    def _stop_animation(self) -> None:
        if self._anim is not None:
            _, e_new, _ = self._anim
            self._anim = None
            self._anim_timer.stop()
            self.state.e = e_new.copy()

    # ------------------------------------------------------------------ tour
    def _show_tour_text(self) -> None:
        if self.tour_step < 0:
            title, text = TOUR_INTRO
        else:
            title, text, *_ = TOUR[self.tour_step]
        self.tour_text.setHtml(f"<h3>{title}</h3>{text}")
        self.tour_step_label.setText("start" if self.tour_step < 0 else f"{self.tour_step + 1} / {len(TOUR)}")
        self.tour_prev.setEnabled(self.tour_step > 0)
        self.tour_next.setEnabled(self.tour_step < len(TOUR) - 1)

    def tour_go(self, step: int) -> None:
        """Show tour step ``step``: its text, its objects, its λ, and a fresh view."""
        self.tour_step = int(np.clip(step, 0, len(TOUR) - 1))
        _, _, visible, lam, view = TOUR[self.tour_step]
        self._show_tour_text()
        if lam == "parabola":  # where r_λ's vertex is near P_λ's triangle (else the old fixed λ)

            lam = parabola_lambda(self.state.a, self.state.e, LAM_RANGE)
            lam = 0.6 if lam is None else lam
        if lam is not None:
            self.state.lam = float(lam)
            self._set_slider(self.state.lam)
        self.set_visible(visible)
        self.refresh()
        self.reset_view(tour_camera(self.state, view))

    # ------------------------------------------------------------------ closing
    def closeEvent(self, event) -> None:
        self._stop_animation()
        self._timer.stop()
        self._render_timer.stop()
        self._numbers_timer.stop()
        if not self.closed:
            self.closed = True
            for w in self.tip_widgets + self.base_widgets:
                w.Off()
            self.plotter.close()
        super().closeEvent(event)


def tour_camera(state: LabState, view: str) -> dict:
    """The tour's views: ``"side"`` the default view, ``"far"`` the same direction from 1.7× as far
    (for the steps whose objects reach the focal points and beyond), ``"parabola"`` the same
    direction framing the face, ``P_λ`` and the vertex region of ``r_λ``."""
    if view == "parabola":
        return parabola_camera(state)
    cam = default_camera(state)
    if view == "far":
        f, p = np.asarray(cam["focal_point"]), np.asarray(cam["position"])
        cam = {**cam, "position": (f + 1.7 * (p - f)).tolist()}
    return cam


def face_from_analysis(analysis, face: int):
    """``(a, e)`` of ``face`` of an analysis (the inspector's "Open in lab")."""
    f = analysis.mesh.faces[int(face)]
    return np.array(analysis.mesh.vertices[f], dtype=float), np.array(analysis.normals[f], dtype=float)


def scaled_face(a, e):
    """The face moved to its barycenter and scaled to unit mean edge length, ``e`` kept: a similarity
    of the congruence (``x/L = a/L + (λ/L) e``), so λ and 1/k come out in edge lengths."""
    a = np.asarray(a, dtype=float)
    L = float(np.mean(np.linalg.norm(a - np.roll(a, 1, axis=0), axis=1)))
    return (a - a.mean(axis=0)) / L, np.array(e, dtype=float)


def open_lab(parent=None, face=None, version: int = 2) -> LabWindow:
    """Open a lab window; ``face`` = ``(a, e)`` starts from that face (the "mesh face" preset)."""
    if face is not None:
        a, e = scaled_face(*face)
        st = LabState(a=a, e=e, version=int(version), preset=None)
        win = LabWindow(st, parent, mesh_face=(st.a.copy(), st.e.copy()))
        win.preset.setCurrentIndex(win.preset.findData("mesh"))
        win.setWindowTitle("congviz — face lab (mesh face at unit mean edge length: curvatures × edge length)")
    else:
        win = LabWindow(None, parent)
    win.setAttribute(Qt.WA_DeleteOnClose, False)
    win.resize(1400, 900)
    win.show()
    return win


def run_lab(state: LabState, screenshot=None, size=(1400, 900)) -> int:
    """Run the lab as an application (``congviz lab``); ``screenshot``: save one and quit."""

    app = QApplication.instance() or QApplication(["congviz-lab"])
    win = LabWindow(state)
    win.resize(*size)
    win.show()
    if screenshot:
        def shoot():
            img = win.screenshot()
            atomic_write(screenshot, lambda tmp: write_png(tmp, img))
            win.close()
            app.quit()

        QTimer.singleShot(500, shoot)
    return int(app.exec_() if hasattr(app, "exec_") else app.exec())
