"""The ``congviz`` command: a thin layer over :mod:`congviz.core` (and the app for ``view``).

One module per command (:mod:`~congviz.cli.analyze`, :mod:`~congviz.cli.view`,
:mod:`~congviz.cli.inspect`, :mod:`~congviz.cli.lines`, :mod:`~congviz.cli.render`,
:mod:`~congviz.cli.noise`, :mod:`~congviz.cli.lab`, :mod:`~congviz.cli.batch`,
:mod:`~congviz.cli.minimal`), each with a ``register(subparsers)``; what they share is in
:mod:`congviz.cli._common`. Every user error is one line on stderr naming the file and the problem,
exit status 2; repairs are announced as ``warning:`` lines. Each command module imports the core
inside its functions, and :func:`build_parser` registers only the command that runs: ``congviz
--help`` and every command's start-up load only what that command needs, and the import path of
the headless commands is free of Qt/VTK.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from collections.abc import Sequence

from congviz import __version__
from congviz.cli import analyze, batch, inspect, lab, lines, minimal, noise, render, view
from congviz.cli._common import EXIT_USAGE, CliError

#: The command modules in the order ``congviz --help`` lists them.
COMMANDS = (analyze, view, inspect, lines, render, noise, lab, batch, minimal)

__all__ = ["COMMANDS", "EXIT_USAGE", "CliError", "build_parser", "main"]


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every command with its options, or (``command``) only that one's
    options and the others by name and help line. Registering a command imports what its options
    list (weight presets, line kinds, ... with NumPy and SciPy behind them), so ``congviz --help``
    and each command's start-up register only what they show."""
    parser = argparse.ArgumentParser(
        prog="congviz",
        description="Vertex normals, discrete normal congruences and face curvatures of triangle meshes "
                    "(Sun, Jiang, Wallner, Pottmann). Without a command, opens the desktop app.",
    )
    parser.add_argument("--version", action="version", version=f"congviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module in COMMANDS:
        if command is None or module.NAME == command:
            module.register(sub)
        else:
            sub.add_parser(module.NAME, help=module.HELP)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """The entry point (``congviz = "congviz.cli:main"``): the exit status."""
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C: no traceback; outputs are atomic, so nothing partial is left
        from congviz import progress

        progress.clear_active()
        print("congviz: interrupted", file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        argv = ["view"]
    named = next((a for a in argv if not a.startswith("-")), "")
    parser = build_parser(named if named in {m.NAME for m in COMMANDS} else "")
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    from congviz.core.analysis import AnalysisError
    from congviz.core.atomic import OutputError
    from congviz.core.io import MeshError

    try:
        with warnings.catch_warnings():
            # numpy's floating-point RuntimeWarnings (a NaN face, a 0/0 in a degenerate corner) are
            # not the user's business: results carry NaN where a quantity is undefined, and congviz
            # says what went wrong in its own warning: lines
            warnings.simplefilter("ignore", RuntimeWarning)
            return int(args.func(args) or 0)
    except (MeshError, AnalysisError, CliError, OutputError) as exc:
        from congviz import progress

        progress.clear_active()
        print(f"congviz: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
