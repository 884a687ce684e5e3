"""Reproduce Table 1 of the paper: residuals ``c`` and ``n`` after optimising normal congruences.

    python scripts/table1.py [--json] [--small] [--skip-moving] [--max-iterations N] [--moving-weights W]

On the sphere, torus and disk-with-holes assets (``assets/icosphere.obj``, ``assets/torus.obj``,
``assets/disk_holes.obj``), scaled to unit average edge length, for normality versions 1, 2 and
3 (Eqs. 7, 7*, 11):

- **fixed vertices**: area-weighted vertex normals optimised by
  :func:`congviz.core.optimize.optimize_normals` with its default regularisation (unit length kept
  exactly, boundary normals fixed);
- **moving vertices** (torus and disk, as in the paper): vertices and normals optimised jointly by
  :func:`congviz.core.moving.optimize_mesh_and_normals` with its default weights (unit length a
  penalty, so ``n`` is small but not zero).

Definitions (docs/conventions.md; the paper does not state its own): ``c`` = sum over faces (over unique
edges for version 3) of the squared normality residuals, ``n`` = sum over vertices of
``(|e_i|² − 1)²``, both at unit average edge length after the optimisation. As in the paper a value
below 1e-20 is printed as 0 ("zero up to machine precision").

``--json`` prints one JSON object keyed ``{mesh}/{fixed|moving}/v{1,2,3}/{c|n}`` (mesh ``sphere``,
``torus``, ``disk``); entries that could not be computed are ``null`` (and listed under
``"_unavailable"`` with the reason). ``--small`` uses small generated meshes (for the test suite).
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
import time
from pathlib import Path

import numpy as np

from congviz.core.analysis import table1_residuals
from congviz.core.mesh import TriMesh
from congviz.core.normals import vertex_normals
from congviz.core.optimize import DEFAULT_REGULARIZATION, optimize_normals

ROOT = Path(__file__).resolve().parents[1]

MESHES = ("sphere", "torus", "disk")
VERSIONS = (1, 2, 3)
ZERO = 1e-20
#: Joint-optimiser iterations with ``--small`` (the test suite's time budget).
SMALL_MOVING_ITERATIONS = 15

#: The paper's Table 1 (None: "-" in the paper, or no such column).
PAPER: dict[str, float | None] = {
    "sphere/fixed/v1/c": 7.8e-3, "sphere/fixed/v1/n": 0.0,
    "sphere/fixed/v2/c": 9.7e-5, "sphere/fixed/v2/n": 0.0,
    "sphere/fixed/v3/c": 9.0e-2, "sphere/fixed/v3/n": 0.0,
    "torus/fixed/v1/c": 7.7e0, "torus/fixed/v1/n": 0.0,
    "torus/fixed/v2/c": 9.6e-1, "torus/fixed/v2/n": 0.0,
    "torus/fixed/v3/c": 1.3e-1, "torus/fixed/v3/n": 0.0,
    "torus/moving/v1/c": None, "torus/moving/v1/n": None,
    "torus/moving/v2/c": 6.9e-5, "torus/moving/v2/n": 8.1e-7,
    "torus/moving/v3/c": 6.9e-4, "torus/moving/v3/n": 6.3e-4,
    "disk/fixed/v1/c": 1.5e0, "disk/fixed/v1/n": 0.0,
    "disk/fixed/v2/c": 1.9e-2, "disk/fixed/v2/n": 0.0,
    "disk/fixed/v3/c": 2.4e-1, "disk/fixed/v3/n": 0.0,
    "disk/moving/v1/c": None, "disk/moving/v1/n": None,
    "disk/moving/v2/c": 4.0e-5, "disk/moving/v2/n": 2.2e-9,
    "disk/moving/v3/c": 9.6e-5, "disk/moving/v3/n": 9.5e-10,
}

DEFINITIONS = (
    "c = sum over faces (unique edges for v3) of squared normality residuals; "
    "n = sum over vertices of (|e_i|^2 - 1)^2; both at unit average edge length after optimisation "
    "(docs/conventions.md definition; the paper does not state its own). 0 means < 1e-20."
)


def load_meshes(small: bool) -> dict[str, TriMesh]:
    """The three Table 1 meshes: the assets, or small generated stand-ins with ``small``."""
    if small:
        from congviz.core import surfaces as S

        return {
            "sphere": S.icosphere_mesh(2),
            "torus": S.torus_mesh(20, 10, R=1.0, r=0.4),
            "disk": S.disk_with_holes_mesh(n_boundary=48, spacing=0.12),
        }
    from congviz.core.io import load_mesh

    files = {"sphere": "icosphere.obj", "torus": "torus.obj", "disk": "disk_holes.obj"}
    return {k: load_mesh(ROOT / "assets" / f)[0] for k, f in files.items()}


def unit_scaled(mesh: TriMesh) -> TriMesh:
    """``mesh`` at unit average edge length (Table 1's scale)."""
    return mesh.with_vertices(mesh.vertices / mesh.mean_edge_length)


def _moving_function():
    """``optimize_mesh_and_normals`` or the reason it is not available."""
    try:
        from congviz.core.moving import optimize_mesh_and_normals
    except Exception as exc:  # not there yet, or broken while being written
        return None, f"congviz.core.moving is not available ({type(exc).__name__}: {exc})"
    return optimize_mesh_and_normals, ""


def compute(small: bool = False, moving: bool = True, max_iterations: int | None = None,
            solver: str | None = "cg", log=None, moving_weights: dict | None = None) -> dict:
    """All Table 1 numbers: ``{key: value or None}`` plus ``"_unavailable"``, ``"_info"`` entries.

    ``max_iterations`` and ``solver`` go to the joint optimiser (``None``: its defaults; with
    ``small`` the iterations default to :data:`SMALL_MOVING_ITERATIONS` to keep the tests fast);
    ``moving_weights`` overrides its weights (``None``: the paper's Fig. 11 weights).
    """
    if small and max_iterations is None:
        max_iterations = SMALL_MOVING_ITERATIONS
    log = log or (lambda *_: None)
    out: dict = {}
    unavailable: dict[str, str] = {}
    info: dict[str, dict] = {}
    meshes = {k: unit_scaled(m) for k, m in load_meshes(small).items()}
    opt_moving, why = _moving_function() if moving else (None, "skipped (--skip-moving)")
    for name, mesh in meshes.items():
        e0 = vertex_normals(mesh, "area")
        for v in VERSIONS:
            t0 = time.perf_counter()
            rep = optimize_normals(mesh.vertices, mesh.faces, e0, version=v, regularization=DEFAULT_REGULARIZATION,
                                   boundary_mask=mesh.boundary_vertex_mask)
            c, n = table1_residuals(mesh.vertices, mesh.faces, rep.normals, v)
            key = f"{name}/fixed/v{v}"
            out[f"{key}/c"], out[f"{key}/n"] = c, n
            info[key] = {"iterations": rep.iterations, "seconds": round(time.perf_counter() - t0, 3),
                         "c_initial": rep.c_initial, "converged": bool(rep.converged)}
            log(f"{key}: c = {c:.3e}, n = {n:.3e} ({info[key]['seconds']:.2f} s)")
        if name == "sphere":
            continue  # the paper has no moving-vertex column for the sphere
        for v in VERSIONS:
            key = f"{name}/moving/v{v}"
            if opt_moving is None:
                out[f"{key}/c"] = out[f"{key}/n"] = None
                unavailable[key] = why
                continue
            t0 = time.perf_counter()
            kw = {} if max_iterations is None else {"max_iterations": max_iterations}
            if moving_weights:
                kw["weights"] = dict(moving_weights)
            if solver is not None and "solver" in inspect.signature(opt_moving).parameters:
                kw["solver"] = solver
            try:
                rep = opt_moving(mesh, e0, version=v, **kw)
            except Exception as exc:  # e.g. a version the joint optimiser does not support
                out[f"{key}/c"] = out[f"{key}/n"] = None
                unavailable[key] = f"optimize_mesh_and_normals failed: {type(exc).__name__}: {exc}"
                log(f"{key}: not available ({unavailable[key]})")
                continue
            moved = mesh.with_vertices(rep.vertices)
            c, n = table1_residuals(moved.vertices, moved.faces, rep.normals, v)
            out[f"{key}/c"], out[f"{key}/n"] = c, n
            info[key] = {"iterations": rep.iterations, "seconds": round(time.perf_counter() - t0, 3),
                         "converged": bool(rep.converged), "displacement_max": rep.displacement_max,
                         "displacement_rms": rep.displacement_rms}
            log(f"{key}: c = {c:.3e}, n = {n:.3e} ({info[key]['seconds']:.2f} s, {rep.iterations} it)")
    out["_unavailable"] = unavailable
    out["_info"] = info
    out["_meshes"] = {k: {"vertices": m.n_vertices, "faces": m.n_faces, "dof": m.degrees_of_freedom}
                      for k, m in meshes.items()}
    out["_definitions"] = DEFINITIONS
    return out


def fmt(x) -> str:
    """A Table 1 cell: ``-`` for missing, ``0`` below 1e-20, else ``a.b×10^k`` as ``a.be±k``."""
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "-"
    if abs(x) < ZERO:
        return "0"
    return f"{x:.1e}"


def table_text(res: dict) -> str:
    """The paper's layout, each cell ``ours [paper]``."""
    cols = [("sphere", "fixed"), ("torus", "fixed"), ("torus", "moving"), ("disk", "fixed"), ("disk", "moving")]
    titles = {"sphere": "Sphere", "torus": "Torus", "disk": "Disk w/holes"}
    w = 19
    head1 = " " * 6 + "".join(f"{titles[m] + ', ' + mode + ' vertices':<{2 * w}}" for m, mode in cols)
    head2 = " " * 6 + "".join(f"{'c':<{w}}{'n':<{w}}" for _ in cols)
    lines = [head1, head2]
    for v in VERSIONS:
        row = f"v. {v}  "
        for m, mode in cols:
            for q in ("c", "n"):
                key = f"{m}/{mode}/v{v}/{q}"
                row += f"{fmt(res.get(key)) + ' [' + fmt(PAPER.get(key)) + ']':<{w}}"
        lines.append(row)
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="Reproduce Table 1 (residuals c and n) of Sun et al.")
    ap.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    ap.add_argument("--small", action="store_true", help="small generated meshes (for the tests)")
    ap.add_argument("--skip-moving", action="store_true", help="fixed vertices only")
    ap.add_argument("--max-iterations", type=int, default=None,
                    help="iterations of the joint (moving-vertex) optimiser (default: its own)")
    ap.add_argument("--solver", default="cg", choices=("cg", "direct", "auto"),
                    help="linear solver of the joint optimiser (default cg: the direct one fills in badly on tori)")
    ap.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    ap.add_argument("--moving-weights", default="",
                    help="weights of the joint optimiser, NAME=VALUE,... or a preset (default: the paper's); "
                         "e.g. proximity=1e-3")
    args = ap.parse_args(argv)
    from congviz.core.analysis import parse_weights

    moving_weights = dict(parse_weights(args.moving_weights))
    t0 = time.perf_counter()

    def log(msg):
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    res = compute(small=args.small, moving=not args.skip_moving, max_iterations=args.max_iterations,
                  solver=args.solver, log=log, moving_weights=moving_weights)
    res["_seconds"] = round(time.perf_counter() - t0, 2)
    if args.json:
        print(json.dumps(res))
        return 0
    print("Table 1: residuals after optimising the normal congruence; each cell: ours [paper]")
    print(DEFINITIONS)
    meshes = res["_meshes"]
    print("meshes: " + "; ".join(f"{k} {d['vertices']} vertices, {d['faces']} faces, d.o.f. 2χ−b = {d['dof']}"
                                 for k, d in meshes.items()))
    print(f"fixed vertices: optimize_normals, regularisation mu = {DEFAULT_REGULARIZATION:g} (default), "
          "unit length exact, boundary normals fixed; moving vertices: optimize_mesh_and_normals, "
          f"weights {moving_weights or 'the paper’s (Fig. 11)'} (unit length a penalty)")
    its = {k: v.get("iterations") for k, v in res["_info"].items() if "/moving/" in k}
    if its:
        print("joint optimiser iterations: " + ", ".join(f"{k} {v}" for k, v in its.items()))
    print()
    print(table_text(res))
    print()
    for key, why in res["_unavailable"].items():
        print(f"not available: {key}: {why}")
    print(f"({res['_seconds']:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
