"""The README's Python API example runs as written (paths made absolute, the noisy mesh made here)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]




def test_the_python_api_example_runs(tmp_path, monkeypatch):
    from congviz.cli import main

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index("## Python API"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert "noisy.obj" in code and "assets/ellipsoid.obj" in code
    assert main(["noise", str(ROOT / "assets" / "cylinder.obj"), "--vertex", "0.1", "--normal", "0.1", "--seed", "11",
                 "--out", str(tmp_path / "noisy.obj")]) == 0
    monkeypatch.chdir(tmp_path)
    code = code.replace('"assets/', f'"{ROOT.as_posix()}/assets/')
    ns: dict = {}
    exec(compile(code, "README.md (Python API)", "exec"), ns)
    result, repaired = ns["result"], ns["repaired"]
    from congviz.core.curvature import face_curvatures

    assert (tmp_path / "ellipsoid.npz").exists()
    # face_geometry is Eq. 13 on the face itself (result.H: the default Steiner patch, "edges")
    assert ns["fg"].to_dict()["H"] == face_curvatures(result.mesh, result.normals, 2).H[10]
    assert ns["lines"].points.shape[1] == 3 and repaired.displacement_stats()["max"] > 0
