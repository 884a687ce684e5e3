"""Small Qt helpers shared by the panels and windows (no state of their own)."""

from __future__ import annotations

from qtpy.QtCore import QSignalBlocker
from qtpy.QtWidgets import QDockWidget, QScrollArea


def check_only(boxes: dict, keys) -> None:
    """Check the boxes of ``boxes`` (name → QCheckBox) whose names are in ``keys``, uncheck the rest,
    without emitting their signals (the caller announces the change once)."""
    keys = set(keys)
    for name, box in boxes.items():
        blocker = QSignalBlocker(box)
        box.setChecked(name in keys)
        blocker.unblock()


def add_dock(win, title: str, panel, area) -> QDockWidget:
    """``panel`` in a movable, floatable, closable dock ``title`` of the main window ``win`` at
    ``area``, scrolling when the dock is shorter than the panel."""
    dock = QDockWidget(title, win)
    dock.setObjectName(f"dock_{title}")
    scroll = QScrollArea()
    scroll.setWidget(panel)
    scroll.setWidgetResizable(True)
    scroll.setFrameShape(QScrollArea.Shape.NoFrame)
    dock.setWidget(scroll)
    dock.setFeatures(QDockWidget.DockWidgetFeature.DockWidgetMovable
                     | QDockWidget.DockWidgetFeature.DockWidgetFloatable
                     | QDockWidget.DockWidgetFeature.DockWidgetClosable)
    win.addDockWidget(area, dock)
    return dock
