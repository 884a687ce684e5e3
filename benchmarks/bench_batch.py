"""Throughput of ``congviz batch``: meshes per minute with 1 and 2 local workers (and on Dask).

    python benchmarks/bench_batch.py                    # the real meshes: assets/bunny.obj, assets/real/*.obj
    python benchmarks/bench_batch.py --workers 1,2,4 --repeat 3 --dask
    python benchmarks/bench.py --with batch             # the same, after the main table

Each configuration runs in a fresh process (``spawn``) so that the peak memory of its worker
processes can be read from ``getrusage(RUSAGE_CHILDREN)``; the configurations are interleaved
over the repeats and medians reported. The wall time includes starting the worker processes
(about a second each, importing numpy/scipy/congviz), which is what a user waits for.
``compute`` is the sum of the per-mesh analysis times in the summary (one worker's view).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

def default_meshes() -> list[str]:
    return [str(ROOT / "assets" / "bunny.obj"), *sorted(str(p) for p in (ROOT / "assets" / "real").glob("*.obj"))]


def _run(meshes, workers, dask, q) -> None:
    import resource

    from congviz.batch import run_batch

    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        if dask:
            from distributed import LocalCluster

            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                t_up = time.perf_counter() - t0
                rep = run_batch(meshes, out, scheduler=cluster.scheduler_address, resume=False)
        else:
            t_up = 0.0
            rep = run_batch(meshes, out, workers=workers, resume=False)
        wall = time.perf_counter() - t0
    peak_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    q.put({
        "executor": "dask" if dask else "pool", "workers": workers, "meshes": len(rep.rows),
        "failed": rep.n_failed, "faces": int(sum(r["faces"] or 0 for r in rep.rows)), "wall_s": wall,
        "cluster_start_s": t_up, "compute_s": float(sum(r["seconds"] or 0.0 for r in rep.rows)),
        "meshes_per_min": 60.0 * len(rep.rows) / wall, "worker_peak_rss_gb": peak_kb / 1e6,
    })


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--meshes", nargs="*", default=None, help="mesh files (default: the real meshes)")
    ap.add_argument("--workers", default="1,2")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--dask", action="store_true", help="also on a Dask LocalCluster with as many workers")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--markdown", action="store_true", help="end with a Markdown table")
    args = ap.parse_args(argv)
    meshes = args.meshes or default_meshes()
    configs = [(int(n), False) for n in args.workers.split(",")]
    if args.dask:
        configs += [(n, True) for n, _ in list(configs)]
    ctx = mp.get_context("spawn")
    runs: dict = {c: [] for c in configs}
    for _ in range(args.repeat):
        for c in configs:
            q = ctx.Queue()
            p = ctx.Process(target=_run, args=(meshes, c[0], c[1], q))
            p.start()
            runs[c].append(q.get())
            p.join()
    rows = []
    for c, rs in runs.items():
        row = dict(rs[0])
        for k in ("wall_s", "cluster_start_s", "compute_s", "meshes_per_min", "worker_peak_rss_gb"):
            row[k] = statistics.median(r[k] for r in rs)
        row["repeats"] = len(rs)
        rows.append(row)
        if not args.json:
            print(f"{row['executor']:4s} {row['workers']} worker(s): {row['meshes']} meshes ({row['faces']} faces, "
                  f"{row['failed']} failed) in {row['wall_s']:.1f} s = {row['meshes_per_min']:.1f} meshes/min; "
                  f"compute {row['compute_s']:.1f} s, worker peak {row['worker_peak_rss_gb']:.2f} GB"
                  + (f", cluster start {row['cluster_start_s']:.1f} s" if c[1] else ""), flush=True)
    if args.json:
        print(json.dumps(rows, indent=1))
    elif args.markdown:
        print(f"\n| executor | workers | wall (median of {args.repeat}) | meshes/min | sum of per-mesh seconds "
              "| worker peak RSS |\n|---|---|---|---|---|---|")
        for r in rows:
            name = "Dask `LocalCluster` (processes)" if r["executor"] == "dask" else "process pool"
            print(f"| {name} | {r['workers']} | {r['wall_s']:.1f} s | {r['meshes_per_min']:.1f} "
                  f"| {r['compute_s']:.1f} s | {r['worker_peak_rss_gb']:.2f} GB |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
