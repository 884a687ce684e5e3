"""The gallery in examples/: each script runs headlessly, writes its image and prints what it claims."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("[0-9]*.py"))
IMAGES = {
    "01_curvature_of_a_mesh.py": "curvature_of_a_mesh.png",
    "02_normality_versions.py": "normality_versions.png",
    "03_noisy_data_repaired.py": "noisy_data_repaired.png",
    "04_one_face_congruence.py": "one_face_congruence.png",
    "05_batch_over_a_folder.py": "batch_over_a_folder.png",
    "06_vertices_and_minimal_surfaces.py": "vertices_and_minimal_surfaces.png",
}


def test_every_example_is_listed_and_its_image_is_in_the_gallery():
    assert [p.name for p in EXAMPLES] == sorted(IMAGES)
    gallery = (ROOT / "docs" / "python-api.md").read_text()
    for script, image in IMAGES.items():
        assert (ROOT / "docs" / "examples" / image).is_file()
        assert f"](examples/{image})" in gallery and f"](../examples/{script})" in gallery


@pytest.mark.slow
@pytest.mark.parametrize("script", EXAMPLES, ids=lambda p: p.name)
def test_example_runs_headlessly(script, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYVISTA_OFF_SCREEN": "true", "CONGVIZ_EXAMPLES_OUT": str(tmp_path),
           "MPLBACKEND": "Agg"}
    env.pop("DISPLAY", None)
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    import matplotlib.image as mpimg

    img = mpimg.imread(tmp_path / IMAGES[script.name])
    assert img.shape[0] >= 300 and img.shape[1] >= 600
    assert len(np.unique(img[..., :3].reshape(-1, 3), axis=0)) > 100  # a picture, not a blank canvas
    check = CHECKS.get(script.name)
    if check:
        check(p.stdout)


def _numbers(pattern, text):
    return [float(x) for x in re.findall(pattern, text)]


def check_versions(out):
    err = dict(zip((1, 2, 3), _numbers(r"H error ([\d.]+) %", out), strict=True))
    assert all(0 < e < 2 for e in err.values())  # ellipsoid 5k faces: below 2 % RMS for every version


def check_noise(out):
    noisy, optimised, repaired = _numbers(r"H RMS error\s+([\d.]+) %", out)
    # the repair is what makes it usable (Fig. 11); the default with fixed vertices (the noise rule's
    # 4-ring Steiner patch and weak pull) already helps a lot, moving the vertices removes a third more
    assert repaired < 5 and repaired < 0.8 * optimised and optimised < 0.05 * noisy


def check_face(out):
    m = re.search(r"1/k = \[([-\d. ]+)\], measured \[([-\d. ]+)\]", out)
    expected, measured = (np.array(g.split(), float) for g in m.groups())
    np.testing.assert_allclose(measured, expected, atol=1e-3)  # Prop. 4.2
    np.testing.assert_allclose(sorted(abs(expected)), [0.4, 1.4], rtol=0.02)  # torus r = 0.4, R + r = 1.4


def check_batch(out):
    assert "'failed': 0" in out and re.search(r"second run: (\d+) up to date", out).group(1) == "7"


def check_vertices_and_minimal(out):
    (max_h,), (k_err,) = _numbers(r"max \|H\| at vertices ([\d.]+)", out), _numbers(r"K error ([\d.]+) %", out)
    assert max_h < 0.05 and k_err < 2  # the catenoid: H = 0, K = −1/cosh⁴ v
    assert "catenoid: H = 0 normal congruence: found" in out
    assert "helicoid: H = 0 normal congruence: not found" in out


CHECKS = {"02_normality_versions.py": check_versions, "03_noisy_data_repaired.py": check_noise,
          "04_one_face_congruence.py": check_face, "05_batch_over_a_folder.py": check_batch,
          "06_vertices_and_minimal_surfaces.py": check_vertices_and_minimal}
