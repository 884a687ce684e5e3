"""CLI command ``congviz noise``: Gaussian noise on a mesh's vertices and normals (Fig. 11 experiments)."""

from __future__ import annotations

import argparse
from pathlib import Path

from congviz.cli._common import check_out, float_or_error, warn


def _sigma(text: str) -> float:
    x = float_or_error(text)
    if not (x >= 0 and x != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0: {text!r}")
    return x


def cmd_noise(args) -> int:
    from congviz.core.io import load_mesh, write_obj  # the commands import the core when they run (start-up)
    from congviz.core.noise import add_noise

    out = check_out(args.out, (".obj",))
    mesh, warnings = load_mesh(args.mesh)
    warn(warnings)
    noisy, normals = add_noise(mesh, args.vertex, args.normal, args.seed)
    write_obj(out, noisy.vertices, noisy.faces, normals,
              comment=f"congviz noise {Path(args.mesh).name}: vertex sigma {args.vertex} "
                      f"(x mean edge {mesh.mean_edge_length:.6g}), normal sigma {args.normal} rad, "
                      f"seed {args.seed}")
    print(f"wrote {out}: {noisy.n_vertices} vertices, {noisy.n_faces} faces")
    return 0


#: The command's name and its line in ``congviz --help`` (also when only its name is registered).
NAME = "noise"
HELP = "add Gaussian noise to vertices and normals, write an OBJ with normals"


def register(subparsers) -> None:
    p = subparsers.add_parser(
        NAME, help=HELP,
        description="Add Gaussian noise to the vertices (sigma in units of the average edge length, per "
                    "coordinate) and rotate the normals (the file's, else area-weighted) by random tangent "
                    "vectors (sigma in radians, per component); write an OBJ with vn lines.")
    p.add_argument("mesh", help="mesh file (OBJ, PLY, STL, OFF, GLB/GLTF)")
    p.add_argument("--vertex", type=_sigma, default=0.0, metavar="S",
                   help="vertex noise, in units of the average edge length (default 0)")
    p.add_argument("--normal", type=_sigma, default=0.0, metavar="S", help="normal noise in radians (default 0)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--out", required=True, metavar="FILE.obj", help="output OBJ file")
    p.set_defaults(func=cmd_noise)

