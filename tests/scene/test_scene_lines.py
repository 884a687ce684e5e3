"""One line-tracing entry point: the CLI (`congviz lines`), the app's overlay and
`render --lines` draw the same lines for the same settings, with one default spacing."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest

from congviz.cli import main
from congviz.core import lines as L
from congviz.core.analysis import analyze
from congviz.core.surfaces import irregular_torus_mesh
from congviz.scene.mesh import default_line_spacing, trace_overlay_lines

ROOT = Path(__file__).resolve().parents[2]
TORUS = ROOT / "assets" / "torus.obj"


def _same(a: L.Polylines, b: L.Polylines) -> None:
    assert a.n_lines == b.n_lines and a.n_lines > 0
    np.testing.assert_array_equal(a.offsets, b.offsets)
    np.testing.assert_allclose(a.points, b.points, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(a.kind, b.kind)
    np.testing.assert_array_equal(a.stop_end, b.stop_end)


@pytest.mark.parametrize("kind", ["principal", "asymptotic"])
def test_cli_and_app_trace_the_same_lines(tmp_path, capsys, kind):
    out = tmp_path / "lines.npz"
    assert main(["lines", str(TORUS), "--kind", kind, "--out", str(out), "--quiet"]) == 0
    capsys.readouterr()
    cli = L.Polylines.from_npz(out)
    app = trace_overlay_lines(analyze(str(TORUS)), kind)  # the app's and `render --lines`' call
    _same(cli, app)
    assert cli.info["spacing"] == pytest.approx(app.info["spacing"])


def test_one_default_spacing_and_the_core_call_agrees():
    a = analyze(irregular_torus_mesh(2000, seed=3))
    m = a.mesh
    assert default_line_spacing(m) == L.default_spacing(m) == pytest.approx(m.bounding_box_diagonal / 30)
    for kind in ("principal", "asymptotic"):
        core = L.trace_kind(m, a.curvatures, kind, normals=a.normals)  # raw curvatures: round-off flushed inside
        _same(core, trace_overlay_lines(a, kind))
        assert core.info["spacing"] == pytest.approx(L.default_spacing(m))


def test_cancel_stops_between_batches():
    a = analyze(irregular_torus_mesh(2000, seed=3))
    ev = threading.Event()
    ev.set()
    assert trace_overlay_lines(a, "principal", cancel=ev).n_lines == 0
    full = L.trace_kind(a.mesh, a.curvatures, "principal-max", spacing=0.1)
    calls = []

    def after_two_batches():
        calls.append(1)
        return len(calls) > 2

    part = L.trace_kind(a.mesh, a.curvatures, "principal-max", spacing=0.1, cancel=after_two_batches)
    assert 0 < part.n_lines < full.n_lines and part.info.get("cancelled") is True
    # what was traced before the cancel is the start of the full result
    np.testing.assert_array_equal(part.points, full.points[: part.n_points])


def test_torsal_kind_through_the_entry_point_honours_cancel():
    a = analyze(irregular_torus_mesh(2000, seed=3))
    full = L.trace_kind(a.mesh, a.curvatures, "torsal", normals=a.normals)
    assert isinstance(full, L.TorsalLines) and full.on_a.n_lines > 0
    assert full.on_a.info["spacing"] == pytest.approx(L.default_spacing(a.mesh))
    ev = threading.Event()
    ev.set()
    assert L.trace_kind(a.mesh, a.curvatures, "torsal", normals=a.normals, cancel=ev).on_a.n_lines == 0
    with pytest.raises(ValueError, match="normals"):
        L.trace_kind(a.mesh, a.curvatures, "torsal")
    with pytest.raises(ValueError, match="unknown line kind"):
        L.trace_kind(a.mesh, a.curvatures, "geodesic")
