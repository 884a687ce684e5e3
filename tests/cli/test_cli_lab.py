"""``congviz lab --state FILE.json --out FILE.png``: off-screen, reproducible, clear errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from congviz.cli import main

pytest.importorskip("pyvista")


def test_lab_renders_a_state(tmp_path, capsys):
    import matplotlib.image as mpimg

    st = tmp_path / "s.json"
    st.write_text(json.dumps({"preset": "v2-normal", "lambda": 0.4, "visible": ["planes_P", "trihedron", "vectors"]}))
    out1, out2 = tmp_path / "a.png", tmp_path / "b.png"
    assert main(["lab", "--state", str(st), "--out", str(out1), "--size", "320x240"]) == 0
    assert main(["lab", "--state", str(st), "--out", str(out2), "--size", "320x240"]) == 0
    im1, im2 = mpimg.imread(out1), mpimg.imread(out2)
    assert im1.shape[:2] == (240, 320) and np.array_equal(im1, im2)
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["--state", "{missing}"], "no such file"),
    (["--preset", "generic", "--size", "big"], "--size must be WxH"),
    (["--preset", "generic", "--out", "x.jpg"], "unknown output format"),
])
def test_lab_errors(tmp_path, capsys, args, message):
    args = [a.replace("{missing}", str(tmp_path / "none.json")) for a in args]
    assert main(["lab", *args, "--out", str(tmp_path / "o.png")] if "--out" not in args else ["lab", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1
