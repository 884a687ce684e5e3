"""The ``congviz`` command: a thin layer over :mod:`congviz.core` (and the app for ``view``).

Every user error is one line on stderr naming the file and the problem, exit status 2; repairs
are announced as ``warning:`` lines. The import path of the headless commands is free of Qt/VTK.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from congviz import __version__

EXIT_USAGE = 2


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def _warn(lines) -> None:
    for w in lines:
        print(f"warning: {w}", file=sys.stderr)


def _float_or_error(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def _add_analysis_options(p: argparse.ArgumentParser, *, methods: bool = True, mesh_optional: bool = False,
                          mesh: bool = True) -> None:
    if mesh:
        p.add_argument("mesh", nargs="?" if mesh_optional else None, help="mesh file (OBJ, PLY, STL, OFF, GLB/GLTF)")
    p.add_argument("--normality", type=int, choices=(1, 2, 3), default=2,
                   help="normality version: 1 (Eq. 7), 2 (Eq. 7*, default), 3 (Eq. 11)")
    p.add_argument("--normals", choices=("jet", "area", "angle", "uniform", "max", "file"), default="jet",
                   help="initial vertex normals (default: jet-fit normals; area = the paper's area-weighted)")
    p.add_argument("--regularization", type=_float_or_error, default=None, metavar="MU",
                   help="proximity weight to the initial normals at unit edge length (default: 100 on clean "
                        "meshes, 1e-3 on meshes that look noisy; 1e-4 with --exact-normality)")
    p.add_argument("--exact-normality", action="store_true",
                   help="the paper's normal congruence: weak proximity (mu 1e-4) and per-face curvatures "
                        "(Eq. 13 on each face; less accurate on irregular meshes)")
    p.add_argument("--patch", choices=("auto", "face", "edges", "star", "vertex", "ring2", "ring3", "ring4"),
                   default="auto",
                   help="face curvatures over a Steiner patch: the face, with its edge neighbours, with every face "
                        "sharing a vertex, or the Steiner ratios of its vertex stars (vertex) or of their 2-4-ring "
                        "neighbourhoods, interpolated to the face (default auto: vertex; ring3/ring4 on noisy "
                        "meshes; face with --exact-normality)")
    p.add_argument("--denoise", action="store_true",
                   help="noisy data: move the vertices with the 'denoise' weights and free the boundary normals "
                        "(the same as Analysis > Denoise in the app)")
    p.add_argument("--free-boundary", action="store_true",
                   help="optimise boundary normals too (default: fixed, the paper's convention; free them on "
                        "noisy data, whose boundary normals are noisy too)")
    p.add_argument("--max-iterations", type=int, default=30, help="Gauss-Newton iterations (default 30)")
    if methods:
        p.add_argument("--method", choices=("congruence", "jet", "normal-cycles"), default="congruence",
                       help="curvature estimator (default: the paper's congruence curvatures)")
    p.add_argument("--move-vertices", action="store_true",
                   help="optimise vertices and normals jointly (Sect. 5, Fig. 11)")
    p.add_argument("--weights", default="", metavar="[PRESET,]NAME=VALUE,...",
                   help="weights of the moving-vertex functional, e.g. proximity=0.25,normal_fairing=1e-4; "
                        "a preset (paper, denoise, weak-proximity) first, e.g. denoise,proximity=0.5")


def _settings_from_args(args):
    from congviz.core.analysis import AnalysisSettings, denoise_settings, parse_weights

    settings = AnalysisSettings(
        normality=args.normality,
        normals=args.normals,
        regularization=args.regularization,
        free_boundary=args.free_boundary,
        method=getattr(args, "method", "congruence"),
        max_iterations=args.max_iterations,
        move_vertices=getattr(args, "move_vertices", False),
        weights=parse_weights(getattr(args, "weights", "")),
        patch=getattr(args, "patch", "auto"),
        exact_normality=getattr(args, "exact_normality", False),
    )
    if getattr(args, "denoise", False):
        settings = denoise_settings(settings, weights=getattr(args, "weights", ""))
    return settings


def _run_analysis(args, quiet: bool = False):
    """Analyse ``args.mesh``; optimiser progress on stderr when it is a terminal (not with ``--quiet``)."""
    from congviz import progress
    from congviz.core.analysis import analyze

    settings = _settings_from_args(args)
    with progress.for_args(args, label=Path(args.mesh).name) as rep:
        rep.status("loading and estimating normals")
        result = analyze(args.mesh, settings, progress=rep.optimiser)
    _warn(result.warnings)
    return result


def _check_out(path: str | None, suffixes: Sequence[str]) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise CliError(f"{p}: unknown output format (use {' or '.join(suffixes)})")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise CliError(f"{p}: folder {parent} does not exist")
    if p.is_dir():
        raise CliError(f"{p}: is a directory")
    return p


# ------------------------------------------------------------------------------- commands
def cmd_analyze(args) -> int:
    from congviz.core.analysis import tradeoff_text
    from congviz.core.export import OUTPUT_SUFFIXES, write_result

    out = _check_out(args.out, OUTPUT_SUFFIXES)
    result = _run_analysis(args)
    if out is not None:
        write_result(result, out)
    s = result.summary()
    if args.json:
        print(json.dumps(s, indent=None))
    elif not args.quiet:
        print(f"{s['mesh']}: {s['faces']} faces, {s['vertices']} vertices, d.o.f. 2χ−b = {s['dof']}")
        if result.settings.method == "congruence":
            print(f"normality v{s['normality']}: c = {s['residual_c']:.3e}, n = {s['residual_n']:.3e}, "
                  f"{s['iterations']} iterations, {s['seconds']:.2f} s")
            print(tradeoff_text(s))
        else:
            print(f"method {result.settings.method}: {s['seconds']:.2f} s")
        d = s["displacement"]
        if d is not None:
            print(f"vertices moved: max {d['max']:.4g}, RMS {d['rms']:.4g} (file units; "
                  f"{d['max_edge']:.3f} / {d['rms_edge']:.3f} mean edge lengths)")
        print(f"beta: max {s['beta_max']:.3f}°, mean {s['beta_mean']:.3f}°, median {s['beta_median']:.3f}°")
        for q in ("H", "K"):
            st = s[q]
            print(f"{q}: min {st['min']:.6g}, max {st['max']:.6g}, mean {st['mean']:.6g}")
        if out is not None:
            print(f"wrote {out}")
    return 0


def cmd_view(args) -> int:
    try:
        from congviz.app.main import run_app
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise CliError(f"the desktop app is not available: {exc}") from None
    return run_app(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="congviz",
        description="Vertex normals, discrete normal congruences and face curvatures of triangle meshes "
                    "(Sun, Jiang, Wallner, Pottmann). Without a command, opens the desktop app.",
    )
    parser.add_argument("--version", action="version", version=f"congviz {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("analyze", help="optimise the normals into a normal congruence and compute face curvatures",
                       description="Load a mesh, estimate vertex normals, optimise them into a discrete normal "
                                   "congruence (Sect. 5) and compute face curvatures (Eq. 13).")
    _add_analysis_options(p)
    p.add_argument("--out", help="write results: .npz (all arrays), .ply (per-face attributes), .vtp (ParaView: "
                                 "cell data and point normals) or .csv (one row per face)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true",
                   help="no progress on stderr, no text report on stdout (--json still prints its object)")
    p.set_defaults(func=cmd_analyze)

    p = sub.add_parser("view", help="open the desktop app", description="Open the congviz desktop app.")
    p.add_argument("mesh", nargs="?", help="mesh file to open (default: a bundled sample)")
    p.add_argument("--screenshot", metavar="FILE.png", help="save a screenshot of the window when done, then exit")
    p.add_argument("--show", default="H", help="quantity to display: H, K, k1, k2, beta, residual")
    p.add_argument("--lines", choices=("principal", "asymptotic"), help="overlay traced lines")
    p.add_argument("--size", default="1400x900", metavar="WxH", help="window size for --screenshot")
    p.add_argument("--inspect-face", type=int, metavar="N", help="select face N and zoom to it")
    p.add_argument("--up", choices=("z", "y", "x"), help="axis pointing up in the isometric view (scans: y)")
    p.add_argument("--session", metavar="FILE.json", help="open a saved session")
    p.add_argument("--normality", type=int, choices=(1, 2, 3), default=2)
    p.set_defaults(func=cmd_view)

    for register in _EXTRA_COMMANDS:
        register(sub)
    return parser


#: Functions ``register(subparsers)`` adding further commands (inspect, lines, render, noise).
_EXTRA_COMMANDS: list = []


def _load_extra_commands() -> None:
    import importlib

    _EXTRA_COMMANDS.clear()
    for mod in ("congviz.cli_geometry", "congviz.cli_render", "congviz.cli_noise", "congviz.cli_lab",
                "congviz.cli_batch"):
        try:
            m = importlib.import_module(mod)
        except ModuleNotFoundError as exc:
            if exc.name != mod:
                raise
            continue
        _EXTRA_COMMANDS.extend(m.COMMANDS)


def main(argv: Sequence[str] | None = None) -> int:
    try:
        return _main(argv)
    except KeyboardInterrupt:  # Ctrl-C: no traceback; outputs are atomic, so nothing partial is left
        from congviz import progress

        progress.clear_active()
        print("congviz: interrupted", file=sys.stderr)
        return 130


def _main(argv: Sequence[str] | None) -> int:
    _load_extra_commands()
    parser = build_parser()
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv:
        argv = ["view"]
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    from congviz.core.analysis import AnalysisError
    from congviz.core.atomic import OutputError
    from congviz.core.io import MeshError

    try:
        return int(args.func(args) or 0)
    except (MeshError, AnalysisError, CliError, OutputError) as exc:
        from congviz import progress

        progress.clear_active()
        print(f"congviz: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
