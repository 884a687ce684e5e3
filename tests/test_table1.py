"""scripts/table1.py --small: the numbers obey the orderings of the paper's Table 1; the text has its layout."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # the module's table runs the Table 1 script on three meshes

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "table1.py"
KEYS = [f"{m}/{mode}/v{v}/{q}" for m in ("sphere", "torus", "disk") for mode in ("fixed", "moving")
        for v in (1, 2, 3) for q in ("c", "n") if not (m == "sphere" and mode == "moving")]


@pytest.fixture(scope="module")
def table():
    proc = subprocess.run([sys.executable, str(SCRIPT), "--json", "--small", "--quiet"], capture_output=True,
                          text=True, timeout=170, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def test_keys_and_fixed_vertex_values(table):
    for k in KEYS:
        assert k in table, k
    for m in ("sphere", "torus", "disk"):
        for v in (1, 2, 3):
            c, n = table[f"{m}/fixed/v{v}/c"], table[f"{m}/fixed/v{v}/n"]
            assert c is not None and c >= 0.0
            assert n is not None and n < 1e-20  # unit length is exact with fixed vertices: the paper's 0


def test_sphere_v2_below_v1(table):
    assert table["sphere/fixed/v2/c"] < table["sphere/fixed/v1/c"]


def test_sphere_v2_far_below_torus(table):
    assert table["sphere/fixed/v2/c"] < 1e-3 * table["torus/fixed/v2/c"]


@pytest.mark.parametrize("mesh", ["torus", "disk"])
@pytest.mark.parametrize("version", [2, 3])
def test_moving_below_fixed(table, mesh, version):
    # Deliberately not skipped when the joint optimiser is missing: the moving columns are part of Table 1.
    moving = table[f"{mesh}/moving/v{version}/c"]
    why = table.get("_unavailable", {}).get(f"{mesh}/moving/v{version}", "")
    assert moving is not None, f"moving-vertex Table 1 entry not available: {why}"
    assert moving < table[f"{mesh}/fixed/v{version}/c"]


def test_text_layout(table):
    """The text form: the paper's layout, each cell ``ours [paper]``, the same numbers as ``--json``."""
    proc = subprocess.run([sys.executable, str(SCRIPT), "--small", "--quiet", "--skip-moving"], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert "Torus, moving vertices" in text and "Disk w/holes, fixed vertices" in text
    rows = {ln[:5].strip(): ln[5:].split() for ln in text.splitlines() if re.match(r"v\. [123] ", ln)}
    assert sorted(rows) == ["v. 1", "v. 2", "v. 3"]
    for v, cells in rows.items():
        assert len(cells) == 20, cells  # 5 column groups x (c, n) x (ours, [paper])
        ours, paper = cells[0::2], cells[1::2]
        assert all(p.startswith("[") and p.endswith("]") for p in paper)
        assert ours[1] == "0" and ours[3] == "0"  # fixed vertices: n below 1e-20 printed as the paper's zero
        assert ours[4] == "-" and ours[5] == "-"  # torus, moving: skipped
        # the sphere's fixed-vertex c, printed to two digits, is the --json value
        assert float(ours[0]) == pytest.approx(table[f"sphere/fixed/v{v[-1]}/c"], rel=0.06)
    assert "not available: torus/moving/v1: skipped (--skip-moving)" in text
