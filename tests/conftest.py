"""Suite-wide setup: pytest-qt uses the Qt binding that qtpy (and so the app) uses; shared fixtures."""

from __future__ import annotations

import os

import pytest
from faults import WriteFault


@pytest.hookimpl(tryfirst=True)
def pytest_configure(config):
    # pyproject's qt_api = "pyqt5" is qtpy's default; QT_API=pyside6 moves pytest-qt along with the app, so
    # `QT_API=pyside6 python -m pytest tests/app` runs the GUI tests on PySide6 (two bindings in one process crash)
    api = os.environ.get("QT_API", "").strip().lower()
    if api and "PYTEST_QT_API" not in os.environ:
        os.environ["PYTEST_QT_API"] = api


@pytest.fixture
def write_fault(monkeypatch):
    return WriteFault(monkeypatch)
