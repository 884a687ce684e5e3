"""``congviz.plot``: the app's scene code, off screen, in a notebook (static backend) and into subplots."""

from pathlib import Path

import numpy as np
import pytest
import pyvista as pv

import congviz
from congviz.scene import plot as P
from congviz.scene.render import render_analysis

ROOT = Path(__file__).resolve().parents[2]
TORUS = ROOT / "assets" / "torus.obj"


@pytest.fixture(scope="module")
def result():
    return congviz.analyze(TORUS)


def test_plot_off_screen_is_the_same_picture_as_congviz_render(result, tmp_path):
    img = congviz.plot(result, show="K", lines="principal", size=(480, 360), off_screen=True,
                       screenshot=tmp_path / "k.png")
    ref = render_analysis(result, show="K", lines="principal", size=(480, 360))
    assert img.shape == (360, 480, 3)
    np.testing.assert_array_equal(img, ref)
    assert [p.name for p in tmp_path.iterdir()] == ["k.png"]
    import matplotlib.image as mpimg

    assert mpimg.imread(tmp_path / "k.png").shape[:2] == (360, 480)


def test_notebook_static_backend_returns_the_image(result):
    shown = congviz.plot(result, show="H", size=(400, 300), notebook=True, jupyter_backend="static")
    from PIL import Image

    assert isinstance(shown, Image.Image) and shown.size == (400, 300)
    ref = render_analysis(result, show="H", size=(400, 300))
    np.testing.assert_array_equal(np.asarray(shown)[..., :3], ref)


def test_notebook_backend_is_trame_only_when_installed(monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name.startswith("trame") else real(name))
    assert P.notebook_backend() == "static"
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object() if name.startswith("trame")
                        else real(name))
    assert P.notebook_backend() == "trame"
    assert P.notebook_backend("static") == "static"
    assert not P.in_notebook()  # pytest is no kernel


def test_plot_accepts_paths_npz_and_meshes(result, tmp_path):
    result.save(tmp_path / "t.npz")
    a = congviz.plot(tmp_path / "t.npz", size=(200, 150), off_screen=True)
    b = congviz.plot(str(TORUS), size=(200, 150), off_screen=True)
    np.testing.assert_array_equal(a, b)
    c = congviz.plot(str(TORUS), normality=1, size=(200, 150), off_screen=True, show="residual")
    assert c.shape == (150, 200, 3)
    with pytest.raises(TypeError, match="normality"):
        congviz.plot(result, normality=1)
    with pytest.raises(congviz.MeshError):
        congviz.plot(tmp_path / "missing.obj")


def test_plot_into_subplots_and_return_plotter(result):
    pl = pv.Plotter(shape=(1, 2), off_screen=True, window_size=[600, 300])
    for col, q in enumerate(("H", "beta")):
        pl.subplot(0, col)
        assert congviz.plot(result, show=q, plotter=pl, colorbar=False) is pl
    img = pl.screenshot(None, return_img=True)
    pl.close()
    left, right = img[:, :300].reshape(-1, 3), img[:, 300:].reshape(-1, 3)
    # H uses coolwarm, beta viridis: different colours on the two halves
    assert len(np.unique(left, axis=0)) > 50 and len(np.unique(right, axis=0)) > 50
    assert not np.array_equal(left, right)
    pl2 = congviz.plot(result, show="k1", return_plotter=True, off_screen=True)
    assert isinstance(pl2, pv.Plotter) and "surface" in pl2.renderer.actors
    pl2.close()


@pytest.mark.slow
def test_notebook_default_is_an_interactive_trame_widget(tmp_path):
    """With ``congviz[jupyter]`` (the test extra installs it) a notebook gets PyVista's trame widget.

    In a subprocess without an X display, as a notebook kernel runs: the widget keeps its render
    window open for interaction, which must not outlive the test's Xvfb."""
    import os
    import subprocess
    import sys

    code = (
        "import ipywidgets, congviz\n"
        "from congviz.scene import plot as P\n"
        "assert P.trame_available() and P.notebook_backend() == 'trame'\n"
        f"w = congviz.plot(congviz.analyze({str(TORUS)!r}), show='H', size=(400, 300), notebook=True)\n"
        "assert isinstance(w, ipywidgets.DOMWidget), type(w)\n"
        "print(type(w).__module__)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    p = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env={**env, "PYTHONPATH": str(ROOT)},
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.strip().startswith("trame")
