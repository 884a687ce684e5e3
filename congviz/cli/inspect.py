"""CLI commands ``congviz inspect`` (one face's congruence geometry) and ``congviz lines``."""

from __future__ import annotations

import json
from pathlib import Path

from congviz.cli import CliError, _add_analysis_options, _check_out, _run_analysis


def _jsonable(x):
    import numpy as np

    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return _jsonable(x.tolist())
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def cmd_inspect(args) -> int:
    from congviz.core.focal import face_geometry

    result = _run_analysis(args)
    F = result.mesh.n_faces
    if not 0 <= args.face < F:
        raise CliError(f"{args.mesh}: face {args.face} does not exist (the mesh has faces 0..{F - 1})")
    fg = face_geometry(result.mesh.vertices, result.mesh.faces, result.normals, args.face,
                       version=result.settings.normality)
    d = _jsonable(fg.to_dict())
    if args.json:
        print(json.dumps(d))
        return 0
    print(f"{result.mesh.name}: face {args.face} (normality v{result.settings.normality})")
    for key in ("H", "K", "k1", "k2", "beta", "residual", "umbilic", "parabolic"):
        if key in d:
            print(f"  {key:10s} {d[key]}")
    for key in ("dir1", "dir2"):
        if key in d:
            print(f"  {key:10s} {d[key]}")
    fd = d.get("focal_distances") or {}
    if fd:
        print(f"  focal points on the {fd.get('line', 'normal')} line (Prop. 4.2): lambda = {fd.get('measured')} "
              f"vs 1/k = {fd.get('expected')}; distance from the face plane = {fd.get('distance')}")
    for fp in d.get("focal_points") or []:
        lam = fp.get("lambda")
        where = "at infinity" if fp.get("at_infinity") else fp.get("point")
        print(f"  focal point  lambda = {lam}: {where}")
    if "trihedron_orthogonality" in d:
        print(f"  trihedron orthogonality (max |cos|): {d['trihedron_orthogonality']}")
    if "apex_line" in d:
        print(f"  apex line: {d['apex_line']}")
    for note in d.get("notes") or []:
        print(f"  note: {note}")
    return 0


def cmd_lines(args) -> int:
    from congviz.core.lines import trace_kind

    out = _check_out(args.out, (".vtp", ".npz"))
    if args.spacing is not None and not args.spacing > 0:
        raise CliError(f"--spacing must be > 0, got {args.spacing}")
    result = _run_analysis(args)
    spacing = None if args.spacing is None else args.spacing
    from congviz import progress

    with progress.for_args(args, label=Path(args.mesh).name) as rep:
        rep.status(f"tracing {args.kind} lines")
        lines = trace_kind(result.mesh, result.curvatures, args.kind, spacing=spacing, normals=result.normals)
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


def register(sub) -> None:
    p = sub.add_parser("inspect", help="congruence geometry of one face (focal points, trihedra, Prop. 4.2)",
                       description="Run the same analysis as `analyze`, then print the face's curvatures, "
                                   "focal points, torsal directions, principal trihedron and apex line.")
    _add_analysis_options(p, methods=False)
    p.add_argument("--face", type=int, required=True, metavar="N", help="face index (0-based)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_inspect)

    from congviz.core.lines import LINE_KINDS

    p = sub.add_parser("lines", help="trace principal, asymptotic or torsal lines",
                       description="Trace evenly spaced lines of the face shape operators (Fig. 10) or the "
                                   "torsal lines of the congruence (Fig. 3).")
    _add_analysis_options(p)
    p.add_argument("--kind", choices=LINE_KINDS, default="principal", help="which lines (default: principal)")
    p.add_argument("--spacing", type=float, default=None, help="line spacing in file units (default 4 edges)")
    p.add_argument("--out", help="write the lines (.vtp or .npz)")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=cmd_lines)


COMMANDS = [register]
