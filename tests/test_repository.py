"""The repository speaks of the product only, and its scripts run on the installed package.

Scripts, benchmarks, examples and tests import ``congviz`` as installed (``pip install -e .``), so
none of them edits ``sys.path``; and code, docs and tests give reasons in the product's own terms,
so no numbered development sessions, issues or tickets appear in them (git keeps that history).
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TEXT = (".py", ".md", ".toml", ".cfg", ".ini", ".txt", ".json", ".yml", ".yaml")
HISTORY = re.compile(r"\b(?:session|issue|ticket|sprint)s?\s+#?\d+|\bs\d+-[a-z]\b", re.IGNORECASE)
PATH_EDIT = re.compile(r"sys\.path\.(?:insert|append|extend)|sys\.path\s*(?:\+=|=[^=])")


def _tracked_text_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    files = [ROOT / p for p in out.splitlines() if p.endswith(TEXT) or p.startswith(".ci/")]
    return [p for p in files if p.is_file() and p.resolve() != Path(__file__).resolve()]


def _hits(pattern: re.Pattern, files) -> list[str]:
    hits = []
    for p in files:
        for i, line in enumerate(p.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            if pattern.search(line):
                hits.append(f"{p.relative_to(ROOT)}:{i}: {line.strip()}")
    return hits


def test_no_numbered_development_history():
    assert _hits(HISTORY, _tracked_text_files()) == []


def test_nothing_edits_sys_path():
    files = [p for p in _tracked_text_files() if p.suffix == ".py"]
    assert _hits(PATH_EDIT, files) == []


def _phrase(word: str, number: str) -> str:
    """A phrase of the kind the test forbids, put together here so that this file holds none."""
    return f"re-measured at the end of {word} {number}"


def test_the_patterns_find_what_they_are_for():
    """Guards against a pattern that silently matches nothing."""
    assert HISTORY.search(_phrase("session", "7")) and HISTORY.search(_phrase("issue", "#12"))
    assert HISTORY.search(_phrase("branch", "s5") + "-B") and not HISTORY.search("save the session file")
    assert PATH_EDIT.search("sys.path" + ".insert(0, ROOT)") and not PATH_EDIT.search("print(sys.path)")


def test_scripts_hold_the_reproductions_and_benchmarks_measure():
    # the paper's table and figures, the docs' figures, and the generated assets
    assert sorted(p.name for p in (ROOT / "scripts").glob("*.py")) == [
        "figures.py", "lab_screenshots.py", "make_assets.py", "make_minimal_assets.py", "table1.py",
        "vertex_minimal_figures.py"]
    assert (ROOT / "benchmarks" / "bench.py").is_file() and (ROOT / "benchmarks" / "accuracy.py").is_file()
