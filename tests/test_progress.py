"""Progress on stderr only on a terminal, ``--quiet``, and Ctrl-C: exit 130, no traceback, nothing partial."""

import os
import pty
import select
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from congviz.core.optimize import Progress
from congviz.progress import Reporter

ROOT = Path(__file__).resolve().parents[1]
TORUS = str(ROOT / "assets" / "torus.obj")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def spawn_with_tty_stderr(argv, cwd):
    """Start ``python -m congviz ARGV`` with stderr on a pseudo-terminal; returns (proc, master fd)."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "congviz", *argv], cwd=cwd, env=ENV, stdout=subprocess.PIPE,
                            stderr=slave, stdin=subprocess.DEVNULL)
    os.close(slave)
    return proc, master


def read_until(master, needle: str, timeout: float) -> str:
    buf, end = b"", time.monotonic() + timeout
    while time.monotonic() < end and needle.encode() not in buf:
        r, _, _ = select.select([master], [], [], 0.2)
        if r:
            try:
                chunk = os.read(master, 4096)
            except OSError:  # the child closed the terminal
                break
            if not chunk:
                break
            buf += chunk
    return buf.decode(errors="replace")


def drain(master) -> str:
    out = b""
    while True:
        r, _, _ = select.select([master], [], [], 0.5)
        if not r:
            break
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    return out.decode(errors="replace")


def test_reporter_writes_only_when_enabled_and_erases_its_line():
    import io

    s = io.StringIO()
    r = Reporter(True, stream=s, label="m", interval=0.0)
    r.optimiser(Progress(3, 30, 1.5e-4, 0.0, 1.0, 2.25))
    assert "m: iteration 3/30  c = 1.500e-04  2.2 s" in s.getvalue()
    r.batch(2, 5, failed=1)
    assert "2/5 meshes done (1 failed)" in s.getvalue()
    r.close()
    assert s.getvalue().endswith("\r\x1b[K")
    quiet = io.StringIO()
    q = Reporter(False, stream=quiet)
    q.optimiser(Progress(1, 30, 1.0, 0.0, 1.0, 0.1))
    q.status("x")
    q.close()
    assert quiet.getvalue() == ""


@pytest.mark.slow
def test_progress_on_a_terminal_nothing_on_a_pipe_and_quiet(tmp_path):
    proc, master = spawn_with_tty_stderr(["analyze", TORUS, "--out", "t.vtp"], tmp_path)
    out, _ = proc.communicate(timeout=300)
    err = drain(master)
    assert proc.returncode == 0
    assert "torus.obj: iteration 1/30  c = " in err and "\x1b[K" in err
    assert "wrote t.vtp" in out.decode()
    # stderr is a pipe: no progress at all
    p = subprocess.run([sys.executable, "-m", "congviz", "analyze", TORUS], cwd=tmp_path, env=ENV,
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and p.stderr == ""
    # a terminal, but --quiet
    proc, master = spawn_with_tty_stderr(["lines", TORUS, "--quiet"], tmp_path)
    proc.communicate(timeout=300)
    assert proc.returncode == 0 and drain(master) == ""


@pytest.mark.slow
def test_lines_and_render_report_their_phases(tmp_path):
    proc, master = spawn_with_tty_stderr(["lines", TORUS], tmp_path)
    proc.communicate(timeout=300)
    assert proc.returncode == 0 and "tracing principal lines" in drain(master)
    proc, master = spawn_with_tty_stderr(["render", TORUS, "--out", "t.png"], tmp_path)
    proc.communicate(timeout=300)
    err = drain(master)
    assert proc.returncode == 0 and "rendering" in err and "iteration 1/30" in err


@pytest.mark.slow
def test_batch_reports_meshes_done_on_a_terminal(tmp_path):
    saddle = str(ROOT / "assets" / "saddle.obj")
    proc, master = spawn_with_tty_stderr(["batch", TORUS, saddle, "--out", "o", "--workers", "1"], tmp_path)
    out, _ = proc.communicate(timeout=300)
    err = drain(master)
    assert proc.returncode == 0, err
    assert "batch: 1/2 meshes done" in err and "batch: 2/2 meshes done" in err
    assert "2 meshes: 2 analysed" in out.decode()


def assert_clean_interrupt(proc, master, folder: Path, allowed=()):
    proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:  # pragma: no cover - the failure this test is about
        proc.kill()
        raise
    err = drain(master)
    assert proc.returncode == 130, err
    assert "congviz: interrupted" in err and "Traceback" not in err and "KeyboardInterrupt" not in err
    left = sorted(p.name for p in folder.iterdir())
    assert all(name in allowed for name in left), left


@pytest.mark.slow
def test_ctrl_c_during_analyze_exits_130_without_a_partial_file(tmp_path):
    # moving vertices with the paper's weights: several seconds of iterations on the torus
    proc, master = spawn_with_tty_stderr(["analyze", TORUS, "--move-vertices", "--max-iterations", "200",
                                          "--out", "t.npz"], tmp_path)
    seen = read_until(master, "iteration 1/", timeout=120)
    assert "iteration 1/" in seen, seen
    assert_clean_interrupt(proc, master, tmp_path)


@pytest.mark.slow
def test_ctrl_c_during_batch_cancels_the_workers_and_writes_no_summary(tmp_path):
    src, out = tmp_path / "in", tmp_path / "out"
    src.mkdir()
    n = 12  # enough work that the batch is still running when the first mesh is done, even on a fast machine
    for i in range(n):
        shutil.copy(TORUS, src / f"t{i}.obj")
    proc, master = spawn_with_tty_stderr(["batch", str(src), "--out", str(out), "--workers", "2",
                                          "--move-vertices", "--max-iterations", "200"], tmp_path)
    seen = read_until(master, f"/{n} meshes done", timeout=120)  # the workers are up and optimising
    assert f"/{n} meshes done" in seen, seen
    assert proc.poll() is None
    t0 = time.monotonic()
    # finished meshes (complete result + row file) may stay; no summary, no temporary file
    done = {f"t{i}{s}" for i in range(n) for s in (".npz", ".summary.json")}
    assert_clean_interrupt(proc, master, out, allowed=done)
    assert time.monotonic() - t0 < 30
    assert not (out / "summary.csv").exists()
    # no worker process survives its parent
    time.sleep(0.5)
    ps = subprocess.run(["ps", "-o", "pid=,ppid=", "-e"], capture_output=True, text=True).stdout.split()
    assert str(proc.pid) not in ps[1::2]


@pytest.mark.slow
@pytest.mark.parametrize("argv", [["analyze", TORUS], ["batch", TORUS, "--out", "o"]])
def test_no_progress_when_stderr_is_not_a_terminal(tmp_path, argv):
    p = subprocess.run([sys.executable, "-m", "congviz", *argv], cwd=tmp_path, env=ENV, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0 and p.stderr == "", p.stderr
