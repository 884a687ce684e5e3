"""Rebuild the minimal-surface samples in ``assets/minimal/`` (deterministic).

    python scripts/make_minimal_assets.py [--out assets/minimal] [--n 24]

For each of the catenoid, helicoid, Enneper and Scherk pieces of :mod:`congviz.core.minimal`:

* ``NAME.obj`` — the triangulated smooth sample with its **exact** unit normals as ``vn`` lines
  (``congviz minimal`` and ``--normals file`` start from them);
* ``NAME-pp.obj`` — the Pinkall–Polthier discrete minimal surface with the same boundary (area
  minimisation: the cotangent Laplace system iterated from the smooth sample), without normals
  (there is no exact normal; the jet fit estimates them).

Prints, per file, the largest discrete mean curvature normal ``|(L a)_i| / A_i · h`` over interior
vertices (0 for a discrete minimal surface).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from congviz.core.io.writers import write_obj
from congviz.core.minimal import SAMPLE_NAMES, discrete_mean_curvature, minimal_sample, pinkall_polthier

ROOT = Path(__file__).resolve().parents[1]
#: Pinkall–Polthier steps at most (each one a sparse solve; the iteration keeps its best iterate)
PP_STEPS = 1000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "assets" / "minimal"))
    ap.add_argument("--n", type=int, default=24, help="grid cells along a side (default 24)")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in SAMPLE_NAMES:
        s = minimal_sample(name, args.n)
        write_obj(out / f"{name}.obj", s.mesh.vertices, s.mesh.faces, s.normals,
                  comment=f"{name}: smooth minimal surface sample, exact unit normals (congviz); up: z")
        pp, steps = pinkall_polthier(s.mesh, iterations=PP_STEPS)
        write_obj(out / f"{name}-pp.obj", pp.vertices, pp.faces,
                  comment=f"{name}: Pinkall-Polthier discrete minimal surface, boundary of {name}.obj (congviz); up: z")
        print(f"{name}: {s.mesh.n_faces} faces; |H n| h: smooth {discrete_mean_curvature(s.mesh):.2e}, "
              f"Pinkall-Polthier {discrete_mean_curvature(pp):.2e} after {steps} steps")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
