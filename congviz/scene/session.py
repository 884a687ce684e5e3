"""Session files ("figure recipes"): one JSON file that reopens or re-renders a view exactly.

A session holds the mesh (its path, also relative to the session file, and the sha256 of its
content; or the name of a generated sample), all analysis settings, the displayed quantity (per
face or at the vertices), colour maps and ranges, overlays, the inspected face with its λ and
diagnostics, compare mode, the camera and the viewport size. ``congviz view --session FILE``
reopens it (:func:`congviz.app.session.apply_to_window`); :func:`render_session` re-renders it
headless, without Qt (``congviz render --session FILE --out FILE.png``).

Session files are data only: they are read with :func:`json.loads` and every field is checked
(type, range, known names) before use; nothing in them is evaluated, and no pickles are read
(there are no arrays in a session; result files are read with ``np.load(..., allow_pickle=False)``
by :meth:`congviz.core.analysis.Analysis.load`). A mesh whose content changed since the session
was saved opens with a warning; a missing mesh is an error.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import stat
from pathlib import Path

import numpy as np

from congviz.app.sources import file_source, sample_sources
from congviz.core.analysis import SETTINGS, AnalysisError, AnalysisSettings, analyze
from congviz.core.atomic import atomic_write_text
from congviz.core.export import AT_CHOICES
from congviz.core.jsonfile import JsonFileError, read_json_file
from congviz.core.limits import MAX_IMAGE_SIDE, MIN_IMAGE_SIDE, image_size_problem
from congviz.core.moving import DEFAULT_WEIGHTS, resolve_weights
from congviz.core.scale import drawing_problem
from congviz.scene.compare import VARIANT_LABELS, compare_options, grid_shape, shared_range, variant_settings
from congviz.scene.inspector import (
    DEFAULT_DIAGNOSTICS,
    DIAGNOSTIC_KEYS,
    MAX_EXTENT,
    face_report,
    inspector_scene,
)
from congviz.scene.mesh import (
    CMAPS,
    LINE_KINDS,
    MAX_RANGE,
    QUANTITIES,
    SceneOptions,
    default_cmap,
    is_signed,
    offset_range,
    trace_overlay_lines,
)
from congviz.scene.render import render_analysis, write_png
from congviz.scene.up import up_axis_for

FORMAT = "congviz-session"
VERSION = 1
#: Limits checked before a session file is parsed: its size and the nesting depth of its JSON.
MAX_BYTES = 4 * 1024 * 1024
MAX_DEPTH = 16
#: Bound on any number in a session (larger ones overflow the view's arithmetic).
MAX_ABS = 1e300
CAMERA_KEYS = ("position", "focal_point", "view_up")
#: Opacity of the surface in the inspector's see-through mode.
SEE_THROUGH_OPACITY = 0.45
#: Steps of the offset-mesh slider on each side of 0 (``overlays.t_slider``; the app's Overlays panel).
OFFSET_STEPS = 1000


class SessionError(Exception):
    """A session file that cannot be used (one line, user-facing)."""


# ----------------------------------------------------------------------------- rules across fields
# (the types, ranges and names were the schema's, checked before these run)
def _range(x, where: str) -> tuple[float, float]:
    lo, hi = float(x[0]), float(x[1])
    if not hi > lo:
        raise SessionError(f"{where}: high must be above low, got {x!r}")
    if not hi - lo <= MAX_RANGE:
        raise SessionError(f"{where}: the range is wider than {MAX_RANGE:g}, got {x!r}")
    return lo, hi


def _size(x, where: str) -> tuple[int, int] | None:
    if x is None:
        return None
    problem = image_size_problem(int(x[0]), int(x[1]))
    if problem:
        raise SessionError(f"{where}: {problem}")
    return int(x[0]), int(x[1])


def _camera_rules(d, where: str = "camera") -> dict:
    out = {k: [float(v) for v in d[k]] for k in CAMERA_KEYS}
    if sum(v * v for v in out["view_up"]) == 0:
        raise SessionError(f"{where}.view_up: must not be zero")
    if out["position"] == out["focal_point"]:
        raise SessionError(f"{where}: position and focal_point coincide")
    if "view_angle" in d:
        out["view_angle"] = float(d["view_angle"])
    if "parallel_projection" in d:
        out["parallel_projection"] = d["parallel_projection"]
    if "parallel_scale" in d:
        out["parallel_scale"] = float(d["parallel_scale"])
    return out


# ----------------------------------------------------------------------------- the declared schema
def _num(lo=-MAX_ABS, hi=MAX_ABS, **kw) -> dict:
    return {"type": "number", "minimum": lo, "maximum": hi, **kw}


def _obj(props: dict, *, values=None, names=None, max_props: int = 64, required=()) -> dict:
    """An object with the declared ``props``; any other key is refused (``additionalProperties:
    false``), except in a table (``values``: the schema of every entry, ``names``: the keys allowed)."""
    d: dict = {"type": "object", "properties": props, "maxProperties": max_props}
    d["additionalProperties"] = values if values is not None else False
    if names is not None:
        d["propertyNames"] = {"enum": list(names)}
    if required:
        d["required"] = list(required)
    return d


def _size_schema() -> dict:
    side = {"type": "integer", "minimum": MIN_IMAGE_SIDE, "maximum": MAX_IMAGE_SIDE}
    return {"type": ["array", "null"], "items": side, "minItems": 2, "maxItems": 2}


def camera_schema() -> dict:
    """The schema of a camera (a session's ``camera``, View ▸ Paste camera's text)."""
    vec3 = {"type": "array", "items": _num(), "minItems": 3, "maxItems": 3}
    return _obj({
        "position": vec3, "focal_point": vec3, "view_up": vec3,
        "view_angle": _num(0.0, 180.0, exclusiveMinimum=0.0, exclusiveMaximum=180.0),
        "parallel_projection": {"type": "boolean"},
        "parallel_scale": _num(0.0, MAX_ABS, exclusiveMinimum=0.0),
    }, max_props=16, required=CAMERA_KEYS)


def session_schema() -> dict:
    """The JSON Schema (draft 2020-12) every session file is validated against before anything is
    applied: types, ranges (the app's widget ranges, e.g. ``t_slider`` ±1000, ``density`` 5–200),
    known names, array lengths and object sizes. An unknown key is an error naming it (a misspelt
    key would otherwise be silently dropped); every field of ``AnalysisSettings`` is a known key of
    ``settings`` (its values are checked by ``AnalysisSettings`` itself). Cross-field rules
    (a range's high above its low, the camera's eye off its focal point, the face index within the
    mesh) are checked by :func:`check_session` and when the mesh is known."""
    rng = {"type": "array", "items": _num(), "minItems": 2, "maxItems": 2}
    path = {"type": "string", "maxLength": 4096}
    slider = OFFSET_STEPS
    # each setting as the settings declare it (congviz.core.settings.SETTINGS; null μ: the noise rule)
    settings = {name: spec.json_schema() for name, spec in SETTINGS.items()}
    settings["weights"] = _obj({}, values=_num(0.0, 1e12), names=DEFAULT_WEIGHTS, max_props=len(DEFAULT_WEIGHTS))
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "congviz session",
        **_obj({
            "format": {"const": FORMAT},
            "version": {"type": "integer", "minimum": 1, "maximum": VERSION},
            "mesh": _obj({"sample": {"type": "string", "maxLength": 200}, "path": path,
                          "relative": {"type": ["string", "null"], "maxLength": 4096},
                          "sha256": {"type": ["string", "null"], "pattern": "^[0-9a-fA-F]{64}$"}},
                         max_props=8),
            "settings": _obj(settings, max_props=32),
            "quantity": {"enum": list(QUANTITIES)},
            "at": {"enum": list(AT_CHOICES)},
            "cmaps": _obj({}, values={"enum": list(CMAPS)}, names=QUANTITIES),
            "symmetric": _obj({}, values={"type": "boolean"}, names=QUANTITIES),
            "user_ranges": _obj({}, values=rng, names=QUANTITIES),
            "locked_ranges": _obj({}, values=rng, names=QUANTITIES),
            "overlays": _obj({
                **{k: {"type": "boolean"} for k in ("edges", "normals", "crosses", "offset")},
                "t_slider": {"type": "integer", "minimum": -slider, "maximum": slider},
                "lines": {"enum": ["", *LINE_KINDS]},
                "density": {"type": "integer", "minimum": 5, "maximum": 200},
            }, max_props=16),
            "inspector": _obj({
                "face": {"type": ["integer", "null"], "minimum": 0, "maximum": 2**31 - 1},
                "lambda": _num(),
                "diagnostics": {"type": ["array", "null"], "items": {"enum": list(DIAGNOSTIC_KEYS)},
                                "uniqueItems": True, "maxItems": len(DIAGNOSTIC_KEYS)},
                "extent": _num(0.0, MAX_EXTENT),
                "see_through": {"type": "boolean"},
            }, max_props=16),
            "compare": _obj({
                "enabled": {"type": "boolean"},
                "variants": {"type": "array", "items": {"enum": list(VARIANT_LABELS)}, "minItems": 2,
                             "maxItems": 4, "uniqueItems": True},
            }, max_props=8),
            "camera": {"anyOf": [{"type": "null"}, camera_schema()]},
            "viewport_size": _size_schema(),
            "window_size": _size_schema(),
        }, required=("format", "version", "mesh")),
    }


_VALIDATORS: dict = {}


def _validator(name: str = "session"):
    if name not in _VALIDATORS:
        from jsonschema import Draft202012Validator  # here: loaded (~0.2 s) only when a session is checked

        schema = session_schema() if name == "session" else camera_schema()
        Draft202012Validator.check_schema(schema)
        _VALIDATORS[name] = Draft202012Validator(schema)
    return _VALIDATORS[name]


def _short(x, n: int = 60) -> str:
    text = repr(x)
    return text if len(text) <= n else text[: n - 1] + "…"


def _path_part(p) -> str:
    """A key of the error's path as printed: plain names as they are, anything else quoted (one line)."""
    text = str(p)
    return text if (text.isidentifier() or text.isdigit()) and len(text) <= 40 else _short(text, 30)


def _bounds(schema: dict) -> str:
    """A number schema's bounds in words: ``> 0``, ``0 ≤ x ≤ 1`` (either side may be missing)."""
    lo = [f"{schema[k]:g} {op} " for k, op in (("exclusiveMinimum", "<"), ("minimum", "≤")) if k in schema][:1]
    hi = [f" {op} {schema[k]:g}" for k, op in (("exclusiveMaximum", "<"), ("maximum", "≤")) if k in schema][:1]
    return f"expected {''.join(lo)}x{''.join(hi)}"


def validate_schema(d, schema: str = "session") -> None:
    """Check ``d`` against :func:`session_schema` (or ``schema="camera"``: :func:`camera_schema`);
    raises :class:`SessionError` (the first problem, one line)."""
    err = next(iter(_validator(schema).iter_errors(d)), None)
    if err is None:
        return
    while err.validator in ("anyOf", "oneOf") and err.context:  # the branch that got furthest
        err = max(err.context, key=lambda e: (len(e.absolute_path), e.validator != "type"))
    where = ".".join(_path_part(p) for p in err.absolute_path) or "session"
    if schema != "session":
        where = ".".join((schema, *map(_path_part, err.absolute_path)))
    v = err.validator
    if v in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        msg = f"{_short(err.instance)} is out of range ({_bounds(err.schema)})"
    elif v == "enum" and "propertyNames" in err.relative_schema_path:
        msg = f"unknown name {_short(err.instance)} (choose {', '.join(str(c) for c in err.validator_value)[:200]})"
    elif v in ("enum", "const"):
        choices = err.validator_value if v == "enum" else [err.validator_value]
        msg = f"unknown value {_short(err.instance)} (choose {', '.join(str(c) for c in choices)[:200]})"
    elif v == "propertyNames":
        msg = f"unknown name in {_short(sorted(map(str, err.instance)))}"
    elif v == "type":
        want = err.validator_value if isinstance(err.validator_value, str) else " or ".join(err.validator_value)
        msg = f"expected {want}, got {_short(err.instance)}"
    elif v in ("minItems", "maxItems"):
        bound = "at least" if v == "minItems" else "at most"
        msg = f"expected {bound} {err.validator_value} items, got {len(err.instance)}"
    elif v == "additionalProperties" and err.validator_value is False:
        extra = sorted(str(k) for k in err.instance if k not in err.schema.get("properties", {}))
        known = ", ".join(err.schema.get("properties", {}))
        msg = f"unknown key {_short(extra[0]) if extra else '?'} (known: {known})"[:240]
    elif v == "required":
        msg = err.message
    elif v == "maxProperties":
        msg = f"too many entries ({len(err.instance)})"
    else:
        msg = err.message.splitlines()[0][:200]
    raise SessionError(f"{where}: {msg}")


# ----------------------------------------------------------------------------- camera as text
def check_camera(d) -> dict:
    """A camera as the schema and the rules allow it (raises :class:`SessionError`)."""
    validate_schema(d, "camera")
    return _camera_rules(d)


def camera_to_text(state: dict) -> str:
    """The camera as one line of JSON (View ▸ Copy camera)."""
    return json.dumps({"camera": check_camera(state)}, separators=(", ", ": "))


def camera_from_text(text: str) -> dict:
    """Parse a copied camera (``{"camera": {...}}`` or the bare object); raises :class:`SessionError`."""
    text = str(text).strip()
    if not text or len(text) > 100000:
        raise SessionError("camera: the clipboard holds no camera (copy one with View ▸ Copy camera)")
    try:
        d = json.loads(text)
    except ValueError:
        raise SessionError("camera: not JSON (copy one with View ▸ Copy camera)") from None
    if isinstance(d, dict) and "camera" in d:
        d = d["camera"]
    return check_camera(d)


# ----------------------------------------------------------------------------- the file
def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_session(d) -> dict:
    """Validate a parsed session; returns a normalised copy with the defaults filled in (raises
    :class:`SessionError`). Types, ranges and names are the schema's (:func:`validate_schema`);
    what is left here are the rules across fields: a path or a sample, a range's high above its
    low, the settings together (:class:`AnalysisSettings`), the camera's geometry, the image sizes."""
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        found = d.get("format") if isinstance(d, dict) else d
        raise SessionError(f"not a congviz session (format {_short(found)}, expected {FORMAT!r})")
    version = d.get("version")
    if isinstance(version, int) and not isinstance(version, bool) and version > VERSION:
        raise SessionError(f"session version {version} is newer than this congviz understands ({VERSION})")
    validate_schema(d)
    out: dict = {"format": FORMAT, "version": VERSION}

    mesh = d["mesh"]
    if "sample" in mesh:
        out["mesh"] = {"sample": mesh["sample"]}
    elif "path" in mesh:
        sha = mesh.get("sha256")
        out["mesh"] = {"path": mesh["path"], **({"relative": mesh["relative"]} if mesh.get("relative") else {}),
                       "sha256": None if sha is None else sha.lower()}
    else:
        raise SessionError("mesh: expected a path or a sample")

    # each setting's type and range were the schema's (from SETTINGS); AnalysisSettings checks the
    # settings together as it is built, with the same declaration
    clean = {**d.get("settings", {})}
    clean["weights"] = dict(clean.get("weights") or {})
    try:
        resolve_weights(clean["weights"])
        out["settings"] = AnalysisSettings.from_dict(clean)
    except (AnalysisError, ValueError) as exc:
        raise SessionError(f"settings: {str(exc).splitlines()[0]}") from None

    out["quantity"] = d.get("quantity", "H")
    out["at"] = d.get("at", "faces")
    out["cmaps"] = dict(d.get("cmaps", {}))
    out["symmetric"] = dict(d.get("symmetric", {}))
    for key in ("user_ranges", "locked_ranges"):
        out[key] = {name: _range(v, f"{key}.{name}") for name, v in d.get(key, {}).items()}

    ov = d.get("overlays", {})
    out["overlays"] = {**{k: ov.get(k, False) for k in ("edges", "normals", "crosses", "offset")},
                       "t_slider": ov.get("t_slider", 100), "lines": ov.get("lines", ""),
                       "density": ov.get("density", 30)}
    ins = d.get("inspector", {})
    diag = ins.get("diagnostics")
    out["inspector"] = {"face": ins.get("face"), "lambda": float(ins.get("lambda", 0.0)),
                        "diagnostics": None if diag is None else list(diag),
                        "extent": float(ins.get("extent", 0.0)), "see_through": ins.get("see_through", False)}
    cmp_ = d.get("compare", {})
    out["compare"] = {"enabled": cmp_.get("enabled", False),
                      "variants": list(cmp_.get("variants", ["v1", "v2", "jet", "normal-cycles"]))}

    out["camera"] = None if d.get("camera") is None else _camera_rules(d["camera"])
    out["viewport_size"] = _size(d.get("viewport_size"), "viewport_size")
    out["window_size"] = _size(d.get("window_size"), "window_size")
    return out


def read_session(path) -> dict:
    """Read and validate a session file (raises :class:`SessionError` with the file name).

    Before parsing (:func:`congviz.core.jsonfile.read_json_file`, the path of every JSON file
    congviz reads): a regular file of at most :data:`MAX_BYTES` (read at most that far, so a pipe
    or a device cannot hang it), UTF-8, JSON nested at most :data:`MAX_DEPTH` deep. Then
    :func:`validate_schema` and :func:`check_session`: nothing is applied before all of it passed.
    """
    p = Path(path)
    try:
        data = read_json_file(p, what="session file", max_bytes=MAX_BYTES, max_depth=MAX_DEPTH)
    except JsonFileError as exc:
        raise SessionError(str(exc)) from None
    try:
        return check_session(data)
    except SessionError as exc:
        raise SessionError(f"{p}: {exc}") from None


def to_json(data: dict) -> dict:
    """A validated session as plain JSON types (for writing)."""
    out = dict(data)
    out["settings"] = data["settings"].to_dict()
    for k in ("user_ranges", "locked_ranges"):
        out[k] = {q: [float(a), float(b)] for q, (a, b) in data[k].items()}
    for k in ("viewport_size", "window_size"):
        out[k] = None if data[k] is None else [int(data[k][0]), int(data[k][1])]
    return out


def write_session(data: dict, path) -> Path:
    """Write a validated session as JSON, atomically (raises :class:`~congviz.core.atomic.OutputError`)."""
    return atomic_write_text(path, json.dumps(to_json(data), indent=2) + "\n")


def mesh_entry(source, session_path) -> dict:
    """The ``mesh`` object for a :class:`~congviz.app.sources.Source` saved next to ``session_path``."""
    if source.path is None:
        return {"sample": source.label}
    p = Path(source.path).resolve()
    try:
        rel = os.path.relpath(p, Path(session_path).resolve().parent)
    except ValueError:  # another drive (Windows)
        rel = None
    return {"path": str(p), "relative": rel, "sha256": file_sha256(p)}


def _not_a_mesh_file(p: Path) -> str | None:
    """Why ``p`` cannot be opened as a mesh file (one phrase), or ``None`` for a regular file."""
    try:
        st = os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a loop of symbolic links, not a mesh file"
        if exc.errno in (errno.ENOENT, errno.ENOTDIR):
            return "no such file"
        return f"cannot access ({exc.strerror or exc})"
    mode = st.st_mode
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, not a mesh file"
    if stat.S_ISFIFO(mode):
        return "is a named pipe, not a mesh file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, not a mesh file"
    return "not a regular file"


def resolve_source(data: dict, session_path=None):
    """The session's mesh as a :class:`~congviz.app.sources.Source` and warnings (hash mismatch)."""
    m = data["mesh"]
    if "sample" in m:
        for s in sample_sources():
            if s.path is None and s.label == m["sample"]:
                return s, []
        raise SessionError(f"mesh: unknown sample {m['sample']!r}")
    candidates = [Path(m["path"])]
    if m.get("relative") and session_path is not None:
        candidates.insert(0, Path(session_path).resolve().parent / m["relative"])
    problems = []
    for p in candidates:
        problem = _not_a_mesh_file(p)
        if problem is None:
            break
        problems.append(problem)
    else:
        # the most telling reason: something that exists but is not a file beats "no such file"
        why = next((q for q in problems if q != "no such file"), "no such file")
        raise SessionError(f"mesh {m['path']}: {why}")
    warnings = []
    if m.get("sha256") and file_sha256(p) != m["sha256"]:
        warnings.append(f"{p.name}: the mesh changed since the session was saved (its sha256 differs); "
                        "the view may not be the same")
    return file_source(p), warnings


# ----------------------------------------------------------------------------- headless
def scene_options(data: dict, analysis):
    """The :class:`~congviz.scene.mesh.SceneOptions` of a session for ``analysis`` (resolved)."""
    q = data["quantity"]
    clim = data["locked_ranges"].get(q) or data["user_ranges"].get(q)
    o = data["overlays"]

    t = o["t_slider"] / OFFSET_STEPS * offset_range(analysis.mesh)
    return SceneOptions(show=q, cmap=data["cmaps"].get(q) or default_cmap(q), clim=clim,
                        symmetric=data["symmetric"].get(q, is_signed(q)), edges=o["edges"], normals=o["normals"],
                        crosses=o["crosses"], offset=o["offset"], t=t, at=data["at"]).resolved(analysis)


def render_view(analysis, options, lines, extra: dict, camera: dict | None, size, out=None, *,
                transparent: bool = False, surface_opacity: float = 1.0, up: str | None = None):
    """Off-screen render (:func:`congviz.scene.render.render_analysis`) of an analysis with extra
    objects (the inspector's) and a camera state (``None``: the isometric view, ``up`` as in
    :func:`~congviz.scene.render.render_analysis`); writes the PNG ``out`` when given; returns the image."""
    return render_analysis(analysis, options.show, out, size, camera=camera or "iso", lines=lines, options=options,
                           transparent=transparent, extra=extra, surface_opacity=surface_opacity, up=up)


def render_session(path, out, size=None) -> list[str]:
    """Re-render a session headless (no Qt, no X) to the PNG ``out``; returns warnings.

    The main view is rendered at ``size`` (default: the viewport size saved in the session) with
    the session's analysis, colour range, overlays, lines, inspected face and camera; a session in
    compare mode gives the compare views tiled as in the app (side by side, 2×2 for four; one
    shared colour range, each view titled with its method) in an image of that size.
    Raises :class:`SessionError` for a bad session,
    :class:`congviz.core.io.MeshError` / :class:`congviz.core.analysis.AnalysisError` for a bad mesh.
    For ``congviz render --session FILE --out FILE.png``.
    """
    data = read_session(path)
    try:
        return _render_session_data(data, path, out, size)
    except SessionError as exc:  # what only the mesh could tell (the inspected face): name the session too
        if str(exc).startswith(f"{path}:"):
            raise
        raise SessionError(f"{path}: {exc}") from None


def _render_session_data(data: dict, path, out, size) -> list[str]:
    if data["compare"]["enabled"] and size is None and data["viewport_size"]:
        cols, rows = grid_shape(len(data["compare"]["variants"]))
        tile = data["viewport_size"]  # one compare view's size: the image is the grid of them
        problem = image_size_problem(tile[0] * cols, tile[1] * rows)
        if problem:
            raise SessionError(f"viewport_size: {cols}×{rows} compare views of {tile[0]}x{tile[1]} "
                               f"need a {tile[0] * cols}x{tile[1] * rows} image, refused: {problem}")
    source, warnings = resolve_source(data, path)
    mesh, load_warnings = source.load()
    warnings = [*warnings, *load_warnings]
    problem = drawing_problem(mesh)
    if problem:
        raise SessionError(f"mesh {source.label}: {problem}")
    analysis = analyze(mesh, data["settings"])
    # the axis the app opens the mesh with: a sample's own, a file's by its rule (declared, by format)
    up = source.up or (up_axis_for(source.path)[0] if source.path else None)
    ins = data["inspector"]
    if ins["face"] is not None and ins["face"] >= mesh.n_faces:
        raise SessionError(f"inspector.face: {ins['face']} out of range (the mesh has {mesh.n_faces} faces)")
    if data["compare"]["enabled"]:
        cols, rows = grid_shape(len(data["compare"]["variants"]))
        tile = data["viewport_size"] or (600, 450)  # the app saves one compare view's size
        _render_compare(data, mesh, analysis, tuple(size or (tile[0] * cols, tile[1] * rows)), out, up)
        return warnings
    size = tuple(size or data["viewport_size"] or (1200, 900))
    lines, extra = _view_objects(data, analysis)
    opacity = SEE_THROUGH_OPACITY if ins["face"] is not None and ins["see_through"] else 1.0
    render_view(analysis, scene_options(data, analysis), lines, extra, data["camera"], size, out,
                surface_opacity=opacity, up=up)
    return warnings


def _view_objects(data: dict, analysis) -> tuple:
    """A session view's traced lines (or None) and inspector objects (a dict) for ``analysis``."""
    kind = data["overlays"]["lines"]
    lines = None
    if kind:
        lines = trace_overlay_lines(analysis, kind, analysis.mesh.bounding_box_diagonal / data["overlays"]["density"])
    ins = data["inspector"]
    extra = {}
    if ins["face"] is not None:
        diag = DEFAULT_DIAGNOSTICS if ins["diagnostics"] is None else ins["diagnostics"]
        try:
            report = face_report(analysis, ins["face"])
        except ValueError as exc:  # FaceReportError
            raise SessionError(f"inspector.face: {exc}") from None
        lam = float(np.clip(ins["lambda"], -report.lam_max, report.lam_max))  # as the app's λ slider
        extra = inspector_scene(report, lam, diag, ins["extent"] or None)
    return lines, extra


def _render_compare(data: dict, mesh, analysis, size, out, up: str | None = None) -> np.ndarray:
    """The compare views of a session, tiled like the app's (:func:`congviz.app.compare.grid_shape`)."""
    variants = data["compare"]["variants"]
    base = data["settings"]
    analyses = [analysis if variant_settings(base, v) == base else analyze(mesh, variant_settings(base, v))
                for v in variants]
    q = data["quantity"]
    opts = [scene_options(data, a) for a in analyses]
    clim = data["locked_ranges"].get(q) or data["user_ranges"].get(q) or \
        shared_range(analyses, q, bool(opts[0].symmetric))
    n = len(variants)
    cols, rows = grid_shape(n)
    tile = (max(size[0] // cols, 64), max(size[1] // rows, 64))
    font = max(8, min(16, tile[0] // 30))
    images = []
    for v, a, opt in zip(variants, analyses, compare_options(opts, clim), strict=True):
        lines, extra = _view_objects(data, a)
        images.append(render_analysis(a, q, None, tile, camera=data["camera"] or "iso", lines=lines, options=opt,
                                      extra=extra, title=VARIANT_LABELS.get(v, v), title_size=font, up=up)[..., :3])
    blank = np.full_like(images[0], 255)
    grid = [np.hstack([images[r * cols + c] if r * cols + c < n else blank for c in range(cols)]) for r in range(rows)]
    img = np.vstack(grid)
    if out is not None:
        write_png(out, img)
    return img
