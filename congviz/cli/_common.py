"""What the ``congviz`` commands share: the error type, the analysis options and their settings,
output-path checks, size parsing and warnings.

The choice lists come from the core's constants (``normality.VERSIONS``, ``normals.METHODS``,
``analysis.PATCH_CHOICES``, ``analysis.CURVATURE_METHODS``, ``moving.WEIGHT_PRESETS``), so a new
option in the core is a new choice here. Nothing in this module imports Qt, VTK or PyVista.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Sequence
from pathlib import Path

EXIT_USAGE = 2
#: The overlay line kinds of ``view --lines`` and ``render --lines`` (``congviz.scene.mesh.LINE_KINDS``,
#: which imports PyVista; tests/cli/test_cli.py checks the two agree).
OVERLAY_LINE_KINDS = ("principal", "asymptotic")
#: The axes ``--up`` takes (``congviz.scene.mesh.UP_AXES``, same check).
UP_AXES = ("z", "y", "x")


class CliError(Exception):
    """A user-facing error: printed as one line, exit status 2."""


def warn(lines) -> None:
    """Each of ``lines`` as a ``warning:`` line on stderr (repairs and notes of the core)."""
    for w in lines:
        print(f"warning: {w}", file=sys.stderr)


def quiet_vtk() -> None:
    """Keep VTK's own log lines (e.g. "bad X server connection" before it falls back to off-screen
    rendering, in terminal colour codes) off stderr: the commands that draw say what went wrong in
    congviz's own lines."""
    try:
        from vtkmodules.vtkCommonCore import vtkLogger, vtkObject
    except ImportError:  # pragma: no cover - VTK without its logger
        return
    vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    vtkObject.GlobalWarningDisplayOff()


def float_or_error(text: str) -> float:
    """An argparse ``type``: a finite float, else a one-line usage error."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text[:40]!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"not a finite number: {text[:40]!r}")
    return x


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` → ``(W, H)`` within :func:`congviz.core.limits.image_size_problem`'s limits
    (``render --size``, ``lab --size``)."""
    from congviz.core.limits import image_size_problem

    m = re.fullmatch(r"\s*(\d{1,9})\s*[xX×]\s*(\d{1,9})\s*", text or "")
    if not m:
        raise CliError(f"--size must be WxH (e.g. 1200x900), got {text[:40]!r}")
    w, h = int(m.group(1)), int(m.group(2))
    problem = image_size_problem(w, h)
    if problem:
        raise CliError(f"--size: {problem}")
    return w, h


def add_analysis_options(p: argparse.ArgumentParser, *, methods: bool = True, mesh_optional: bool = False,
                         mesh: bool = True) -> None:
    """The options of ``analyze`` (shared by inspect, lines, render and batch)."""
    from congviz.core.moving import WEIGHT_PRESETS
    from congviz.core.settings import SETTINGS, AnalysisSettings

    default = AnalysisSettings()
    spec_it = SETTINGS["max_iterations"]

    def iterations(text: str) -> int:  # the range of SETTINGS, as argparse's one-line usage error
        try:
            n = int(text)
        except ValueError:
            n = None
        if n is None or not spec_it.minimum <= n <= spec_it.maximum:
            raise argparse.ArgumentTypeError(f"must be an integer from {spec_it.minimum:g} to {spec_it.maximum:g}")
        return n

    if mesh:
        p.add_argument("mesh", nargs="?" if mesh_optional else None, help="mesh file (OBJ, PLY, STL, OFF, GLB/GLTF)")
    p.add_argument("--normality", type=int, choices=SETTINGS["normality"].choices, default=default.normality,
                   help="normality version: 1 (Eq. 7), 2 (Eq. 7*, default), 3 (Eq. 11)")
    p.add_argument("--normals", choices=SETTINGS["normals"].choices, default=default.normals,
                   help="initial vertex normals (default: jet-fit normals; area = the paper's area-weighted)")
    p.add_argument("--regularization", type=float_or_error, default=None, metavar="MU",
                   help="proximity weight to the initial normals at unit edge length (default: the noise rule, "
                        "100 on clean meshes down to 1e-3 by the white noise the vertices carry; 1e-4 with "
                        "--exact-normality)")
    p.add_argument("--exact-normality", action="store_true",
                   help="the paper's normal congruence: every face's normality residual below 1e-7 (relative), "
                        "so the inspector's principal trihedra are orthogonal: mu 1e-4, then a projection onto "
                        "r = 0 that frees the boundary normals and moves the vertices slightly where the normals "
                        "alone cannot (tori, open meshes; a warning says so); per-face curvatures (Eq. 13; less "
                        "accurate on irregular meshes)")
    p.add_argument("--patch", choices=SETTINGS["patch"].choices, default=default.patch,
                   help="face curvatures over a Steiner patch: the face, with its edge neighbours, with every face "
                        "sharing a vertex, or the Steiner ratios of its vertex stars (vertex; curved: with every "
                        "edge a second-order curve) or of their 2-4-ring neighbourhoods, interpolated to the face "
                        "(default auto: curved; ring2-ring4 by the noise "
                        "level; face with --exact-normality)")
    p.add_argument("--denoise", action="store_true",
                   help="noisy data: move the vertices with the 'denoise' weights and free the boundary normals "
                        "(the same as Analysis > Denoise in the app)")
    p.add_argument("--free-boundary", action="store_true",
                   help="optimise boundary normals too (default: fixed, the paper's convention; free them on "
                        "noisy data, whose boundary normals are noisy too)")
    p.add_argument("--max-iterations", type=iterations, default=default.max_iterations,
                   help=f"{spec_it.help} (default {default.max_iterations})")
    if methods:
        p.add_argument("--method", choices=SETTINGS["method"].choices, default=default.method,
                       help="curvature estimator (default: the paper's congruence curvatures)")
    p.add_argument("--move-vertices", action="store_true",
                   help="optimise vertices and normals jointly (Sect. 5, Fig. 11)")
    p.add_argument("--weights", default="", metavar="[PRESET,]NAME=VALUE,...",
                   help="weights of the moving-vertex functional, e.g. proximity=0.25,normal_fairing=1e-4; "
                        f"a preset ({', '.join(WEIGHT_PRESETS)}) first, e.g. denoise,proximity=0.5")


def settings_from_args(args):
    """The :class:`~congviz.core.analysis.AnalysisSettings` of the options of :func:`add_analysis_options`."""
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


def run_analysis(args, check_mesh=None):
    """Analyse ``args.mesh``; optimiser progress on stderr when it is a terminal (not with ``--quiet``);
    the core's warnings as ``warning:`` lines. ``check_mesh(mesh)`` (e.g. whether it can be drawn)
    runs on the loaded mesh before the analysis and raises to refuse it."""
    from congviz import progress
    from congviz.core.analysis import analyze

    settings = settings_from_args(args)
    with progress.for_args(args, label=Path(args.mesh).name) as rep:
        rep.status("loading and estimating normals")
        if check_mesh is None:
            result = analyze(args.mesh, settings, progress=rep.optimiser)
        else:
            from congviz.core.io import load_mesh

            mesh, load_warnings = load_mesh(args.mesh)
            check_mesh(mesh)
            result = analyze(mesh, settings, progress=rep.optimiser).with_source(args.mesh, load_warnings)
    warn(result.warnings)
    return result


def check_out(path: str | None, suffixes: Sequence[str]) -> Path | None:
    """``--out PATH`` checked before any work: a known suffix, an existing folder, not a directory."""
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
