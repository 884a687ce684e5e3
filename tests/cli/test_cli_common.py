"""The CLI is a package with one module per command, its choices taken from the core."""

from __future__ import annotations

import argparse
import ast
import importlib
import subprocess
import sys
from pathlib import Path

import pytest

from congviz import cli
from congviz.cli import _common

ROOT = Path(__file__).resolve().parents[2]
CLI = ROOT / "congviz" / "cli"


def _subparsers(parser):
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return action.choices


def _option(parser, flag):
    (action,) = [a for a in parser._actions if flag in a.option_strings]
    return action


def test_one_module_per_command_and_every_command_registered():
    commands = _subparsers(cli.build_parser())
    assert list(commands) == ["analyze", "view", "inspect", "lines", "render", "noise", "lab", "batch", "minimal"]
    for name in commands:  # a module of the same name holds the command's function
        mod = importlib.import_module(f"congviz.cli.{name}")
        assert callable(getattr(mod, f"cmd_{name}")) and callable(mod.register)
    assert not list((ROOT / "congviz").glob("cli_*.py")) and not (ROOT / "congviz" / "cli.py").exists()


def test_command_modules_import_only_public_helpers_and_no_plugin_loader():
    for path in CLI.glob("*.py"):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("congviz"):
                private = [a.name for a in node.names if a.name.startswith("_") and a.name != "__version__"]
                assert not private, f"{path.name} imports private {private} from {node.module}"
            if isinstance(node, ast.Call) and getattr(node.func, "attr", "") == "import_module":
                pytest.fail(f"{path.name} loads modules by name")
        text = path.read_text(encoding="utf-8")
        assert "ModuleNotFoundError" not in text, path.name


def test_choices_are_the_cores_constants():
    from congviz.core.analysis import CURVATURE_METHODS, PATCH_CHOICES
    from congviz.core.export import FACE_SCALARS
    from congviz.core.lab import PRESET_NAMES
    from congviz.core.lines import LINE_KINDS
    from congviz.core.normality import VERSIONS
    from congviz.core.normals import METHODS

    commands = _subparsers(cli.build_parser())
    for name in ("analyze", "inspect", "lines", "render", "batch"):
        p = commands[name]
        assert tuple(_option(p, "--normals").choices) == METHODS
        assert tuple(_option(p, "--normality").choices) == VERSIONS
        assert tuple(_option(p, "--patch").choices) == PATCH_CHOICES
    for name in ("analyze", "lines", "render", "batch"):
        assert tuple(_option(commands[name], "--method").choices) == CURVATURE_METHODS
    assert tuple(_option(commands["lines"], "--kind").choices) == LINE_KINDS
    assert tuple(_option(commands["render"], "--show").choices) == FACE_SCALARS
    assert tuple(_option(commands["lab"], "--preset").choices) == tuple(PRESET_NAMES)


def test_overlay_and_up_choices_match_the_scene():
    pytest.importorskip("pyvista")
    from congviz.scene.mesh import LINE_KINDS, UP_AXES

    assert _common.OVERLAY_LINE_KINDS == LINE_KINDS and _common.UP_AXES == tuple(UP_AXES)
    commands = _subparsers(cli.build_parser())
    for name in ("view", "render"):
        assert tuple(_option(commands[name], "--lines").choices) == LINE_KINDS
        assert tuple(_option(commands[name], "--up").choices) == tuple(UP_AXES)


@pytest.mark.slow
def test_entry_point_is_congviz_cli_main():
    text = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert 'congviz = "congviz.cli:main"' in text
    for module in ("congviz", "congviz.cli"):
        r = subprocess.run([sys.executable, "-m", module, "noise", "--help"], capture_output=True, text=True, cwd=ROOT)
        assert r.returncode == 0 and "usage: congviz noise" in r.stdout


@pytest.mark.parametrize("text", ["big", "640", "x480", "0x0", "9000x10"])
def test_one_size_parser_for_render_and_lab(text):
    with pytest.raises(_common.CliError, match="--size"):
        _common.parse_size(text)
    assert _common.parse_size(" 640 x 480 ") == (640, 480) == _common.parse_size("640×480")


def test_the_analysis_options_and_the_session_schema_follow_the_settings_declaration(capsys):
    import argparse

    import pytest

    from congviz.cli._common import add_analysis_options
    from congviz.core.settings import SETTINGS
    from congviz.scene.session import session_schema

    p = argparse.ArgumentParser()
    add_analysis_options(p)
    choices = {a.dest: a.choices for a in p._actions if a.choices}
    for name in ("normality", "normals", "patch", "method"):
        assert tuple(choices[name]) == tuple(SETTINGS[name].choices), name
    spec = SETTINGS["max_iterations"]
    assert p.parse_args(["m.obj", "--max-iterations", str(int(spec.minimum))]).max_iterations == spec.minimum
    with pytest.raises(SystemExit):
        p.parse_args(["m.obj", "--max-iterations", str(int(spec.maximum) + 1)])
    assert "must be an integer from 0 to 1000" in capsys.readouterr().err
    settings = session_schema()["properties"]["settings"]["properties"]
    for name, s in SETTINGS.items():
        if name != "weights":
            assert settings[name] == s.json_schema(), name


def test_each_command_parses_alone_as_in_the_full_parser():
    """A command's own parser (what ``main`` builds for it) reads a command line as the full one
    does, and ``congviz --help`` lists every command by the help line its module declares."""
    full = _subparsers(cli.build_parser())
    for module in cli.COMMANDS:
        alone = _subparsers(cli.build_parser(module.NAME))
        assert alone[module.NAME].format_help() == full[module.NAME].format_help()
        assert module.NAME in cli.build_parser("").format_help()
        assert " ".join(module.HELP.split()[:3]) in " ".join(cli.build_parser("").format_help().split())
    argv = ["analyze", "m.obj", "--normality", "1", "--json"]
    assert vars(cli.build_parser("analyze").parse_args(argv)) == vars(cli.build_parser().parse_args(argv))


def test_top_level_help_imports_no_numerics():
    code = ("import sys; from congviz.cli import main\n"
            "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'congviz') and "
            "m.startswith(('scipy', 'congviz.core.moving', 'congviz.core.lines'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
