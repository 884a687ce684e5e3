"""``congviz minimal``: look for a normal congruence with H = 0 on every face of a fixed mesh.

    congviz minimal assets/minimal/catenoid.obj
    congviz minimal scan.obj --normals jet --mu 1e-6 --out search.vtp
    congviz minimal assets/minimal/helicoid.obj --path

The paper's open question on minimal surfaces (:mod:`congviz.core.minimal`): least squares over the
congruence of the normality residuals (Eq. 7*), Σ (h H_f)² (Eq. 13) and the proximity μ to the
starting normals; the report says whether such a congruence was found and, if not, how close it got
and where it fails. ``congviz analyze --minimal MESH`` runs the same with the defaults.
"""

from __future__ import annotations

import json
from pathlib import Path

from congviz.cli._common import CliError, check_out, float_or_error, warn


def run_minimal(args, out) -> int:
    """Run the search for ``args`` (``minimal`` or ``analyze --minimal``) and print its report."""
    from congviz import progress
    from congviz.core.export import MINIMAL_SUFFIXES, write_minimal
    from congviz.core.minimal import (
        DEFAULT_MU,
        DEFAULT_WEIGHT_H,
        MU_PATH,
        analyze_minimal,
        minimal_congruence,
        minimal_text,
    )

    if out is not None and out.suffix.lower() not in MINIMAL_SUFFIXES:
        raise CliError(f"{out}: unknown output format for the minimal search (use {' or '.join(MINIMAL_SUFFIXES)})")
    mu = getattr(args, "mu", DEFAULT_MU)
    weight_h = getattr(args, "weight_h", DEFAULT_WEIGHT_H)
    weight_unit = getattr(args, "weight_unit", 0.0)
    for name, v in (("--mu", mu), ("--weight-h", weight_h), ("--weight-unit", weight_unit)):
        if not (v >= 0 and v < float("inf")):
            raise CliError(f"{name} must be a finite number >= 0, got {v:g}")
    normals = getattr(args, "minimal_normals", "auto")
    free = not getattr(args, "fixed_boundary", False)
    with progress.for_args(args, label=Path(args.mesh).name) as rep:
        rep.status("looking for an H = 0 normal congruence")
        result = analyze_minimal(args.mesh, normals=normals, mu=mu, weight_h=weight_h, weight_unit=weight_unit,
                                 free_boundary=free, max_iterations=getattr(args, "max_iterations", 30))
        path = []
        if getattr(args, "path", False):
            for m in MU_PATH:
                r = minimal_congruence(result.mesh, result.report.normals_initial, mu=m, weight_h=weight_h,
                                       weight_unit=weight_unit, free_boundary=free)
                path.append(r.summary(result.mesh))
    warn(result.warnings)
    if out is not None:
        write_minimal(result, out)
    s = result.summary()
    if path:
        s["path"] = path
    if getattr(args, "json", False):
        print(json.dumps(s))
    elif not getattr(args, "quiet", False):
        print(f"{s['mesh']}: {s['faces']} faces, {s['vertices']} vertices, starting normals: {s['normals']}")
        print(minimal_text(s))
        for p in path:
            print(f"  μ {p['mu']:<8g} c {p['residual_c']:.3e}  max |H|·h {p['h_H_max']:.3e}  "
                  f"max turn {p['normal_turn_max']:7.3f}°  {'found' if p['found'] else 'not found'}")
        if out is not None:
            print(f"wrote {out}")
    return 0


def cmd_minimal(args) -> int:
    from congviz.core.export import MINIMAL_SUFFIXES

    return run_minimal(args, check_out(args.out, MINIMAL_SUFFIXES))


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "minimal"
HELP = "look for a normal congruence with H = 0 on every face (minimal surfaces)"


def register(sub) -> None:
    from congviz.core.minimal import DEFAULT_MU, DEFAULT_WEIGHT_H
    from congviz.core.normals import METHODS

    p = sub.add_parser(NAME, help=HELP,
                       description="The paper's open question on minimal surfaces: on the fixed mesh, least squares "
                                   "of the normality residuals (Eq. 7*), the face mean curvatures (Eq. 13) and the "
                                   "proximity to the starting normals; reports whether an H = 0 normal congruence "
                                   "was found, how close it got and where it fails.")
    p.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, GLB/GLTF)")
    p.add_argument("--normals", dest="minimal_normals", choices=("auto", *METHODS), default="auto",
                   help="starting normals (default auto: the file's vertex normals if it has them, else the jet fit)")
    p.add_argument("--mu", type=float_or_error, default=DEFAULT_MU,
                   help=f"proximity weight at unit mean edge length (default {DEFAULT_MU:g})")
    p.add_argument("--weight-h", type=float_or_error, default=DEFAULT_WEIGHT_H,
                   help=f"weight of the mean-curvature term (default {DEFAULT_WEIGHT_H:g})")
    p.add_argument("--weight-unit", type=float_or_error, default=0.0,
                   help="weight of the unit-length residuals |e|² − 1 (default 0: lengths free)")
    p.add_argument("--fixed-boundary", action="store_true", help="keep the boundary normals at the starting ones")
    p.add_argument("--max-iterations", type=int, default=30, help="Gauss-Newton iterations (default 30)")
    p.add_argument("--path", action="store_true", help="also run the μ sequence 1e-2 … 1e-8 and print the trade-off")
    p.add_argument("--out", help="write the result: .npz (all arrays), .csv (one row per face) or .vtp (ParaView)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr, no text report on stdout")
    p.set_defaults(func=cmd_minimal)


__all__ = ["CliError", "cmd_minimal", "register", "run_minimal"]
