"""``congviz view`` (and ``congviz`` without a command): the desktop app."""

from __future__ import annotations

from congviz.cli._common import OVERLAY_LINE_KINDS, UP_AXES, CliError
from congviz.scene.up import UP_RULE


def cmd_view(args) -> int:
    try:
        from congviz.app.main import run_app
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise CliError(f"the desktop app is not available: {exc}") from None
    return run_app(args)


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "view"
HELP = "open the desktop app"


def register(sub) -> None:
    from congviz.core.normality import VERSIONS

    p = sub.add_parser(NAME, help=HELP, description="Open the congviz desktop app.")
    p.add_argument("mesh", nargs="?", help="mesh file to open (default: a bundled sample)")
    p.add_argument("--screenshot", metavar="FILE.png", help="save a screenshot of the window when done, then exit")
    p.add_argument("--show", default="H", help="quantity to display: H, K, k1, k2, beta, residual")
    p.add_argument("--lines", choices=OVERLAY_LINE_KINDS, help="overlay traced lines")
    p.add_argument("--size", default="1400x900", metavar="WxH", help="window size for --screenshot")
    p.add_argument("--inspect-face", type=int, metavar="N", help="select face N and zoom to it")
    p.add_argument("--up", choices=UP_AXES,
                   help=f"axis pointing up in the isometric view (default: the one chosen for the file before, "
                        f"else {UP_RULE})")
    p.add_argument("--session", metavar="FILE.json", help="open a saved session")
    p.add_argument("--normality", type=int, choices=VERSIONS, default=2)
    p.set_defaults(func=cmd_view)
