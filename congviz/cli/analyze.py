"""``congviz analyze``: optimise the normals into a normal congruence and compute face curvatures."""

from __future__ import annotations

import json

from congviz.cli._common import add_analysis_options, check_out, run_analysis


def cmd_analyze(args) -> int:
    from congviz.core.export import OUTPUT_SUFFIXES, write_result
    from congviz.core.report import report_lines

    out = check_out(args.out, OUTPUT_SUFFIXES)
    result = run_analysis(args)
    if out is not None:
        write_result(result, out)
    s = result.summary()
    if args.json:
        print(json.dumps(s, indent=None))
    elif not args.quiet:
        print(f"{s['mesh']}: {s['faces']} faces, {s['vertices']} vertices, d.o.f. 2χ−b = {s['dof']}")
        for line in report_lines(s):
            print(line)

        def g(x, f):
            return "–" if x is None else format(x, f)

        print(f"beta: max {g(s['beta_max'], '.3f')}°, mean {g(s['beta_mean'], '.3f')}°, "
              f"median {g(s['beta_median'], '.3f')}°")
        for q in ("H", "K"):
            st = s[q]
            print(f"{q}: min {g(st['min'], '.6g')}, max {g(st['max'], '.6g')}, mean {g(st['mean'], '.6g')}")
        if out is not None:
            print(f"wrote {out}")
    return 0


def register(sub) -> None:
    p = sub.add_parser("analyze", help="optimise the normals into a normal congruence and compute face curvatures",
                       description="Load a mesh, estimate vertex normals, optimise them into a discrete normal "
                                   "congruence (Sect. 5) and compute face curvatures (Eq. 13).")
    add_analysis_options(p)
    p.add_argument("--out", help="write results: .npz (all arrays), .ply (per-face attributes), .vtp (ParaView: "
                                 "cell data and point normals) or .csv (one row per face)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true",
                   help="no progress on stderr, no text report on stdout (--json still prints its object)")
    p.set_defaults(func=cmd_analyze)
