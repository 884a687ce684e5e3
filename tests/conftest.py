"""Fixtures shared by every test folder."""

from __future__ import annotations

import pytest

from tests.faults import WriteFault


@pytest.fixture
def write_fault(monkeypatch):
    return WriteFault(monkeypatch)
