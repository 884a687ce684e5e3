"""The README's set-up commands are the ones CI runs."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _test_command_of_ci() -> str:
    lines = (ROOT / ".ci" / "run").read_text().splitlines()
    cmd = [ln for ln in lines if "pytest" in ln and not ln.lstrip().startswith("#")]
    assert len(cmd) == 1
    return cmd[0].strip()


def test_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    assert _test_command_of_ci() in readme


def test_readme_run_command_installs_and_starts_the_app():
    readme = (ROOT / "README.md").read_text()
    assert "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/congviz" in readme


def test_ci_installs_the_system_packages_the_readme_lists():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    for pkg in ("xvfb", "libxcb-icccm4", "libxkbcommon-x11-0", "libgl1", "libegl1"):
        assert pkg in readme and pkg in ci
