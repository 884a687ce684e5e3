"""Atomic outputs: every writer, under injected disk-full / permission / rename failures, leaves the
old file intact, no temporary file behind, and a one-line message naming the target and the reason.

The app's writers (File ▸ Save results / Export / Save session, ``view --screenshot``) are tested in
``tests/app/test_errors.py``; here the core and scene writers and the CLI commands.
"""

from __future__ import annotations

import os
import resource
import signal
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from faults import assert_untouched

from congviz.core.atomic import OutputError, atomic_write, atomic_write_bytes, atomic_write_text

ROOT = Path(__file__).resolve().parents[2]
TORUS = str(ROOT / "assets" / "torus.obj")
OLD = b"the user's old file, which must survive\n"
FAULTS = ("ENOSPC", "EACCES", "EXDEV")


@pytest.fixture(scope="module")
def analysis():
    from congviz.core.analysis import analyze
    from congviz.core.surfaces import torus_mesh

    return analyze(torus_mesh(24, 12))


@pytest.fixture(scope="module")
def lines(analysis):
    from congviz.core.lines import trace_kind

    return trace_kind(analysis.mesh, analysis.curvatures, "principal", normals=analysis.normals)


def _writers(analysis, lines):
    from congviz.core.io import write_obj
    from congviz.scene.lines import save_vtp
    from congviz.scene.render import write_png

    img = np.zeros((20, 30, 3), np.uint8)
    return {
        "r.npz": lambda p: analysis.save(p),
        "r.ply": lambda p: analysis.save(p),
        "lines.npz": lambda p: lines.to_npz(p),
        "lines.vtp": lambda p: save_vtp(lines, p),
        "shot.png": lambda p: write_png(p, img),
        "noisy.obj": lambda p: write_obj(p, analysis.mesh.vertices, analysis.mesh.faces),
        "notes.txt": lambda p: atomic_write_text(p, "x" * 1000),
    }


WRITERS = ("r.npz", "r.ply", "lines.npz", "lines.vtp", "shot.png", "noisy.obj", "notes.txt")


@pytest.mark.parametrize("fault", FAULTS)
@pytest.mark.parametrize("name", WRITERS)
@pytest.mark.parametrize("exists", [True, False])
def test_writer_failure_keeps_the_old_file(tmp_path, analysis, lines, write_fault, name, fault, exists):
    from congviz.cli import CliError

    target = tmp_path / name
    if exists:
        target.write_bytes(OLD)
    code = write_fault.inject(fault)
    with pytest.raises((OutputError, CliError)) as info:
        _writers(analysis, lines)[name](target)
    assert write_fault.calls >= 1
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{target}: cannot write:") and code in msg and ".tmp" not in msg
    assert_untouched(tmp_path, target, OLD if exists else None)


@pytest.mark.parametrize("name", WRITERS)
def test_writer_replaces_and_keeps_permissions(tmp_path, analysis, lines, name):
    target = tmp_path / name
    target.write_bytes(OLD)
    os.chmod(target, 0o640)
    _writers(analysis, lines)[name](target)
    assert target.read_bytes() != OLD and target.stat().st_size > 0
    assert stat.S_IMODE(target.stat().st_mode) == 0o640  # not mkstemp's 0o600
    assert_untouched(tmp_path, target, target.read_bytes())


def test_written_files_read_back(tmp_path, analysis, lines):
    import pyvista as pv

    from congviz.core.analysis import Analysis
    from congviz.core.lines import Polylines
    from congviz.scene.lines import save_vtp

    analysis.save(tmp_path / "r.npz")
    back = Analysis.load(tmp_path / "r.npz")
    np.testing.assert_array_equal(back.H, analysis.H)
    lines.to_npz(tmp_path / "l.npz")
    assert Polylines.from_npz(tmp_path / "l.npz").n_lines == lines.n_lines
    save_vtp(lines, tmp_path / "l.vtp")
    poly = pv.read(tmp_path / "l.vtp")
    assert poly.n_cells == int(np.sum(lines.counts >= 2)) and "kind" in poly.cell_data
    assert set(poly.cell_data["kind"]) <= {"principal-max", "principal-min"}
    new = (stat.S_IMODE(os.stat(tmp_path / "l.vtp").st_mode))
    assert new == 0o666 & ~_umask()


def _umask() -> int:
    m = os.umask(0o022)
    os.umask(m)
    return m


def test_writer_exception_and_empty_output(tmp_path):
    target = tmp_path / "x.bin"
    target.write_bytes(OLD)

    def boom(tmp):
        Path(tmp).write_bytes(b"half")
        raise ValueError("encoder broke")

    with pytest.raises(OutputError, match=r"x\.bin: cannot write: encoder broke"):
        atomic_write(target, boom)
    assert_untouched(tmp_path, target, OLD)
    with pytest.raises(OutputError, match="produced no data"):
        atomic_write(target, lambda tmp: None)  # a C++ writer that silently wrote nothing
    assert_untouched(tmp_path, target, OLD)
    with pytest.raises(OutputError, match="is a directory"):
        atomic_write_bytes(tmp_path, b"x")
    with pytest.raises(OutputError, match="does not exist"):
        atomic_write_bytes(tmp_path / "nope" / "x.bin", b"x")


@pytest.mark.parametrize("fault", ["ENOSPC", "EACCES"])
@pytest.mark.parametrize("argv, name", [
    (["analyze", TORUS, "--out"], "r.npz"),
    (["analyze", TORUS, "--out"], "r.ply"),
    (["lines", TORUS, "--kind", "principal", "--out"], "l.vtp"),
    (["lines", TORUS, "--kind", "principal", "--out"], "l.npz"),
    (["render", TORUS, "--size", "64x48", "--out"], "r.png"),
    (["noise", TORUS, "--vertex", "0.1", "--out"], "n.obj"),
])
@pytest.mark.slow
def test_cli_output_failure_is_one_line_exit_2(tmp_path, capsys, write_fault, fault, argv, name):
    from congviz.cli import main

    target = tmp_path / name
    target.write_bytes(OLD)
    write_fault.inject(fault)
    code = main([*argv, str(target)])
    _, err = capsys.readouterr()
    lines = [ln for ln in err.strip().splitlines() if not ln.startswith("warning:")]
    assert code == 2 and len(lines) == 1, err
    assert lines[0].startswith(f"congviz: error: {target}: cannot write:") and fault in lines[0]
    assert_untouched(tmp_path, target, OLD)


def _limit_file_size():  # child process: a real OS write failure, no injection
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))


@pytest.mark.parametrize("args, name", [
    (["lines", TORUS, "--kind", "principal", "--out"], "l.vtp"),
    (["analyze", TORUS, "--out"], "r.npz"),
])
@pytest.mark.slow
def test_real_write_failure_in_a_subprocess(tmp_path, args, name):
    """Under ``RLIMIT_FSIZE`` the kernel refuses to grow any file past 2 kB (``EFBIG``), as a full
    disk refuses (``ENOSPC``): the VTK writer path must not crash, the old file must survive."""
    target = tmp_path / name
    old = OLD * 200  # bigger than the limit: the old file itself is fine
    target.write_bytes(old)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-m", "congviz", *args, str(target)], capture_output=True, text=True,
                       env=env, timeout=300, preexec_fn=_limit_file_size)
    assert p.returncode == 2, (p.returncode, p.stderr)
    err = [ln for ln in p.stderr.strip().splitlines() if not ln.startswith("warning:")]
    assert len(err) == 1 and f"{target}: cannot write: File too large (EFBIG)" in err[0], p.stderr
    assert_untouched(tmp_path, target, old)
