"""The command-line monkey (``tests/monkey_files.py``): every hostile file through every command
it fits, then random corruptions of valid files, each in a fresh process; no invariant broken."""

from __future__ import annotations

import importlib.util
import random
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _module():
    spec = importlib.util.spec_from_file_location("congviz_monkey_files", ROOT / "tests" / "monkey_files.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_mutations_are_reproducible_and_change_the_bytes():
    mod = _module()
    data = b"v 0.5 1.5 2.5\n" * 100
    a = [mod.mutate(data, random.Random(3)) for _ in range(5)]
    b = [mod.mutate(data, random.Random(3)) for _ in range(5)]
    assert a == b and all(m != data for m in a)


def test_the_invariant_check(tmp_path):
    import sys

    mod = _module()
    assert mod.check_run(["analyze", str(tmp_path / "missing.obj")], 120, 4096) is None
    assert mod.check_run(["render", str(tmp_path / "x.obj")], 120, 4096) is None  # argparse: exit 2, usage
    crash = mod.check_run([], 120, 4096, program=[sys.executable, "-c", "raise ValueError('boom')"])
    assert crash.startswith("traceback")
    noise = mod.check_run([], 120, 4096, program=[sys.executable, "-c", "import sys; sys.stderr.write('x\\n')"])
    assert noise.startswith("stderr line not congviz's own")
    hang = mod.check_run([], 1, 4096, program=[sys.executable, "-c", "import time; time.sleep(30)"])
    assert hang.startswith("no answer")


@pytest.mark.slow
def test_monkey_files_for_a_minute(tmp_path):
    rep = _module().run(60.0, seed=11, folder=tmp_path)
    assert rep["runs"] > 20
    assert rep["failures"] == [], rep["failures"][:3]
