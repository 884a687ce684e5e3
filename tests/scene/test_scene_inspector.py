"""The inspector's trihedron row and note on approximately normal faces: the default
proximity μ leaves Eq. 6* a little off, the message says so and does not contradict the numbers."""

from __future__ import annotations

import re

import pytest

from congviz.core.analysis import AnalysisSettings, analyze
from congviz.core.focal import NORMAL_TOL, TRIHEDRON_TOL
from congviz.core.surfaces import icosphere_mesh
from congviz.scene.inspector import face_report, report_rows

pytestmark = pytest.mark.slow  # the module's reports analyse a sphere with and without exact normality


@pytest.fixture(scope="module")
def sphere_reports():
    m = icosphere_mesh(3, radius=2.0)
    out = {}
    for exact in (False, True):
        # angle-weighted initial normals: under the default μ they leave umbilic faces short of Eq. 6*
        # (the jet fit's, symmetric on the icosphere, make those faces exactly normal)
        an = analyze(m, AnalysisSettings(exact_normality=exact, normals="angle"))
        out[exact] = [face_report(an, f) for f in range(0, m.n_faces, 5)]
    return out


def _note(rep):
    hits = [n for n in rep.fg.notes if "Eq. 6*" in n and "approximately" in n]
    assert len(hits) <= 1
    return hits[0] if hits else None


def test_umbilic_face_with_orthogonal_trihedron_is_called_approximate(sphere_reports):
    reps = [r for r in sphere_reports[False] if r.fg.umbilic and not r.fg.trihedron_exists]
    assert reps, "the default μ leaves some sphere faces short of Eq. 6*"
    for r in reps:
        fg = r.fg
        assert fg.eq6_relative > NORMAL_TOL
        row = dict(report_rows(r))["principal trihedron"]
        note = _note(r)
        assert not any(n.startswith("no principal trihedron: Eq. 6* fails") for n in fg.notes)
        assert note is not None and "μ = 100" in note and "--exact-normality" in note
        # the note's residual is the face's own
        rel = float(re.search(r"relative residual ([0-9.e+-]+)", note).group(1))
        assert rel == pytest.approx(fg.eq6_relative, rel=1e-2)
        if fg.trihedron_orthogonality <= TRIHEDRON_TOL:
            # orthogonal planes: the row and the note say "approximate", never "no"
            assert row.startswith("approximate only") and "orthogonal" in note and "umbilic" in note
        else:
            assert row.startswith("no (") and "not orthogonal" in note


def test_exact_normality_note_does_not_advertise_itself(sphere_reports):
    exact = sphere_reports[True]
    assert sum(r.fg.trihedron_exists for r in exact) > sum(r.fg.trihedron_exists for r in sphere_reports[False])
    for r in exact:
        note = _note(r)
        if r.fg.trihedron_exists:
            assert note is None and dict(report_rows(r))["principal trihedron"].startswith("exists")
        elif note is not None:
            assert "exact normality (μ = 0.0001)" in note and "--exact-normality" not in note
