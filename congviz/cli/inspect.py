"""``congviz inspect``: one face's congruence geometry (focal points, torsal directions, trihedron, apex line)."""

from __future__ import annotations

import json

from congviz.cli._common import CliError, add_analysis_options, run_analysis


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
    from congviz.scene.inspector import explain_notes

    result = run_analysis(args)
    F = result.mesh.n_faces
    if not 0 <= args.face < F:
        raise CliError(f"{args.mesh}: face {args.face} does not exist (the mesh has faces 0..{F - 1})")
    fg = face_geometry(result.mesh, result.normals, args.face, version=result.settings.normality)
    explain_notes(fg, result)  # the same words as the app's inspector (scene.inspector is numpy only)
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


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "inspect"
HELP = "congruence geometry of one face (focal points, trihedra, Prop. 4.2)"


def register(sub) -> None:
    p = sub.add_parser(NAME, help=HELP,
                       description="Run the same analysis as `analyze`, then print the face's curvatures, "
                                   "focal points, torsal directions, principal trihedron and apex line.")
    add_analysis_options(p, methods=False)
    p.add_argument("--face", type=int, required=True, metavar="N", help="face index (0-based)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=cmd_inspect)
