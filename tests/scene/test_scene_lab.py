"""The lab's scene objects: the ruled surfaces of the trihedron edges stay readable
(clipped, a few rulings, one colour per family) and the 3D labels get a font with Greek."""

from __future__ import annotations

import numpy as np
import pytest
import pyvista as pv

from congviz.core import focal as fc
from congviz.core.lab import PRESET_NAMES, LabState
from congviz.scene import lab as sl


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_ruled_surfaces_clipped_and_sparse(preset):
    st = LabState.from_preset(preset, visible=("trihedron_surface",))
    objs = sl.lab_objects(st)
    L = sl.face_size(st)
    bary = np.asarray(st.a).mean(axis=0)
    colors = set()
    for k in (1, 2, 3):
        if f"trihedron_surface_{k}" not in objs:
            continue
        strip, style = objs[f"trihedron_surface_{k}"]
        rul, rstyle = objs[f"trihedron_rulings_{k}"]
        colors.add(style["color"])
        pts = np.asarray(rul.points).reshape(-1, 2, 3)  # the drawn rulings, end points in pairs
        mid = pts.mean(axis=1)
        assert np.all(np.linalg.norm(mid - bary, axis=1) <= sl.RULED_RADIUS * L * (1 + 1e-12))
        assert np.allclose(np.linalg.norm(pts[:, 1] - pts[:, 0], axis=1), 2 * sl.RULED_HALF * L)
        assert strip.n_cells <= 2 * (sl.RULED_SAMPLES - 1)  # a quad per pair of rulings, two if cut
        sp = np.asarray(strip.points)
        assert np.all(np.linalg.norm(sp - bary, axis=1) <= (sl.RULED_RADIUS + sl.RULED_HALF) * L * (1 + 1e-12))
        assert rul.n_lines <= sl.RULED_SAMPLES // sl.RULING_EVERY + 1
        assert 0 < style["opacity"] < 0.5
    assert len(colors) >= 2  # one colour per edge family


def _quad_folds(strip) -> np.ndarray:
    """Per quad of a strip: True where its two triangles face opposite ways (a self-overlapping
    "bow tie", drawn as a dark seam on a translucent surface)."""
    p = np.asarray(strip.points)
    q = np.asarray(strip.faces).reshape(-1, 5)[:, 1:]
    n1 = np.cross(p[q[:, 1]] - p[q[:, 0]], p[q[:, 2]] - p[q[:, 0]])
    n2 = np.cross(p[q[:, 2]] - p[q[:, 0]], p[q[:, 3]] - p[q[:, 0]])
    return np.einsum("ij,ij->i", n1, n2) < 0


@pytest.mark.parametrize("preset", ["generic", "v2-normal"])
def test_ruled_strips_do_not_fold_where_the_family_fans_out(preset):
    """Near the focal points consecutive rulings cross near their apexes: one quad per pair of
    rulings folds over itself there (the dense hatching of the translucent strips); cut at the apex,
    no quad does. The rulings are spaced evenly by the displacement of their end points."""
    st = LabState.from_preset(preset, visible=("trihedron_surface",))
    a, e = np.asarray(st.a), np.asarray(st.e)
    L = sl.face_size(st)
    S = float(sl.fc.face_parametrization(a, e).lam_scale)
    lams = S * np.tan(np.linspace(-sl.RULED_ANGLE, sl.RULED_ANGLE, 801))
    folded_whole = 0
    for k, g in enumerate(sl.trihedron_surfaces(a, e, lams, sl.RULED_HALF * L)):
        rul, joined = sl.resample_rulings(g, a.mean(axis=0), sl.RULED_RADIUS * L, sl.RULED_SAMPLES, L)
        i = np.flatnonzero(joined)  # one quad per pair, uncut
        whole = pv.PolyData(rul.reshape(-1, 3), faces=np.c_[np.full(len(i), 4), 2 * i, 2 * i + 1, 2 * i + 3,
                                                                2 * i + 2].ravel())
        folded_whole += int(_quad_folds(whole).sum())
        strip = sl.lab_objects(st)[f"trihedron_surface_{k + 1}"][0]
        assert not np.any(_quad_folds(strip))
        step = np.max(np.linalg.norm(rul[i + 1] - rul[i], axis=2), axis=1)
        assert step.max() <= 1.8 * np.median(step)
    assert folded_whole > 0  # the fans are there: uncut quads would fold


def test_drawn_rulings_are_edges_of_trihedra():
    """Each drawn ruling of the first family is a normal line N_λ of some P_λ through its apex."""
    from congviz.core import focal as fc

    st = LabState.from_preset("v2-normal", visible=("trihedron_surface",))
    a, e = np.asarray(st.a), np.asarray(st.e)
    lams = float(fc.face_parametrization(a, e).lam_scale) * np.tan(np.linspace(-sl.RULED_ANGLE, sl.RULED_ANGLE, 801))
    n = fc.plane_normal(a, e, lams)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    rul = np.asarray(sl.lab_objects(st)["trihedron_rulings_1"][0].points).reshape(-1, 2, 3)
    for p, q in rul:
        d = (q - p) / np.linalg.norm(q - p)
        assert np.max(np.abs(n @ d)) > 1 - 1e-9  # parallel to the normal of one of the sampled P_λ


def test_labels_read_lambda():
    font = sl.greek_font()
    assert font is not None and font.endswith(".ttf")
    st = LabState.from_preset("generic", visible=("focal_points",))
    texts = [t for _, t in sl.lab_annotations(st)]
    assert texts and all("λ =" in t for t in texts) and not any("lambda" in t for t in texts)
    assert sl.label_text("λ, κ") == "λ, κ"


def test_label_actor_uses_the_font_file():
    import pyvista as pv
    import vtk

    pl = pv.Plotter(off_screen=True, window_size=(300, 200))
    try:
        scene = sl.LabScene(pl)
        scene.update(LabState.from_preset("generic", visible=("focal_points",)))
        prop = scene._labels.GetMapper().GetInputAlgorithm().GetTextProperty()  # the label hierarchy
        assert prop.GetFontFamily() == vtk.VTK_FONT_FILE
        assert prop.GetFontFile() == sl.greek_font()
    finally:
        pl.close()


@pytest.mark.parametrize("preset", PRESET_NAMES)
def test_vectorised_normal_lines_match_one_lambda_at_a_time(preset):
    """The vectorised normal lines N_λ (Prop. 3.2) agree with a plain loop over λ."""
    from congviz.core import focal as fc
    from congviz.scene.focal import normal_line_segments

    st = LabState.from_preset(preset)
    a, e = np.asarray(st.a), np.asarray(st.e)
    p = fc.face_parametrization(a, e)
    lams = float(p.lam_scale) * np.linspace(-1.5, 1.5, 13)
    b, h = a.mean(axis=0), 3 * float(p.size)
    want = []
    for lam in lams:
        nl = fc.normal_line(a, e, fc.plane_normal(a, e, lam))
        if bool(nl.valid):
            foot = np.asarray(nl.foot, dtype=float).reshape(3)
            tip = np.asarray(fc.congruence_point(a, e, nl.u, nl.v, lam), dtype=float).reshape(3)
            if np.linalg.norm(foot - b) <= h and np.linalg.norm(tip - b) <= 2 * h:
                want.append(np.array([foot, tip]))
    got = normal_line_segments(a, e, lams, b, h)
    assert len(got) == len(want) > 0
    for x, y in zip(got, want, strict=True):
        assert np.allclose(x, y, atol=1e-12)


def _in_view(cam, pts, view_angle=30.0, aspect=0.75):
    """Every point inside the view pyramid of ``cam`` (vertical angle ``view_angle``, width/height
    ``aspect``)."""
    pos, fp, up = (np.asarray(cam[k], dtype=float) for k in ("position", "focal_point", "view_up"))
    d = (fp - pos) / np.linalg.norm(fp - pos)
    up = up - (up @ d) * d
    up /= np.linalg.norm(up)
    right = np.cross(d, up)
    rel = np.asarray(pts, dtype=float) - pos
    z = rel @ d
    t = np.tan(np.radians(view_angle / 2))
    return bool(np.all(z > 0) and np.all(np.abs(rel @ up) <= t * z * (1 + 1e-9))
                and np.all(np.abs(rel @ right) <= aspect * t * z * (1 + 1e-9)))


def test_fit_camera_puts_every_point_in_view():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(50, 3)) * [0.5, 3.0, 1.0] + [2.0, -1.0, 4.0]  # spread across the view
    cam = {"position": [10.0, 0.0, 0.0], "focal_point": [0.0, 0.0, 0.0], "view_up": [0.0, 0.0, 1.0]}
    fit = sl.fit_camera(cam, pts)
    assert _in_view(fit, pts)
    d0 = np.subtract(cam["position"], cam["focal_point"])
    d1 = np.subtract(fit["position"], fit["focal_point"])
    assert np.allclose(d1 / np.linalg.norm(d1), d0 / np.linalg.norm(d0))  # the direction is kept
    assert not _in_view(sl.fit_camera(cam, pts, margin=0.5), pts)  # the fit is not loose by far


def test_tour_parabola_step_shows_the_vertex_region_of_r_lambda():
    """Tour step 2: λ where r_λ's vertex T_λ = r(λ) is drawn near P_λ (not the nearly straight piece
    of a far vertex), and a view with T_λ, the face and P_λ's triangle in it."""
    from congviz.core import focal as fc
    from congviz.scene import focal_samplers as fs

    st = LabState.from_preset("generic", visible=("vectors", "planes_P", "regression_parabola"))
    a, e = np.asarray(st.a), np.asarray(st.e)
    L = sl.face_size(st)
    lam = sl.parabola_lambda(a, e)
    lams = np.linspace(-3, 3, 601)
    T, _, ok = fs.regression_curve(a, e, lams)
    dist = np.linalg.norm(T - fc.congruence_point(a, e, 1 / 3, 1 / 3, lams), axis=1) / L
    lam_star = lams[np.argmin(dist)]
    assert lam_star < lam <= 0  # from the closest approach towards the face
    Tl = fs.regression_curve(a, e, [lam])[0][0]
    d = np.linalg.norm(Tl - fc.congruence_point(a, e, 1 / 3, 1 / 3, lam)) / L
    assert 3.0 <= d <= 3.3 and d < st.extent  # just past the spread (λ steps of 0.01), inside the ball
    _, _, segs = fs.regression_parabola(a, e, lam, radius=st.extent * L)
    assert min(np.linalg.norm(np.concatenate(segs) - Tl, axis=1)) < 0.1 * L  # the vertex is drawn
    st.lam = lam
    cam = sl.parabola_camera(st)
    assert _in_view(cam, np.concatenate([a, a + e, fc.plane_vertices(a, e, lam), Tl[None]]))
    assert not _in_view(sl.default_camera(st), Tl[None])  # the default view missed it
    assert sl.parabola_lambda(*[np.asarray(x) for x in (LabState.from_preset("parabolic").a,
                                                        LabState.from_preset("parabolic").e)]) is None


def test_polydata_is_pyvistas_polydata():
    """The lab's datasets are built straight through VTK: the same points and cells as pyvista's
    constructor (lines and polygons, mixed sizes)."""
    from congviz.scene.builders import polydata
    from congviz.scene.builders import polylines as _polylines

    rng = np.random.default_rng(2)
    pts = rng.normal(size=(7, 3))
    cells = np.array([3, 0, 1, 2, 4, 3, 4, 5, 6])
    for kw in ({"lines": cells}, {"faces": cells}):
        mine, theirs = polydata(pts, **kw), pv.PolyData(pts, **kw)
        assert np.array_equal(mine.points, theirs.points)
        assert np.array_equal(mine.lines, theirs.lines) and np.array_equal(mine.faces, theirs.faces)
        assert mine.n_cells == theirs.n_cells == 2
    pl = _polylines([pts[:2], pts[2:2], pts[2:5]])  # the empty piece is dropped
    assert np.array_equal(pl.lines, [2, 0, 1, 3, 2, 3, 4])
    assert np.array_equal(pl.points, np.r_[pts[:2], pts[2:5]])


def test_drag_spheres_carry_their_exact_normals():
    """While dragging, the small spheres (focal points, apex) come with their point normals (no
    normals filter per frame): the unit radial directions. In full detail the scene computes them."""
    st = LabState.from_preset("generic", visible=("normal_lines", "focal_points"))
    coarse = sl.lab_objects(st, coarse=True)
    ds = coarse["apex"][0]
    nrm = np.asarray(ds.point_data["Normals"])
    pts = np.asarray(ds.points)
    c = fc.principal_trihedron(st.a, st.e, st.lam).apex  # the sphere's centre
    radial = (pts - c) / np.linalg.norm(pts - c, axis=1, keepdims=True)
    assert np.allclose(nrm, radial, atol=1e-6)  # (pyvista's template sphere is single precision)
    assert np.allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert coarse["focal_points"][0].point_data["Normals"].shape == (coarse["focal_points"][0].n_points, 3)
    full = sl.lab_objects(st)
    assert "Normals" not in full["apex"][0].point_data
    assert full["apex"][0].n_points > ds.n_points


def _faces(n=12, seed=3):
    """The presets' faces and random ones (unit and non-unit vectors)."""
    out = [(np.asarray(LabState.from_preset(p).a), np.asarray(LabState.from_preset(p).e)) for p in PRESET_NAMES]
    rng = np.random.default_rng(seed)
    for k in range(n):
        a = rng.normal(size=(3, 3))
        e = np.array([0.0, 0.0, 1.0]) + 0.4 * rng.normal(size=(3, 3))
        out.append((a, e if k % 2 else e / np.linalg.norm(e, axis=1, keepdims=True)))
    return out


def _same(x, y) -> bool:
    """Bit-identical arrays (NaN where NaN), field by field for dataclasses."""
    import dataclasses

    if dataclasses.is_dataclass(x):
        return all(_same(getattr(x, f.name), getattr(y, f.name)) for f in dataclasses.fields(x))
    x, y = np.asarray(x), np.asarray(y)
    return x.shape == y.shape and x.dtype == y.dtype and np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


def test_batched_normal_lines_are_the_separate_calls_to_the_bit():
    """plane_normal_lines (one normal_line call over several λ sets) gives each set exactly what
    plane_normal + normal_line give it alone, and the samplers fed with them return exactly what they
    compute themselves: the drag frame's batching changes no number."""
    from congviz.scene import focal_samplers as fs
    from congviz.scene.focal import normal_line_segments, plane_normal_lines

    for a, e in _faces():
        p = fc.face_parametrization(a, e)
        S, L = float(p.lam_scale), float(p.size)
        sets = [fc.apex_line_lams(a, e), S * np.tan(np.linspace(-0.8, 0.8, 241)), fs.normals_conic_lams(a, e, 200),
                S * np.linspace(-1.2, 1.2, 9)]
        got = plane_normal_lines(a, e, sets)
        for lams, (n, nl) in zip(sets, got, strict=True):
            n0 = fc.plane_normal(a, e, lams)
            assert _same(n, n0) and _same(nl, fc.normal_line(a, e, n0))
        assert _same(fc.apex_line(a, e, normal=got[0]), fc.apex_line(a, e))
        assert _same(sl.trihedron_surfaces(a, e, sets[1], L, got[1]), sl.trihedron_surfaces(a, e, sets[1], L))
        c1, c0 = fs.normals_conic(a, e, n_samples=200, normal=got[2]), fs.normals_conic(a, e, n_samples=200)
        assert all(_same(x, y) for x, y in zip(c1[:3], c0[:3], strict=True))
        assert len(c1[3]) == len(c0[3]) and all(_same(x, y) for x, y in zip(c1[3], c0[3], strict=True))
        bary = a.mean(axis=0)
        s1 = normal_line_segments(a, e, sets[3], bary, 3 * L, got[3])
        s0 = normal_line_segments(a, e, sets[3], bary, 3 * L)
        assert len(s1) == len(s0) and all(_same(x, y) for x, y in zip(s1, s0, strict=True))


def test_batched_torsal_directions_split_into_the_separate_calls():
    """The barycenter line's torsal directions batched with the ruled surfaces' N_λ (_split_rows) are,
    row by row and shaped as a one-line call, what torsal_directions gives each alone."""
    for a, e in _faces():
        S = float(fc.face_parametrization(a, e).lam_scale)
        lams = S * np.tan(np.linspace(-0.8, 0.8, 241))
        nl = fc.normal_line(a, e, fc.plane_normal(a, e, lams))
        td = fc.torsal_directions(a, e, np.append(nl.u, 1 / 3), np.append(nl.v, 1 / 3), lam_ref=np.append(lams, 0.0))
        many, one = sl._split_rows(td, len(lams))
        assert _same(many, fc.torsal_directions(a, e, nl.u, nl.v, lam_ref=lams))
        assert _same(one, fc.torsal_directions(a, e, 1 / 3, 1 / 3))


def test_ruled_families_in_one_pass_are_the_per_family_results():
    """resample_rulings_families and _ruled_strips (the three edge families at once) give each family
    exactly the rulings, joins and strip of resample_rulings / _ruled_strip alone."""
    n_strips = 0
    for a, e in _faces():
        p = fc.face_parametrization(a, e)
        S, L = float(p.lam_scale), float(p.size)
        grids = sl.trihedron_surfaces(a, e, S * np.tan(np.linspace(-0.8, 0.8, 241)), sl.RULED_HALF * L)
        bary = a.mean(axis=0)
        fam = sl.resample_rulings_families(grids, bary, sl.RULED_RADIUS * L, 32, L)
        strips = sl._ruled_strips(fam)
        for g, (rul, joined), strip in zip(grids, fam, strips, strict=True):
            rul0, joined0 = sl.resample_rulings(g, bary, sl.RULED_RADIUS * L, 32, L)
            assert _same(rul, rul0) and _same(joined, joined0)
            strip0 = sl._ruled_strip(rul0, joined0)
            assert _same(strip.points, strip0.points) and _same(strip.faces, strip0.faces)
            n_strips += strip.n_cells > 0
    assert n_strips > 10  # most families have a strip


def test_drag_level_of_detail_draws_fewer_rulings_and_as_many_ruling_lines():
    """While dragging the ruled strips have DRAG_RULED_SAMPLES rulings and the Monge cone
    DRAG_MONGE_RULINGS × DRAG_MONGE_RINGS points; the drawn ruling lines are as many as in full detail."""
    st = LabState.from_preset("generic", visible=("trihedron_surface", "monge_cone"))
    full, drag = sl.lab_objects(st), sl.lab_objects(st, coarse=True)
    for k in (1, 2, 3):
        if f"trihedron_surface_{k}" in full:
            assert drag[f"trihedron_surface_{k}"][0].n_cells <= 2 * (sl.DRAG_RULED_SAMPLES - 1)
            assert drag[f"trihedron_surface_{k}"][0].n_cells < full[f"trihedron_surface_{k}"][0].n_cells
            assert abs(drag[f"trihedron_rulings_{k}"][0].n_lines - full[f"trihedron_rulings_{k}"][0].n_lines) <= 1
    assert full["monge_cone"][0].n_points == sl.MONGE_RULINGS * sl.MONGE_RINGS
    assert drag["monge_cone"][0].n_points == sl.DRAG_MONGE_RULINGS * sl.DRAG_MONGE_RINGS


def test_polydata_keeps_its_arrays_alive():
    """polydata shares the points and normals with numpy (no copy): the dataset (and a shallow copy
    of it, as an actor's mesh) keeps them alive after every other reference is gone, and the cells
    are copied (changing the input afterwards changes nothing). Non-contiguous and int32 inputs work."""
    import gc

    from congviz.scene.builders import polydata

    rng = np.random.default_rng(5)
    pts = rng.normal(size=(6, 3))
    nrm = rng.normal(size=(6, 3))
    cells = np.array([3, 0, 1, 2, 3, 3, 4, 5], dtype=np.int32)
    ds = polydata(np.asfortranarray(pts), faces=cells, normals=nrm[:, :][::1] * 1.0)
    mesh = pv.PolyData()
    mesh.ShallowCopy(ds)
    expected_n = np.array(nrm)
    cells[:] = 0
    del ds
    gc.collect()
    _junk = [rng.normal(size=(6, 3)) for _ in range(50)]  # reuse freed memory, if any were freed
    assert np.array_equal(mesh.points, pts)
    assert np.array_equal(mesh.point_data["Normals"], expected_n)
    assert np.array_equal(mesh.faces, [3, 0, 1, 2, 3, 3, 4, 5])
