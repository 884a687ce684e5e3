"""The panels' widgets offer what the settings accept (congviz.core.settings.SETTINGS), nothing else."""

from __future__ import annotations

import pytest

from congviz.app.panels import SettingsPanel
from congviz.core.settings import SETTINGS, AnalysisSettings

pytestmark = pytest.mark.gui


def test_the_settings_widgets_follow_the_settings_declaration(qtbot):
    panel = SettingsPanel()
    qtbot.addWidget(panel)
    for name, combo in (("normals", panel.normals), ("normality", panel.normality), ("method", panel.method)):
        values = [combo.itemData(i) for i in range(combo.count())]
        assert sorted(values, key=str) == sorted(SETTINGS[name].choices, key=str), name
        assert values[0] == getattr(AnalysisSettings(), name)  # the default first
    spec = SETTINGS["max_iterations"]
    assert (panel.max_iterations.minimum(), panel.max_iterations.maximum()) == (spec.minimum, spec.maximum)
    assert panel.settings() == AnalysisSettings()  # the panel starts at the defaults
