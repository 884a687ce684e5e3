"""``congviz analyze``: optimise the normals into a normal congruence and compute face curvatures."""

from __future__ import annotations

import json

import numpy as np

from congviz.cli._common import add_analysis_options, check_out, run_analysis
from congviz.core.export import AT_CHOICES


def _stats(x) -> dict:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"min": None, "max": None, "mean": None}
    return {"min": float(x.min()), "max": float(x.max()), "mean": float(x.mean())}


def vertex_summary(result) -> dict:
    """``--at vertices``: the range of the vertex curvatures (Remark 4.3) for the report and ``--json``."""
    vq = result.vertex
    return {"rings": vq.rings, "undefined": int(np.count_nonzero(~vq.ok)),
            **{q: _stats(getattr(vq, q)) for q in ("H", "K", "k1", "k2")}}


def _g(x, spec: str) -> str:
    """``x`` formatted, or ``–`` for a quantity the result does not have (``None``: no finite value)."""
    return "–" if x is None else format(x, spec)


def cmd_analyze(args) -> int:
    from congviz.core.export import OUTPUT_SUFFIXES, write_result
    from congviz.core.report import report_lines

    out = check_out(args.out, OUTPUT_SUFFIXES)
    if getattr(args, "minimal", False):
        from congviz.cli.minimal import run_minimal

        return run_minimal(args, out)
    result = run_analysis(args)
    if out is not None:
        write_result(result, out, at=args.at)
    s = result.summary()
    if args.at == "vertices":
        s["at"] = "vertices"
        s["vertex"] = vertex_summary(result)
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
        if args.at == "vertices":
            v = s["vertex"]
            patch = "stars" if v["rings"] == 1 else f"{v['rings']}-ring neighbourhoods"
            for q in ("H", "K"):
                st = v[q]
                if st["min"] is not None:
                    print(f"{q} at vertices ({patch}): min {st['min']:.6g}, max {st['max']:.6g}, "
                          f"mean {st['mean']:.6g}")
            if v["undefined"]:
                print(f"{v['undefined']} vertices without a star of positive area (no vertex curvature)")
        if out is not None:
            print(f"wrote {out}")
    return 0


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "analyze"
HELP = "optimise the normals into a normal congruence and compute face curvatures"


def register(sub) -> None:
    p = sub.add_parser(NAME, help=HELP,
                       description="Load a mesh, estimate vertex normals, optimise them into a discrete normal "
                                   "congruence (Sect. 5) and compute face curvatures (Eq. 13).")
    add_analysis_options(p)
    p.add_argument("--out", help="write results: .npz (all arrays), .ply (per-face and per-vertex attributes), "
                                 ".vtp (ParaView: cell data, point data and point normals) or .csv (one row per "
                                 "face, or per vertex with --at vertices)")
    p.add_argument("--at", choices=AT_CHOICES, default="faces",
                   help="where curvatures are reported: faces (Eq. 13, default) or vertices (Steiner ratios over "
                        "each vertex's star, Remark 4.3): the .csv rows and the text/--json report")
    p.add_argument("--minimal", action="store_true",
                   help="look for a normal congruence with H = 0 on every face (the paper's open question on "
                        "minimal surfaces) instead of the default analysis; the same as 'congviz minimal'")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.add_argument("--quiet", action="store_true",
                   help="no progress on stderr, no text report on stdout (--json still prints its object)")
    p.set_defaults(func=cmd_analyze)
