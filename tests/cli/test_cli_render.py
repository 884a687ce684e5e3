"""``congviz render``: off-screen PNGs of every quantity; bad input gives one line and exit status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pv = pytest.importorskip("pyvista")
pv.OFF_SCREEN = True

from congviz.cli import main  # noqa: E402
from congviz.cli.render import SHOW, parse_camera, parse_size  # noqa: E402
from congviz.core.surfaces import torus_mesh  # noqa: E402

W, H = 320, 240


@pytest.fixture(scope="module")
def torus_obj(tmp_path_factory) -> Path:
    m = torus_mesh(40, 20, R=1.0, r=0.4)
    p = tmp_path_factory.mktemp("render") / "torus.obj"
    with open(p, "w") as fh:
        np.savetxt(fh, m.vertices, fmt="v %.10g %.10g %.10g")
        np.savetxt(fh, m.faces + 1, fmt="f %d %d %d")
    return p


def _read_png(path: Path) -> np.ndarray:
    import matplotlib.image as mpimg

    return mpimg.imread(str(path))


def _n_colours(img: np.ndarray) -> int:
    rgb = (np.asarray(img)[..., :3] * 255).round().astype(np.int64)
    return int(np.unique(rgb.reshape(-1, 3) @ np.array([65536, 256, 1])).size)


@pytest.mark.parametrize("show", SHOW)
def test_render_each_quantity(torus_obj, tmp_path, capsys, show):
    out = tmp_path / f"{show}.png"
    args = ["render", str(torus_obj), "--show", show, "--size", f"{W}x{H}", "--out", str(out)]
    if show == "K":
        args += ["--lines", "principal", "--camera", "xy"]
    if show == "H":
        args += ["--method", "jet", "--range", "-3", "0"]
    assert main(args) == 0
    assert "wrote" in capsys.readouterr().out
    img = _read_png(out)
    assert img.shape[:2] == (H, W)
    assert _n_colours(img) > 200, "the image looks blank"
    # not just background: a good part of the frame is neither white nor black
    rgb = img[..., :3]
    drawn = ~(np.all(rgb > 0.97, axis=-1) | np.all(rgb < 0.03, axis=-1))
    assert drawn.mean() > 0.1


def test_render_camera_position_and_normality(torus_obj, tmp_path):
    out = tmp_path / "cam.png"
    assert main(["render", str(torus_obj), "--show", "beta", "--normality", "1", "--size", "200x150",
                 "--camera", "4,0,3;0,0,0;0,0,1", "--out", str(out)]) == 0
    assert _read_png(out).shape[:2] == (150, 200)


def test_render_npz_result(torus_obj, tmp_path):
    npz = tmp_path / "r.npz"
    assert main(["analyze", str(torus_obj), "--out", str(npz)]) == 0
    out = tmp_path / "npz.png"
    assert main(["render", str(npz), "--show", "k1", "--size", "200x150", "--out", str(out)]) == 0
    assert _n_colours(_read_png(out)) > 100


@pytest.mark.parametrize("case", ["missing", "garbage", "size", "camera", "range", "suffix", "folder"])
def test_bad_input_exit_2_one_line(torus_obj, tmp_path, capsys, case):
    bad = tmp_path / "bad.obj"
    bad.write_text("this is not a mesh\nv 1 2\n")
    out = str(tmp_path / "x.png")
    args = {
        "missing": ["render", str(tmp_path / "nope.obj"), "--out", out],
        "garbage": ["render", str(bad), "--out", out],
        "size": ["render", str(torus_obj), "--size", "big", "--out", out],
        "camera": ["render", str(torus_obj), "--camera", "1,2;3", "--out", out],
        "range": ["render", str(torus_obj), "--range", "1", "0", "--out", out],
        "suffix": ["render", str(torus_obj), "--out", str(tmp_path / "x.jpg")],
        "folder": ["render", str(torus_obj), "--out", str(tmp_path / "no" / "x.png")],
    }[case]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("congviz: error:"), err
    assert not Path(out).exists()


def test_parsers():
    assert parse_size("640x480") == (640, 480)
    assert parse_camera("iso") == "iso" and parse_camera("XZ") == "xz"
    assert parse_camera("1,2,3;0,0,0;0,0,1") == [(1.0, 2.0, 3.0), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0)]


@pytest.mark.slow
def test_render_session_rerenders_a_saved_session(tmp_path):
    import json

    from congviz.scene.session import FORMAT, VERSION, file_sha256

    mesh = Path(__file__).resolve().parents[2] / "assets" / "torus.obj"
    session = tmp_path / "s.json"
    data = {"format": FORMAT, "version": VERSION, "quantity": "K",
            "mesh": {"path": str(mesh), "sha256": file_sha256(mesh)}}
    session.write_text(json.dumps(data))
    out = tmp_path / "s.png"
    r = subprocess.run([sys.executable, "-m", "congviz", "render", "--session", str(session), "--size", "320x240",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from PIL import Image

    img = Image.open(out)
    assert img.size == (320, 240) and len(np.unique(np.asarray(img.convert("RGB")).reshape(-1, 3), axis=0)) > 50
    assert "warning" not in r.stderr
    # a changed mesh is rendered with a warning
    data["mesh"]["sha256"] = "0" * 64
    session.write_text(json.dumps(data))
    r = subprocess.run([sys.executable, "-m", "congviz", "render", "--session", str(session), "--size", "320x240",
                        "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0 and "sha256" in r.stderr
    # a broken session is one line and exit 2
    session.write_text("{not json")
    r = subprocess.run([sys.executable, "-m", "congviz", "render", "--session", str(session), "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr


BLOCK_QT = """
import importlib.abc, sys
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("PyQt5", "PySide6", "qtpy", "pyvistaqt"):
            raise ImportError("blocked for the test: " + name)
sys.meta_path.insert(0, Block())
from congviz.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
@pytest.mark.parametrize("compare", [False, True], ids=["single", "compare"])
def test_render_session_runs_where_no_qt_binding_is_importable(tmp_path, compare):
    """``congviz render --session`` is headless: the session, inspector and compare code it uses is in
    ``congviz.scene``; PyQt5, PySide6, qtpy and pyvistaqt are blocked here."""
    import json

    from congviz.scene.session import FORMAT, VERSION, file_sha256

    mesh = Path(__file__).resolve().parents[2] / "assets" / "torus.obj"
    data = {"format": FORMAT, "version": VERSION, "quantity": "H",
            "mesh": {"path": str(mesh), "sha256": file_sha256(mesh)},
            "inspector": {"face": 7, "lambda": 0.1, "diagnostics": ["lines", "focal_points", "principal"],
                          "extent": 0.0, "see_through": False},
            "compare": {"enabled": compare, "variants": ["v1", "v2"]}}
    (tmp_path / "s.json").write_text(json.dumps(data))
    r = subprocess.run([sys.executable, "-c", BLOCK_QT, "render", "--session", str(tmp_path / "s.json"),
                        "--size", "480x320", "--out", str(tmp_path / "s.png")], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300, env={**__import__("os").environ,
                                                       "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert r.returncode == 0, r.stderr[-2000:]
    assert "blocked" not in r.stderr
    from PIL import Image

    img = np.asarray(Image.open(tmp_path / "s.png").convert("RGB"))
    assert img.shape[:2] == (320, 480) and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


@pytest.mark.parametrize(("suffix", "flag", "expected"),
                         [(".obj", [], "y"), (".stl", [], "z"), (".obj", ["--up", "x"], "x"), (".npz", [], "y")])
def test_render_up_axis_from_the_file(torus_obj, tmp_path, monkeypatch, suffix, flag, expected):
    """``render`` shows a mesh the way its format is usually drawn: +Y up (OBJ), +Z up (STL); a result
    file as its mesh file; ``--up`` overrides."""
    import trimesh

    import congviz.scene.render as render_mod

    seen = {}
    real = render_mod.render_analysis

    def spy(*args, **kwargs):
        seen["up"] = kwargs["up"]
        return real(*args, **kwargs)

    monkeypatch.setattr(render_mod, "render_analysis", spy)
    mesh = torus_obj
    if suffix == ".stl":
        mesh = tmp_path / "torus.stl"
        trimesh.load(torus_obj, process=False).export(mesh)
    elif suffix == ".npz":
        mesh = tmp_path / "torus.npz"
        assert main(["analyze", str(torus_obj), "--out", str(mesh), "--quiet"]) == 0
    out = tmp_path / "up.png"
    assert main(["render", str(mesh), "--size", f"{W}x{H}", "--out", str(out), "--quiet", *flag]) == 0
    assert seen["up"] == expected and out.is_file()
