"""``congviz lines``: trace principal, asymptotic or torsal lines (Fig. 10, Fig. 3) to .vtp or .npz."""

from __future__ import annotations

from pathlib import Path

from congviz.cli._common import CliError, add_analysis_options, check_out, run_analysis


def cmd_lines(args) -> int:
    from congviz import progress
    from congviz.core.lines import trace_kind

    out = check_out(args.out, (".vtp", ".npz"))
    if args.spacing is not None and not args.spacing > 0:
        raise CliError(f"--spacing must be > 0, got {args.spacing}")
    result = run_analysis(args)

    with progress.for_args(args, label=Path(args.mesh).name) as rep:
        rep.status(f"tracing {args.kind} lines")
        lines = trace_kind(result.mesh, result.curvatures, args.kind, spacing=args.spacing, normals=result.normals)
    pl = lines.on_a if args.kind == "torsal" else lines
    n_lines = len(pl.offsets) - 1
    counts = pl.stop_counts() if hasattr(pl, "stop_counts") else {}
    print(f"{result.mesh.name}: {n_lines} {args.kind} lines, {len(pl.points)} points; stops: "
          + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    if out is not None:
        if out.suffix.lower() == ".npz":
            lines.to_npz(out)
            print(f"wrote {out}")
        else:
            from congviz.scene.lines import save_torsal_vtp, save_vtp

            written = save_torsal_vtp(lines, out) if args.kind == "torsal" else [save_vtp(lines, out)]
            print("wrote " + ", ".join(str(Path(p)) for p in written))
    return 0


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "lines"
HELP = "trace principal, asymptotic or torsal lines"


def register(sub) -> None:
    from congviz.core.lines import LINE_KINDS

    p = sub.add_parser(NAME, help=HELP,
                       description="Trace evenly spaced lines of the face shape operators (Fig. 10) or the "
                                   "torsal lines of the congruence (Fig. 3).")
    add_analysis_options(p)
    p.add_argument("--kind", choices=LINE_KINDS, default="principal", help="which lines (default: principal)")
    p.add_argument("--spacing", type=float, default=None,
                   help="line spacing in file units (default: bounding-box diagonal / 30)")
    p.add_argument("--out", help="write the lines (.vtp or .npz)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_lines)
