"""``congviz analyze``: optimise the normals into a normal congruence and compute face curvatures."""

from __future__ import annotations

import json

from congviz.cli._common import add_analysis_options, check_out, run_analysis


def _g(x, spec: str) -> str:
    """``x`` formatted, or ``–`` for a quantity the result does not have (``None``: no finite value)."""
    return "–" if x is None else format(x, spec)


def cmd_analyze(args) -> int:
    from congviz.core.analysis import tradeoff_text
    from congviz.core.export import OUTPUT_SUFFIXES, write_result

    out = check_out(args.out, OUTPUT_SUFFIXES)
    result = run_analysis(args)
    if out is not None:
        write_result(result, out)
    s = result.summary()
    if args.json:
        print(json.dumps(s, indent=None))
    elif not args.quiet:
        print(f"{s['mesh']}: {s['faces']} faces, {s['vertices']} vertices, d.o.f. 2χ−b = {s['dof']}")
        if result.settings.method == "congruence":
            print(f"normality v{s['normality']}: c = {s['residual_c']:.3e}, n = {s['residual_n']:.3e}, "
                  f"{s['iterations']} iteration{'' if s['iterations'] == 1 else 's'}, {s['seconds']:.2f} s"
                  + ("" if s["converged"] else " (not converged)"))
            print(tradeoff_text(s))
        else:
            print(f"method {result.settings.method}: {s['seconds']:.2f} s")
        d = s["displacement"]
        if d is not None:
            print(f"vertices moved: max {d['max']:.4g}, RMS {d['rms']:.4g} (file units; "
                  f"{d['max_edge']:.3f} / {d['rms_edge']:.3f} mean edge lengths)")
        print(f"beta: max {_g(s['beta_max'], '.3f')}°, mean {_g(s['beta_mean'], '.3f')}°, "
              f"median {_g(s['beta_median'], '.3f')}°")
        for q in ("H", "K"):
            st = s[q]
            print(f"{q}: min {_g(st['min'], '.6g')}, max {_g(st['max'], '.6g')}, mean {_g(st['mean'], '.6g')}")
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
