"""``scripts/figures.py``: the Fig. 11 analogue is reproduced (a subprocess: the script sets
pyvista and matplotlib to off-screen modes for its whole process)."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_fig11_denoise_reaches_a_normal_congruence(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "figures.py"), "--out", str(tmp_path),
                           "--only", "fig11", "--size", "320x240"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    log = proc.stdout + proc.stderr
    c = {m.group(1): float(m.group(2)) for m in re.finditer(r"\((\w+) weights\).*?c = ([0-9.e+-]+)", log)}
    assert set(c) == {"paper", "denoise"}
    assert c["denoise"] < 1e-4  # the repaired mesh carries a normal congruence
    import matplotlib.image as mpimg

    img = mpimg.imread(tmp_path / "fig11.png")
    assert img.shape[0] > 300 and img.shape[1] > 300
    assert len(np.unique((img[..., :3] * 255).astype(np.uint8).reshape(-1, 3), axis=0)) > 100
    for tag in "abcd":
        assert (tmp_path / f"fig11{tag}.png").is_file()
