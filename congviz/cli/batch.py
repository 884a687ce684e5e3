"""``congviz batch``: analyse many meshes (files, folders, globs) into one folder, with a summary table.

    congviz batch meshes/ scans/*.ply --out results/ --workers 2
    congviz batch meshes/ --out results/ --format vtp --scheduler tcp://10.0.0.5:8786

Runs :func:`congviz.batch.run_batch` (local process pool, or a Dask distributed cluster with
``--scheduler``). Exit status 0 when every mesh was analysed (or was up to date), 1 when some
failed (each failure is a row of the summary, the others are still written), 2 for a bad request,
130 on Ctrl-C.
"""

from __future__ import annotations

import sys

from congviz.cli._common import CliError, add_analysis_options, settings_from_args


def cmd_batch(args) -> int:
    from congviz import progress
    from congviz.batch import FORMATS, BatchError, run_batch

    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        raise CliError("give either --workers (a local pool) or --scheduler (a Dask cluster), not both")
    if args.format not in FORMATS:  # pragma: no cover - argparse checks the choices
        raise CliError(f"--format: choose {', '.join(FORMATS)}")
    settings = settings_from_args(args)
    with progress.for_args(args, label="batch") as rep:

        def on_progress(done, total, row):
            counts["failed"] += row["status"] == "failed"
            counts["skipped"] += row["status"] == "skipped"
            rep.batch(done, total, counts["failed"], counts["skipped"], current=f"{row['mesh']} {row['status']}")

        counts = {"failed": 0, "skipped": 0}
        rep.status("starting")
        try:
            report = run_batch(args.inputs, args.out, settings, fmt=args.format, workers=args.workers,
                               scheduler=args.scheduler, resume=not args.force, on_progress=on_progress)
        except BatchError as exc:
            raise CliError(str(exc)) from None
    for row in report.rows:
        if row["status"] == "failed":
            print(f"congviz: {row['input']}: failed: {row['error']}", file=sys.stderr)
    if not args.quiet:
        c = report.counts
        print(f"{len(report.rows)} meshes: {c['ok']} analysed, {c['skipped']} up to date, {c['failed']} failed "
              f"({report.seconds:.1f} s); wrote " + ", ".join(str(p) for p in report.summary_paths))
    return 1 if report.n_failed else 0


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "batch"
HELP = "analyse many meshes (files, folders, globs) into a folder, with a summary table"


def register(subparsers) -> None:
    from congviz.batch import FORMATS

    p = subparsers.add_parser(
        NAME, help=HELP,
        description="Analyse every mesh named by INPUT (files, folders searched recursively, glob patterns) with "
                    "the options of `analyze`; write one result per mesh into --out and summary.csv (and "
                    "summary.parquet when pyarrow is installed). A failed mesh is a row of the summary, not the "
                    "end of the batch. Meshes whose result is newer than the input are skipped (--force: redo).",
    )
    p.add_argument("inputs", nargs="+", metavar="INPUT", help="mesh files, folders or glob patterns")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--format", choices=FORMATS, default="npz", help="result file per mesh (default npz)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes, one mesh at a time each (default: the number of CPUs)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on a Dask distributed cluster (e.g. tcp://host:8786) instead of local processes; "
                        "needs congviz[dask], and the workers must see the same files")
    p.add_argument("--force", action="store_true", help="recompute meshes whose result is up to date")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr, no report on stdout")
    add_analysis_options(p, mesh=False)
    p.set_defaults(func=cmd_batch)


__all__ = ["cmd_batch", "register"]
