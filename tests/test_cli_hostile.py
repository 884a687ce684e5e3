"""Hostile files and arguments at the command line: one line, exit 2, never a traceback or a hang."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from congviz.cli import main


def run(capsys, *args) -> tuple[int, str]:
    try:
        code = main([str(a) for a in args])
    except SystemExit as exc:  # argparse's usage errors: exit 2 after its usage lines
        code = exc.code
    err = capsys.readouterr().err.strip()
    return code, err


def one_line(code, err, fragment):
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert fragment in err, err


# ---------------------------------------------------------------------- lab states and arguments
@pytest.fixture()
def fifo(tmp_path):
    p = tmp_path / "state.json"
    os.mkfifo(p)
    return p


def test_lab_state_on_a_fifo_does_not_hang(capsys, fifo, tmp_path):
    one_line(*run(capsys, "lab", "--state", fifo, "--out", tmp_path / "o.png"), "not a regular file")


def test_lab_state_on_dev_zero(capsys, tmp_path):
    one_line(*run(capsys, "lab", "--state", "/dev/zero", "--out", tmp_path / "o.png"), "not a regular file")


@pytest.mark.parametrize("text, fragment", [
    ('{"preset": "random", "seed": Infinity}', "Infinity is not a number here"),
    ('{"preset": "random", "seed": ' + "7" * 5000 + "}", "seed must be an integer from 0"),
    ('{"a": ' + "[" * 100000 + "]" * 100000 + "}", "JSON nested"),
    ('{"preset": "random", "seed": -1}', "seed must be an integer from 0"),
    ('{"preset": "generic", "camera": {"position": [NaN, 0, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 1]}}',
     "NaN is not a number here"),
    ('{"preset": "generic", "camera": {"position": [1e308, 0, 0], "focal_point": [0, 0, 0], "view_up": [0, 0, 1]}}',
     "camera coordinates must be finite and within"),
    ('{"preset": "generic", "lambda": 1e300}', "lambda must be a finite number within"),
])
def test_bad_lab_states(capsys, tmp_path, text, fragment):
    p = tmp_path / "state.json"
    p.write_text(text)
    one_line(*run(capsys, "lab", "--state", p, "--out", tmp_path / "o.png"), fragment)
    assert not (tmp_path / "o.png").exists()


@pytest.mark.parametrize("args, fragment", [
    (["--preset", "random", "--seed", "-1"], "--seed: seed must be an integer from 0"),
    (["--lambda", "nan"], "not a finite number: 'nan'"),
    (["--lambda", "inf"], "not a finite number: 'inf'"),
    (["--size", "8192x8192"], "more than a screen or a print needs"),
])
def test_bad_lab_arguments(capsys, tmp_path, args, fragment):
    code, err = run(capsys, "lab", *args, "--out", tmp_path / "o.png")
    assert code == 2 and fragment in err and "Traceback" not in err, err
    assert not (tmp_path / "o.png").exists()


def test_a_lab_state_with_a_byte_order_mark_is_read(capsys, tmp_path):
    p = tmp_path / "state.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps({"preset": "generic"}).encode())
    from congviz.core.lab import load_state

    assert load_state(p).preset == "generic"


# ---------------------------------------------------------------------- sessions
def _session(tmp_path, **fields):
    mesh = tmp_path / "ico.obj"
    m = trimesh.creation.icosphere(1)
    mesh.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in m.vertices.tolist())
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces.tolist()))
    d = {"format": "congviz-session", "version": 1, "mesh": {"path": str(mesh)}, **fields}
    p = tmp_path / "s.json"
    p.write_text(json.dumps(d))
    return p


def test_a_session_asking_for_a_huge_viewport(capsys, tmp_path):
    p = _session(tmp_path, viewport_size=[16384, 16384])
    one_line(*run(capsys, "render", "--session", p, "--out", tmp_path / "o.png"), "viewport_size")


def test_compare_views_that_tile_into_a_huge_image(capsys, tmp_path):
    p = _session(tmp_path, viewport_size=[4096, 4096],
                 compare={"enabled": True, "variants": ["v1", "v2", "jet", "normal-cycles"]})
    one_line(*run(capsys, "render", "--session", p, "--out", tmp_path / "o.png"), "need a 8192x8192 image, refused")


def test_a_session_with_a_byte_order_mark_is_read(tmp_path):
    p = _session(tmp_path)
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    from congviz.scene.session import read_session

    assert read_session(p)["mesh"]["path"].endswith("ico.obj")


# ---------------------------------------------------------------------- meshes and results
def test_huge_coordinates_text_report(capsys, tmp_path):
    m = trimesh.creation.icosphere(2)
    p = tmp_path / "huge.obj"
    p.write_text("".join(f"v {x * 1e90!r} {y * 1e90!r} {z * 1e90!r}\n" for x, y, z in m.vertices.tolist())
                 + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces.tolist()))
    code = main(["analyze", str(p)])
    cap = capsys.readouterr()
    assert code == 0 and "Traceback" not in cap.err
    h_mean = float(cap.out.split("H: ")[1].split("mean ")[1].split()[0])
    assert h_mean == pytest.approx(-1e-90, rel=0.01)


def test_render_of_a_truncated_result_file(capsys, tmp_path):
    m = trimesh.creation.icosphere(1)
    from congviz import analyze
    from congviz.core.mesh import TriMesh

    good = analyze(TriMesh(m.vertices, m.faces), max_iterations=1).to_npz_bytes()
    p = tmp_path / "cut.npz"
    p.write_bytes(good[: len(good) // 2])
    one_line(*run(capsys, "render", p, "--out", tmp_path / "o.png"), "truncated or damaged result file")


def test_no_numpy_warnings_reach_stderr_in_a_real_process(tmp_path):
    """A degenerate-ish but valid mesh: stderr carries congviz's own lines only."""
    p = tmp_path / "sliver.obj"
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1e-9, 1e-9, 1.0]], float)
    F = [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2], [1, 4, 3]]
    p.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in V.tolist())
                 + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in F))
    r = subprocess.run([sys.executable, "-m", "congviz", "analyze", str(p), "--quiet"], capture_output=True,
                       text=True, timeout=120)
    for line in r.stderr.splitlines():
        assert line.startswith(("warning:", "congviz:")), r.stderr


def test_numpy_runtime_warnings_do_not_reach_the_user(capsys, tmp_path, monkeypatch):
    import warnings

    import congviz.cli.analyze as cli_analyze

    real = cli_analyze.run_analysis

    def noisy(args):
        np.log(np.zeros(3))  # "divide by zero encountered in log", as a degenerate face gives
        return real(args)

    monkeypatch.setattr(cli_analyze, "run_analysis", noisy)
    m = trimesh.creation.icosphere(1)
    p = tmp_path / "ico.obj"
    p.write_text("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in m.vertices.tolist())
                 + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces.tolist()))
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        assert main(["analyze", str(p), "--quiet"]) == 0
    assert not [w for w in seen if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize("kind, fragment", [
    ("fifo", "is a named pipe, not a mesh file"),
    ("dir", "is a directory, not a mesh file"),
    ("device", "is a device, not a mesh file"),
    ("loop", "a loop of symbolic links"),
])
def test_a_session_mesh_that_is_not_a_file(capsys, tmp_path, kind, fragment):
    p = _session(tmp_path)
    target = tmp_path / "special.obj"
    if kind == "fifo":
        os.mkfifo(target)
    elif kind == "dir":
        target.mkdir()
    elif kind == "device":
        target = "/dev/null"
    else:
        os.symlink(tmp_path / "other.obj", target)
        os.symlink(target, tmp_path / "other.obj")
    d = json.loads(p.read_text())
    d["mesh"] = {"path": str(target)}
    p.write_text(json.dumps(d))
    one_line(*run(capsys, "render", "--session", p, "--out", tmp_path / "o.png"), fragment)


def test_an_inspected_face_out_of_range_names_the_session(capsys, tmp_path):
    p = _session(tmp_path, inspector={"face": 10_000})
    code, err = run(capsys, "render", "--session", p, "--out", tmp_path / "o.png")
    one_line(code, err, "inspector.face")
    assert str(p) in err


def _ico(path, factor):
    m = trimesh.creation.icosphere(1)
    path.write_text("".join(f"v {x * factor!r} {y * factor!r} {z * factor!r}\n" for x, y, z in m.vertices.tolist())
                    + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in m.faces.tolist()))
    return path


@pytest.mark.parametrize("factor", [1e-30, 1e100])
def test_render_refuses_a_mesh_the_renderer_cannot_draw(capsys, tmp_path, factor):
    """The renderer works in single precision: a mesh beyond its range would be an empty picture."""
    p = _ico(tmp_path / "ico.obj", factor)
    one_line(*run(capsys, "render", p, "--out", tmp_path / "o.png", "--size", "64x48"), "cannot draw a mesh")
    assert not (tmp_path / "o.png").exists()


def test_render_draws_a_mesh_at_1e30(capsys, tmp_path):
    import matplotlib.image as mpimg

    p = _ico(tmp_path / "ico.obj", 1e30)
    assert main(["render", str(p), "--out", str(tmp_path / "o.png"), "--size", "160x120", "--no-colorbar",
                 "--no-axes"]) == 0
    img = mpimg.imread(tmp_path / "o.png")[..., :3]
    assert (img.sum(axis=2) < 2.9).mean() > 0.1  # the sphere covers a good part of the picture


def test_render_keeps_vtk_log_lines_off_stderr(tmp_path):
    """Without a usable X display VTK logs "bad X server connection" (in colour codes) before it
    falls back to off-screen rendering; stderr carries congviz's lines only."""
    p = _ico(tmp_path / "ico.obj", 1.0)
    env = {**os.environ, "DISPLAY": ":97"}
    r = subprocess.run([sys.executable, "-m", "congviz", "render", str(p), "--out", str(tmp_path / "o.png"),
                        "--size", "64x48", "--quiet"], capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    assert all(line.startswith(("warning:", "congviz:")) for line in r.stderr.splitlines()), r.stderr


def test_plot_with_nothing_or_a_reversed_range_is_one_clear_error():
    import congviz

    with pytest.raises(TypeError, match="expected an Analysis, a mesh"):
        congviz.plot(None)
    with pytest.raises(ValueError, match="low < high"):
        congviz.plot(trimesh.creation.icosphere(1), clim=(1, 0), off_screen=True)
