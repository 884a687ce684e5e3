"""Batches under hostile conditions: a killed parent, two batches in one folder, a killed run's
debris, odd inputs and outputs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from congviz.batch import BatchError, Task, _remove_temporaries, expand_inputs, plan, remove_debris, run_batch
from congviz.core.atomic import temporary_owner, temporary_prefix

ASSETS = Path(__file__).resolve().parents[1] / "assets"


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as fh:
            return "\nState:\tZ" not in fh.read()
    except FileNotFoundError:
        return False


def test_workers_exit_when_the_batch_is_killed(tmp_path):
    """After ``kill -9`` of a batch its workers must not analyse, write and block on for nobody."""
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(f"""
        import os, time
        from congviz.batch import Task, _run_local

        def slow(task):
            open(os.path.join({str(tmp_path)!r}, f"worker-{{os.getpid()}}"), "w").close()
            time.sleep(120)
            return {{}}

        if __name__ == "__main__":
            tasks = [Task(source=str(i), output="", row_path="", settings={{}}, name=str(i)) for i in range(2)]
            _run_local(tasks, 2, lambda i, row: None, fn=slow)
    """))
    parent = subprocess.Popen([sys.executable, str(script)])
    try:
        deadline = time.monotonic() + 120
        while len(list(tmp_path.glob("worker-*"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.2)
        pids = [int(p.name.split("-")[1]) for p in tmp_path.glob("worker-*")]
        assert len(pids) == 2
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait()
    t0 = time.monotonic()
    while any(_alive(p) for p in pids) and time.monotonic() - t0 < 10:
        time.sleep(0.1)
    survivors = [p for p in pids if _alive(p)]
    for p in survivors:  # never leave them behind, even when the test fails
        os.kill(p, signal.SIGKILL)
    assert not survivors
    assert time.monotonic() - t0 < 5


def _task(out: Path, name="bunny") -> Task:
    return Task(source="x.obj", output=str(out / f"{name}.npz"), row_path=str(out / f"{name}.summary.json"),
                settings={}, name=name)


def test_temporary_names_carry_their_writer():
    prefix = temporary_prefix("/x/bunny.npz")
    assert temporary_owner(prefix + "abc.npz", "bunny.npz") == os.getpid()
    assert temporary_owner(".bunny.npz.k2j3l4.npz", "bunny.npz") is None
    assert temporary_owner(".other.npz.1-a.npz", "bunny.npz") is False


def test_clean_up_removes_only_this_runs_temporaries(tmp_path):
    """Two batches write into one folder: Ctrl-C in one must not delete the other's temporary files."""
    task = _task(tmp_path)
    mine = tmp_path / ".bunny.npz.4242-aaaa.npz"
    other = tmp_path / f".bunny.npz.{os.getpid()}-bbbb.npz"  # a live process: another batch writing
    legacy = tmp_path / ".bunny.npz.cccc.npz"
    for p in (mine, other, legacy):
        p.write_bytes(b"")
    _remove_temporaries([task], [4242])
    assert not mine.exists() and other.exists() and legacy.exists()


def test_resume_removes_a_killed_runs_debris_only(tmp_path):
    task = _task(tmp_path)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    debris = tmp_path / f".bunny.npz.{dead.pid}-aaaa.npz"
    live = tmp_path / f".bunny.summary.json.{os.getpid()}-bbbb.json"
    old = tmp_path / ".bunny.npz.cccc.npz"
    recent_legacy = tmp_path / ".bunny.npz.dddd.npz"
    for p in (debris, live, old, recent_legacy):
        p.write_bytes(b"")
    os.utime(old, (time.time() - 3600, time.time() - 3600))
    assert remove_debris([task]) == 2
    assert not debris.exists() and not old.exists()
    assert live.exists() and recent_legacy.exists()


def test_a_real_batch_resume_cleans_a_killed_runs_temporaries(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    debris = out / f".torus.npz.{dead.pid}-zzzz.npz"
    debris.write_bytes(b"")
    report = run_batch([str(ASSETS / "torus.obj")], out, {"max_iterations": 2}, workers=1)
    assert report.counts["ok"] == 1
    assert not debris.exists()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


# ------------------------------------------------------------------------------ inputs and outputs
def test_a_symlinked_subfolder_is_searched_and_a_symlink_loop_is_not_followed(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    for name in ("a.obj", "b.obj"):
        (real / name).write_bytes((ASSETS / "torus.obj").read_bytes())
    top = tmp_path / "top"
    top.mkdir()
    (top / "linked").symlink_to(real, target_is_directory=True)
    (top / "loop").symlink_to(top, target_is_directory=True)  # top/loop/loop/... forever
    found = expand_inputs([str(top)])
    assert sorted(p.name for p in found) == ["a.obj", "b.obj"]
    found = expand_inputs([str(top / "**" / "*.obj")])
    assert sorted(p.name for p in found) == ["a.obj", "b.obj"]
    assert all(len(p.parts) < 20 for p in found)


def test_another_spelling_of_the_out_folder_resumes(tmp_path, monkeypatch):
    out = tmp_path / "out"
    run_batch([str(ASSETS / "torus.obj")], out, {"max_iterations": 2}, workers=1)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "alias").symlink_to(out, target_is_directory=True)
    for spelling in ("out/", "./out", "alias", str(out) + "/./"):
        report = run_batch([str(ASSETS / "torus.obj")], spelling, {"max_iterations": 2}, workers=1)
        assert report.counts["skipped"] == 1, spelling


def test_an_unwritable_out_folder_is_refused_before_any_work(tmp_path, monkeypatch):
    """A probe file is written before any mesh is analysed, not the summary after all of them."""
    import congviz.core.atomic as atomic

    out = tmp_path / "out"
    out.mkdir()

    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(atomic, "_mkstemp", refuse)
    calls = []
    monkeypatch.setattr("congviz.batch._run_local", lambda *a, **k: calls.append(a))
    with pytest.raises(BatchError, match="cannot write into the folder"):
        run_batch([str(ASSETS / "torus.obj")], out, workers=1)
    assert calls == [] and list(out.iterdir()) == []


@pytest.mark.parametrize("address, fragment", [
    ("garbage://x", "not a scheduler address"),
    ("localhost", "not a scheduler address"),
    ("tcp://127.0.0.1:9", "cannot reach the Dask scheduler"),
])
def test_bad_scheduler_addresses_are_one_line_in_a_real_process(tmp_path, address, fragment):
    """One line, before any ``distributed.Client`` exists (a failed client blocks 20 s in its finaliser
    and prints a traceback at exit)."""
    r = subprocess.run([sys.executable, "-m", "congviz", "batch", str(ASSETS / "torus.obj"), "--out",
                        str(tmp_path / "o"), "--scheduler", address], capture_output=True, text=True, timeout=120)
    err = r.stderr.strip()
    assert r.returncode == 2 and len(err.splitlines()) == 1 and fragment in err, err


def test_plan_is_unchanged_for_plain_inputs(tmp_path):
    tasks = plan([str(ASSETS / "torus.obj")], tmp_path / "o")
    assert [t.name for t in tasks] == ["torus"]
