"""The torsal ``.vtp`` export is one file (lines on A and B plus their strips), written in one
atomic step: replaced whole or not at all."""

from __future__ import annotations

import numpy as np
import pytest
from faults import assert_untouched


@pytest.fixture(scope="module")
def torsal():
    from congviz.core import lines as L
    from congviz.core.normals import vertex_normals
    from congviz.core.surfaces import torus_mesh

    mesh = torus_mesh(60, 24)
    e = vertex_normals(mesh, "area") + 0.05 * np.sin(3 * mesh.vertices[:, [1, 2, 0]])
    return L.trace_torsal(mesh, e, spacing=0.15)


def test_one_file_holds_lines_and_strips(torsal, tmp_path):
    import pyvista as pv

    from congviz.scene.lines import TORSAL_PARTS, save_torsal_vtp

    out = tmp_path / "t.vtp"
    assert save_torsal_vtp(torsal, out) == [out]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.vtp"]  # no second (strips) file
    back = pv.read(out)
    n_lines = torsal.on_a.n_lines + torsal.on_b.n_lines
    assert torsal.on_a.n_lines > 0 and len(torsal.strip_faces) > 0
    assert back.n_lines == n_lines and back.n_cells - back.n_lines == len(torsal.strip_faces)
    part = np.asarray(back.cell_data["part"])
    assert (part[:n_lines] == TORSAL_PARTS["line"]).all() and (part[n_lines:] == TORSAL_PARTS["strip"]).all()
    assert np.array_equal(np.asarray(back.cell_data["line_id"])[n_lines:], torsal.strip_line)
    assert set(np.asarray(back.cell_data["kind"])[n_lines:]) == {"strip"}
    strips = back.extract_cells(np.flatnonzero(part == TORSAL_PARTS["strip"]))
    assert np.allclose(np.sort(strips.points, axis=0), np.sort(np.asarray(torsal.strip_vertices), axis=0))


@pytest.mark.parametrize("kind", ["ENOSPC", "EACCES", "EXDEV"])
@pytest.mark.parametrize("existing", [True, False])
def test_failed_export_leaves_the_old_file(torsal, tmp_path, write_fault, kind, existing):
    from congviz.core.atomic import OutputError
    from congviz.scene.lines import save_torsal_vtp

    out = tmp_path / "t.vtp"
    old = None
    if existing:
        save_torsal_vtp(torsal, out)
        old = out.read_bytes()
    name = write_fault.inject(kind)
    with pytest.raises(OutputError, match=f"t.vtp: cannot write: .*{name}"):
        save_torsal_vtp(torsal, out)
    assert_untouched(tmp_path, out, old)
    assert sorted(p.name for p in tmp_path.iterdir()) == (["t.vtp"] if existing else [])
