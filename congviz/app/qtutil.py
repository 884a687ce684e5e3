"""Small Qt helpers shared by the panels (no state of their own)."""

from __future__ import annotations

from qtpy.QtCore import QSignalBlocker


def check_only(boxes: dict, keys) -> None:
    """Check the boxes of ``boxes`` (name → QCheckBox) whose names are in ``keys``, uncheck the rest,
    without emitting their signals (the caller announces the change once)."""
    keys = set(keys)
    for name, box in boxes.items():
        blocker = QSignalBlocker(box)
        box.setChecked(name in keys)
        blocker.unblock()
