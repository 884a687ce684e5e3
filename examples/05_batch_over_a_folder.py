"""
A batch over a folder
=====================

``congviz.batch.run_batch`` (the ``congviz batch`` command) analyses every mesh of a folder on a
pool of worker processes, writes one result per mesh and a summary table with one row per mesh
(faces, components, c, β, H/K quantiles, seconds, warnings, errors). A second run skips the
meshes whose result is newer than the input. Here: the bundled samples, then a chart of the table.
"""

import csv
import os
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from congviz.batch import run_batch  # noqa: E402


def main():
    assets = Path(__file__).resolve().parents[1] / "assets"
    with tempfile.TemporaryDirectory() as results:
        report = run_batch([str(assets / "*.obj")], results, workers=2)
        print(f"{len(report.rows)} meshes in {report.seconds:.1f} s: {report.counts}")
        again = run_batch([str(assets / "*.obj")], results, workers=2)
        print(f"second run: {again.counts['skipped']} up to date, {again.seconds:.2f} s")
        with open(Path(results) / "summary.csv", newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if r["status"] in ("ok", "skipped")]

    names = [r["mesh"] for r in rows]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4), constrained_layout=True)
    ax1.bar(names, [float(r["c"]) for r in rows], color="tab:blue")
    ax1.set_yscale("log")
    ax1.set_title("normality residual c (version 2)")
    ax2.bar(names, [float(r["beta_median"]) for r in rows], color="tab:orange")
    ax2.set_title("median beta (deg): congruence line vs face normal")
    for ax in (ax1, ax2):
        ax.tick_params(axis="x", rotation=45)

    out = os.environ.get("CONGVIZ_EXAMPLES_OUT")
    if out:
        fig.savefig(f"{out}/batch_over_a_folder.png", dpi=100)


if __name__ == "__main__":  # the worker processes import this file: run only once
    main()
