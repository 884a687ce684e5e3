"""The H = 0 normal congruence search on the minimal-surface samples (docs/minimal-surfaces.md).

    python benchmarks/minimal_search.py [--assets assets/minimal] [--markdown]

For every ``.obj`` in the folder (the smooth samples with their exact normals, the Pinkall–Polthier
surfaces without): :func:`congviz.core.minimal.analyze_minimal` from the file's normals (smooth
samples) and from the jet-fit normals, at every μ of :data:`congviz.core.minimal.MU_PATH`; then the
discrete mean curvature normal of the mesh itself. Prints one row per (mesh, normals, μ).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from congviz.core.io import load_mesh
from congviz.core.minimal import MU_PATH, analyze_minimal, discrete_mean_curvature

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--assets", default=str(ROOT / "assets" / "minimal"))
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    rows = []
    for path in sorted(Path(args.assets).glob("*.obj")):
        mesh, _ = load_mesh(path)
        starts = (["file"] if mesh.vertex_normals_file is not None else []) + ["jet"]
        hn = discrete_mean_curvature(mesh)
        for normals in starts:
            for mu in MU_PATH:
                t0 = time.perf_counter()
                s = analyze_minimal(mesh, normals=normals, mu=mu).summary()
                sec = time.perf_counter() - t0
                rows.append((path.stem, mesh.n_faces, hn, normals, s, sec))
                print(f"{path.stem:13s} {mesh.n_faces:5d} faces |Hn|h {hn:.1e}  {normals:4s} μ {mu:<6g} "
                      f"c {s['residual_c_initial']:.2e} → {s['residual_c']:.2e}  max|H|h {s['h_H_max_initial']:.2e} → "
                      f"{s['h_H_max']:.2e}  turn max {s['normal_turn_max']:6.2f}°  |e| {s['length_min']:.2f}-"
                      f"{s['length_max']:.2f}  fail {s['faces_failing']:4d}  {'FOUND' if s['found'] else '-'}  "
                      f"{sec:.2f} s", flush=True)
    if args.markdown:
        print("\n| mesh | faces | normals | μ | c | max \\|H\\|·h | max turn (°) | \\|e\\| | failing faces "
              "(boundary / inside) | found |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for stem, nf, _, normals, s, _ in rows:
            print(f"| {stem} | {nf} | {normals} | {s['mu']:g} | {s['residual_c_initial']:.1e} → {s['residual_c']:.1e} "
                  f"| {s['h_H_max_initial']:.1e} → {s['h_H_max']:.1e} | {s['normal_turn_max']:.2f} | "
                  f"{s['length_min']:.2f}-{s['length_max']:.2f} | {s['faces_failing']} "
                  f"({s['faces_failing_at_boundary']} / {s['faces_failing_inside']}) | "
                  f"{'yes' if s['found'] else 'no'} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
