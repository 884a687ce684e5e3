"""A short monkey test (``tests/monkey.py``): random UI actions for 40 s with fixed seeds, the
invariants checked after every action (no exception, no half-written file, display = settings)."""

from __future__ import annotations

import time

import pytest
from monkey import Monkey  # tests/monkey.py (pytest puts tests/ on sys.path for tests/conftest.py)

pytestmark = pytest.mark.gui


@pytest.mark.slow
@pytest.mark.qt_no_exception_capture  # the monkey's own hook records every exception and fails the run
@pytest.mark.parametrize("seed", [7, 2024])
def test_monkey(qtbot, window, tmp_path, monkeypatch, seed):
    from congviz.app.errors import uninstall_exception_hook

    def wait(ms):
        qtbot.wait(int(ms)) if ms > 0 else qtbot.wait(1)

    m = Monkey(window, tmp_path, seed, wait, idle_timeout=90.0)
    m.install(monkeypatch.setattr)
    try:
        t0 = time.perf_counter()
        rep = m.run(20.0)
    finally:
        uninstall_exception_hook()
    assert rep["failure"] is None, f"seed {seed}: {rep['failure']}\nlast actions: {rep['last_actions']}"
    assert rep["actions"] >= 20 and time.perf_counter() - t0 < 200
    assert len(rep["counts"]) >= 8  # most kinds of action were tried
