"""``congviz batch``: folders and globs, one result per mesh, the summary, failures, resume, Dask."""

import csv
import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from congviz import analyze
from congviz.batch import SUMMARY_COLUMNS, BatchError, expand_inputs, result_names, run_batch
from congviz.cli import main
from congviz.core.analysis import Analysis, AnalysisSettings

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "assets"
SMALL = ("icosphere.obj", "saddle.obj", "cylinder.obj")


@pytest.fixture
def folder(tmp_path):
    d = tmp_path / "in"
    (d / "sub").mkdir(parents=True)
    shutil.copy(ASSETS / SMALL[0], d / SMALL[0])
    shutil.copy(ASSETS / SMALL[1], d / "sub" / SMALL[1])
    (d / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")  # index out of range
    (d / "notes.txt").write_text("not a mesh")
    return d


def read_summary(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_folder_batch_writes_one_result_per_mesh_and_records_the_failure(folder, tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["batch", str(folder), "--out", str(out), "--workers", "1"])
    cap = capsys.readouterr()
    assert code == 1  # one mesh failed; the batch went on
    assert "broken.obj" in cap.err and "Traceback" not in cap.err
    rows = {r["mesh"]: r for r in read_summary(out / "summary.csv")}
    assert set(rows) == {"broken", "icosphere", "saddle"}  # recursive, mesh suffixes only
    assert rows["broken"]["status"] == "failed" and "broken.obj" in rows["broken"]["error"]
    assert "out of range" in rows["broken"]["error"]
    assert not (out / "broken.npz").exists()
    for name, src in (("icosphere", folder / SMALL[0]), ("saddle", folder / "sub" / SMALL[1])):
        r = rows[name]
        assert r["status"] == "ok" and r["error"] == ""
        res = Analysis.load(out / f"{name}.npz")
        ref = analyze(src)
        np.testing.assert_allclose(res.H, ref.H, rtol=1e-9, atol=1e-12)
        assert int(r["faces"]) == ref.mesh.n_faces and int(r["vertices"]) == ref.mesh.n_vertices
        assert int(r["components"]) == 1
        assert float(r["c"]) == pytest.approx(ref.residual_c, rel=1e-6)
        assert float(r["H_p50"]) == pytest.approx(float(np.median(ref.H)), rel=1e-9, abs=1e-12)
        assert float(r["K_min"]) == pytest.approx(float(ref.K.min()), rel=1e-9, abs=1e-12)
        assert float(r["beta_max"]) == pytest.approx(float(np.nanmax(ref.beta)), rel=1e-9)
        assert float(r["seconds"]) > 0
    assert list(read_summary(out / "summary.csv")[0]) == list(SUMMARY_COLUMNS)
    # the icosphere is a unit sphere: H = -1 with outward normals (paper's sign)
    assert float(rows["icosphere"]["H_p50"]) == pytest.approx(-1.0, abs=2e-3)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporary files


@pytest.mark.slow
def test_parquet_summary_matches_the_csv(folder, tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "out"
    rep = run_batch([str(folder)], out, workers=1)
    assert [p.name for p in rep.summary_paths] == ["summary.csv", "summary.parquet"]
    table = pq.read_table(out / "summary.parquet").to_pylist()
    rows = read_summary(out / "summary.csv")
    assert [t["mesh"] for t in table] == [r["mesh"] for r in rows]
    for t, r in zip(table, rows, strict=True):
        assert t["status"] == r["status"]
        if r["status"] == "ok":
            assert t["H_p95"] == pytest.approx(float(r["H_p95"]), rel=1e-15)
            assert t["faces"] == float(r["faces"])
        else:
            assert t["faces"] is None and t["error"] == r["error"]


@pytest.mark.slow
def test_resume_skips_up_to_date_meshes_and_redoes_changed_ones(tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    for name in SMALL[:2]:
        shutil.copy(ASSETS / name, src / name)
    out = tmp_path / "out"
    first = run_batch([str(src)], out, workers=1)
    assert first.counts["ok"] == 2
    mtimes = {p.name: p.stat().st_mtime_ns for p in out.glob("*.npz")}
    second = run_batch([str(src)], out, workers=1)
    assert second.counts == {"ok": 0, "skipped": 2, "failed": 0, "cancelled": 0}
    assert {p.name: p.stat().st_mtime_ns for p in out.glob("*.npz")} == mtimes  # not rewritten
    for a, b in zip(first.rows, second.rows, strict=True):  # the summary keeps the stored numbers
        assert a["c"] == b["c"] and a["H_p50"] == b["H_p50"] and a["faces"] == b["faces"]
    # an input newer than its result is redone
    later = time.time() + 5
    os.utime(src / SMALL[0], (later, later))
    third = run_batch([str(src)], out, workers=1)
    assert {r["mesh"]: r["status"] for r in third.rows} == {"icosphere": "ok", "saddle": "skipped"}
    # other settings: everything is redone
    fourth = run_batch([str(src)], out, AnalysisSettings(normality=1), workers=1)
    assert fourth.counts["ok"] == 2


@pytest.mark.slow
def test_globs_formats_and_name_collisions(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    shutil.copy(ASSETS / "saddle.obj", a / "m.obj")
    shutil.copy(ASSETS / "icosphere.obj", b / "m.obj")
    paths = expand_inputs([str(tmp_path / "*" / "*.obj")])
    assert [p.parent.name for p in paths] == ["a", "b"]
    assert result_names(paths) == ["a__m", "b__m"]
    assert result_names([Path("x/m.obj"), Path("x/m.ply")]) == ["m_obj", "m_ply"]
    out = tmp_path / "out"
    rep = run_batch([str(tmp_path / "*" / "*.obj")], out, fmt="csv", workers=2)
    assert rep.counts["ok"] == 2
    assert (out / "a__m.csv").exists() and (out / "b__m.csv").exists()


def test_bad_requests_are_one_line_errors(tmp_path, capsys):
    for argv, needle in (
        (["batch", str(tmp_path / "missing.obj"), "--out", str(tmp_path / "o")], "no such file"),
        (["batch", str(tmp_path / "*.stl"), "--out", str(tmp_path / "o")], "matches no mesh"),
        (["batch", str(tmp_path), "--out", str(tmp_path / "o")], "no mesh files"),
        (["batch", str(ASSETS / "torus.obj"), "--out", str(tmp_path / "o"), "--workers", "0"], "--workers"),
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    (tmp_path / "file").write_text("x")
    with pytest.raises(BatchError, match="not a folder"):
        run_batch([str(ASSETS / "torus.obj")], tmp_path / "file")


@pytest.mark.slow
def test_dask_scheduler_runs_the_same_tasks(folder, tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    out_local, out_dask = tmp_path / "local", tmp_path / "dask"
    run_batch([str(folder)], out_local, workers=1)
    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        code = main(["batch", str(folder), "--out", str(out_dask), "--format", "vtp",
                     "--scheduler", cluster.scheduler_address, "--quiet"])
        assert code == 1  # broken.obj
        assert capsys.readouterr().out == ""
        # a second run on the cluster resumes
        rep = run_batch([str(folder)], out_dask, fmt="vtp", scheduler=cluster.scheduler_address)
        assert rep.counts == {"ok": 0, "skipped": 2, "failed": 1, "cancelled": 0}
    local = {r["mesh"]: r for r in read_summary(out_local / "summary.csv")}
    dask = {r["mesh"]: r for r in read_summary(out_dask / "summary.csv")}
    assert set(local) == set(dask)
    for name in ("icosphere", "saddle"):
        assert float(dask[name]["c"]) == pytest.approx(float(local[name]["c"]), rel=1e-9)
        assert dask[name]["output"].endswith(f"{name}.vtp")
    import pyvista as pv

    ico = pv.read(out_dask / "icosphere.vtp")
    np.testing.assert_allclose(ico.cell_data["H"], Analysis.load(out_local / "icosphere.npz").H, rtol=1e-9)


@pytest.mark.slow
def test_unreachable_scheduler_is_a_usage_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    import socket

    with socket.socket() as s:  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = main(["batch", str(ASSETS / "saddle.obj"), "--out", str(tmp_path / "o"),
                 "--scheduler", f"tcp://127.0.0.1:{port}"])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the Dask scheduler" in err and "Traceback" not in err


@pytest.mark.slow
def test_components_and_warnings_are_in_the_summary(tmp_path):
    from congviz.core.surfaces import icosphere_mesh

    m = icosphere_mesh(2)
    lines = [f"v {x:.17g} {y:.17g} {z:.17g}" for x, y, z in m.vertices]
    lines += [f"v {x + 3:.17g} {y:.17g} {z:.17g}" for x, y, z in m.vertices]  # a second sphere beside it
    n = m.n_vertices
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in m.faces]
    lines += [f"f {a + n + 1} {b + n + 1} {c + n + 1}" for a, b, c in m.faces]
    src = tmp_path / "two.obj"
    src.write_text("\n".join(lines) + "\n")
    rep = run_batch([str(src)], tmp_path / "out", workers=1)
    row = rep.rows[0]
    assert row["status"] == "ok" and row["components"] == 2 and row["faces"] == 2 * m.n_faces
    assert "2 connected components" in row["warnings"]


def test_workers_and_scheduler_are_exclusive(capsys):
    assert main(["batch", str(ASSETS / "saddle.obj"), "--out", "o", "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "not both" in capsys.readouterr().err


def test_cluster_cancel_flag_stops_a_running_mesh_and_writes_nothing(tmp_path):
    distributed = pytest.importorskip("distributed")
    import pickle

    from congviz.batch import ClusterCancel, plan, run_task

    with distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=1,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        event = distributed.Event("congviz-test-cancel", client=client)
        flag = pickle.loads(pickle.dumps(ClusterCancel(event.name, interval=0.0)))  # as sent to a worker
        task = plan([str(ASSETS / "torus.obj")], tmp_path, AnalysisSettings(move_vertices=True))[0]
        assert not flag.is_set()
        event.set()
        row = client.submit(run_task, task, cancel=flag, pure=False).result()
    assert row["status"] == "cancelled" and row["error"] == "cancelled"
    assert list(tmp_path.iterdir()) == []
    assert not ClusterCancel("no-scheduler").is_set()  # outside a cluster: never cancelled


def crash_on_saddle(task):
    """A task function whose worker process dies on one mesh (as a segfault in a native library would)."""
    if task.name == "saddle":
        os._exit(1)
    from congviz.batch import run_task

    return run_task(task)


@pytest.mark.slow
def test_a_mesh_that_kills_its_worker_is_recorded_and_the_others_finish(tmp_path):
    from congviz.batch import _run_local, plan

    tasks = plan([str(ASSETS / n) for n in SMALL], tmp_path, AnalysisSettings())
    rows = {}
    _run_local(tasks, 2, lambda i, row: rows.__setitem__(tasks[i].name, row), fn=crash_on_saddle)
    assert set(rows) == {"icosphere", "saddle", "cylinder"}
    assert rows["saddle"]["status"] == "failed" and "worker process died" in rows["saddle"]["error"]
    assert rows["icosphere"]["status"] == "ok" and rows["cylinder"]["status"] == "ok"
    assert (tmp_path / "icosphere.npz").exists() and not (tmp_path / "saddle.npz").exists()


@pytest.mark.slow
def test_ply_results_inside_an_input_folder_are_not_inputs_next_time(tmp_path):
    shutil.copy(ASSETS / "saddle.obj", tmp_path / "saddle.obj")
    out = tmp_path / "results"
    first = run_batch([str(tmp_path)], out, fmt="ply", workers=1)
    assert [r["mesh"] for r in first.rows] == ["saddle"] and (out / "saddle.ply").exists()
    second = run_batch([str(tmp_path)], out, fmt="ply", workers=1)
    assert [(r["mesh"], r["status"]) for r in second.rows] == [("saddle", "skipped")]


def test_plan_takes_settings_as_analyze_does(tmp_path):
    """``run_batch``/``plan`` settings: AnalysisSettings, a mapping, or None, checked before any work."""
    from congviz.batch import plan
    from congviz.core.analysis import AnalysisError

    src = [str(ASSETS / SMALL[0])]
    as_dict = plan(src, tmp_path, {"normality": 1, "weights": "denoise"})[0].settings
    assert as_dict == plan(src, tmp_path, AnalysisSettings(normality=1, weights="denoise"))[0].settings
    assert plan(src, tmp_path)[0].settings == AnalysisSettings().to_dict()
    for bad in ({"normalty": 1}, "v2"):
        with pytest.raises(AnalysisError):
            run_batch(src, tmp_path / "out", bad)
    assert not (tmp_path / "out").exists()  # refused before the folder is made


@pytest.mark.slow
def test_batch_workers_run_one_jet_fit_thread():
    """A batch's worker processes already run one per core: each runs the jet fit on one thread
    (``CONGVIZ_JET_THREADS``, set by the pool's start-up), not two."""
    import subprocess
    import sys

    from congviz import batch

    assert "CONGVIZ_JET_THREADS" in batch.THREAD_VARIABLES
    code = ("import os; from congviz.batch import _init_worker; _init_worker(None); "
            "from congviz.core import estimators; print(estimators.JET_THREADS)")
    env = {k: v for k, v in os.environ.items() if k != "CONGVIZ_JET_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "1"
