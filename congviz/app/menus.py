"""The window's menu bar (File, Analysis, View, Tools, Help), built from the window's public actions.

:func:`build_menus` only creates menus and actions and connects them to the window's methods; it
sets the attributes the window and the tests use (``act_open``, ``recent_menu``, ``samples_menu``,
``act_save``, ``act_export``, ``act_export_lines``, ``act_export_data``, ``act_compare``,
``quantity_actions``, ``up_actions``, ``act_lab``, ``act_minimal``).
"""

from __future__ import annotations

from qtpy.QtWidgets import QAction, QActionGroup, QMessageBox

from congviz import __version__
from congviz.app.minimal import minimal_search_for
from congviz.app.sources import sample_sources
from congviz.app.viewport import VIEWS
from congviz.scene.mesh import QUANTITIES
from congviz.scene.up import UP_RULE


def build_menus(win) -> None:
    """The menu bar of ``win`` (a :class:`~congviz.app.window.MainWindow`)."""
    mb = win.menuBar()
    m = mb.addMenu("&File")
    win.act_open = m.addAction("&Open…", win.open_dialog, "Ctrl+O")
    win.recent_menu = m.addMenu("Open &Recent")
    win.samples_menu = m.addMenu("&Samples")
    for s in sample_sources():
        win.samples_menu.addAction(s.label, lambda s=s: win.open_source(s))
    m.addSeparator()
    win.act_save = m.addAction("&Save results…", win.files.save_dialog, "Ctrl+S")
    win.act_export = m.addAction("&Export screenshot…", win.files.export_dialog, "Ctrl+E")
    win.act_export_lines = m.addAction("Export &lines (.vtp)…", win.files.export_lines_dialog)
    win.act_export_data = m.addAction("Export &data for ParaView / tables (.vtp, .csv)…", win.files.export_data_dialog)
    m.addSeparator()
    m.addAction("Open se&ssion…", win.files.open_session_dialog, "Ctrl+Shift+O")
    m.addAction("Save sess&ion…", win.files.save_session_dialog, "Ctrl+Shift+S")
    m.addSeparator()
    m.addAction("&Quit", win.close, "Ctrl+Q")
    win.prefs.update_recent_menu()

    m = mb.addMenu("&Analysis")
    m.addAction("&Run", win.run, "F5")
    m.addAction("&Cancel", win.cancel, "Esc")
    m.addSeparator()
    act = m.addAction("&Denoise: move vertices with the 'denoise' weights (Fig. 11)", win.denoise)
    act.setToolTip("sets move vertices, the 'denoise' weight preset and free boundary normals, then runs")
    m.addSeparator()
    win.act_minimal = m.addAction("Look for an H = 0 normal congruence (minimal surfaces)…",
                                  lambda: minimal_search_for(win).run())
    win.act_minimal.setToolTip("the paper's open question: normality + Σ H² + proximity on the fixed mesh "
                               "(congviz minimal)")

    m = mb.addMenu("&View")
    m.addAction("&Reset camera", win.camera.reset, "R")
    views = m.addMenu("Standard &views")
    for name, label in VIEWS:
        views.addAction(label, lambda n=name: win.camera.standard_view(n))
    up = m.addMenu("&Up axis")
    up_group = QActionGroup(win)  # parented to the window: kept alive by it
    win.up_actions = {}
    up.setToolTipsVisible(True)
    for axis, label in (("y", "+Y up (OBJ, PLY, OFF, glTF, scans)"), ("z", "+Z up (STL, CAD)"), ("x", "+X up")):
        act = QAction(label, win, checkable=True)
        act.setToolTip(f"remembered for the file open; a file opens by default {UP_RULE}")
        act.setChecked(axis == win.viewport.up)
        act.triggered.connect(lambda _=False, a=axis: win.camera.set_up_axis(a))
        up_group.addAction(act)
        up.addAction(act)
        win.up_actions[axis] = act
    m.addAction("&Zoom to the selected face", win.zoom_to_face, "Z")
    m.addAction("&Copy camera", win.camera.copy, "Ctrl+Shift+C")
    m.addAction("&Paste camera", win.camera.paste, "Ctrl+Shift+V")
    m.addSeparator()
    win.act_compare = QAction("Co&mpare mode (linked views)", win, checkable=True)
    win.act_compare.setShortcut("Ctrl+M")
    win.act_compare.toggled.connect(win.set_compare_mode)
    m.addAction(win.act_compare)
    m.addSeparator()
    qm = m.addMenu("&Quantity")
    group = QActionGroup(win)
    win.quantity_actions = {}
    for i, q in enumerate(QUANTITIES):
        a = QAction(q, win, checkable=True)
        a.setShortcut(f"Ctrl+{i + 1}")
        a.triggered.connect(lambda _=False, q=q: win.set_quantity(q))
        group.addAction(a)
        qm.addAction(a)
        win.quantity_actions[q] = a
    win.quantity_actions["H"].setChecked(True)
    m.addSeparator()
    for dock in win.docks:
        m.addAction(dock.toggleViewAction())

    m = mb.addMenu("&Tools")
    win.act_lab = m.addAction("Face &lab (Sect. 2-3 by hand)…", win.open_lab, "Ctrl+L")

    m = mb.addMenu("&Help")
    m.addAction("Sign &conventions", lambda: show_conventions(win))
    m.addAction("&About congviz", lambda: show_about(win))


def show_conventions(parent) -> None:
    QMessageBox.information(
        parent, "Sign conventions",
        "Normals point outward on closed meshes (along the face winding on open ones).\n"
        "With the paper's Steiner formula dA^t/dA^0 = 1 − 2tH + t²K, a sphere of radius R has\n"
        "H = −1/R and K = 1/R²; k1 ≥ k2, k1 + k2 = 2H, k1·k2 = K.\n"
        "Residuals c and n are at unit average edge length; curvatures in the mesh's units.")


def show_about(parent) -> None:
    QMessageBox.about(parent, "About congviz",
                      f"congviz {__version__}\nDiscrete normal congruences and face curvatures of triangle "
                      "meshes (Sun, Jiang, Wallner, Pottmann).")

