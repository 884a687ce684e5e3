"""Reading a result file (``.npz`` of :meth:`congviz.core.analysis.Analysis.save`), validated and
memory-bounded.

A result file is a zip archive of ``.npy`` arrays. Before any array is decompressed, every member's
``.npy`` header (dtype and shape, a few hundred bytes) is read and checked against the schema of a
result of ``V`` vertices and ``F`` faces (the shapes of ``vertices`` and ``faces``), and against the
member's own size in the archive; an archive that would expand beyond :data:`MAX_EXPANSION` times its
size (a zip bomb) is refused. Only then are the arrays read, each allocating what its validated header
says. Truncated copies, damaged members, arrays of the wrong shape or kind, face indices out of range
and malformed JSON are each one line (:class:`~congviz.core.analysis.AnalysisError`), never a traceback.
"""

from __future__ import annotations

import json
import math
import os
import stat
import zipfile
from pathlib import Path

import numpy as np

from congviz.core.result import NPZ_KEYS
from congviz.core.settings import AnalysisError, AnalysisSettings

#: The most an archive may expand (sum of the arrays' bytes / file size). Saved results compress
#: their float arrays little (~1-3×); only constant arrays compress far, and they are a small part.
MAX_EXPANSION = 200.0
#: Expansion allowed whatever the ratio (small files of constant arrays: a flat test patch).
MIN_BUDGET = 64 << 20

# the schema: key -> (dtype kinds, shape in terms of V and F; "k" any length)
_V3 = ("V", 3)
_F = ("F",)
_F3 = ("F", 3)
SCHEMA: dict[str, tuple[str, tuple]] = {
    "vertices": ("f", _V3), "faces": ("iu", _F3), "normals": ("f", _V3), "normals_initial": ("f", _V3),
    "H": ("f", _F), "K": ("f", _F), "k1": ("f", _F), "k2": ("f", _F), "dir1": ("f", _F3), "dir2": ("f", _F3),
    "beta": ("f", _F), "residual": ("f", _F), "beta_initial": ("f", _F), "normal_turn": ("f", ("V",)),
    "asymmetry": ("f", _F), "shape_operator": ("f", ("F", 2, 2)), "frame": ("f", ("F", 2, 3)),
    "projection_normal": ("f", _F3), "complex_eigen": ("b", _F), "history": ("f", ("k", 2)),
    "flipped": ("b", ("V",)), "vertices_initial": ("f", _V3),
    "settings_json": ("U", ()), "summary_json": ("U", ()), "source": ("U", ()),
}
_NUMBER = (int, float, type(None))
#: The summary fields :meth:`~congviz.core.analysis.Analysis.load` reads, and the JSON types each may have.
SUMMARY_TYPES = {
    "mesh": (str,), "residual_c": _NUMBER, "residual_n": _NUMBER, "seconds": _NUMBER, "iterations": (int,),
    "converged": (bool,), "warnings": (list,), "residual_c_initial": _NUMBER, "regularization": _NUMBER,
    "patch": (str,), "noise_level": _NUMBER, "noise_ratio": _NUMBER, "noise_correlation": _NUMBER,
    "free_boundary": (bool,),
}


class ResultFileError(ValueError):
    """A result file that cannot be used (the message is one line, without the path)."""


def read_result_file(path):
    """``(arrays, settings, summary)`` of the result file ``path``: the arrays by key, the
    :class:`~congviz.core.analysis.AnalysisSettings`, and the summary mapping (its fields of
    :data:`SUMMARY_TYPES` checked).

    Raises :class:`congviz.core.analysis.AnalysisError` (``"<path>: <problem>"``, one line)."""
    path = Path(path)
    try:
        return _read(path)
    except ResultFileError as exc:
        raise AnalysisError(f"{path}: {exc}") from None
    except FileNotFoundError:
        raise AnalysisError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise AnalysisError(f"{path}: is a directory, not a result file") from None
    except PermissionError:
        raise AnalysisError(f"{path}: permission denied (cannot read the file)") from None
    except MemoryError:
        raise AnalysisError(f"{path}: too large to read into memory") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, OSError, ValueError, KeyError, TypeError,
            NotImplementedError, RuntimeError) as exc:  # zlib errors, bad CRCs, unsupported compression
        reason = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise AnalysisError(f"{path}: damaged result file ({reason})") from None


def _read(path: Path):
    st = os.stat(path)
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(path)
    if not stat.S_ISREG(st.st_mode):
        raise ResultFileError("not a regular file")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        with open(path, "rb") as fh:
            magic = fh.read(4)
        if magic.startswith(b"PK"):
            raise ResultFileError("truncated or damaged result file (the zip archive is incomplete)") from None
        raise ResultFileError("not a congviz result file (not an .npz archive)") from None
    with zf:
        headers = {}
        for info in zf.infolist():
            if not info.filename.endswith(".npy"):
                continue
            key = info.filename[:-4]
            with zf.open(info) as fh:
                headers[key] = _npy_header(fh, key, info.file_size)
        # the keys every result file has (the CLI contract)
        missing = [k for k in NPZ_KEYS if k not in headers]
        if missing:
            raise ResultFileError(f"not a congviz result file (missing {', '.join(missing)})")
        dims = _dims(headers)
        for key, (shape, dtype, _) in headers.items():
            if key in SCHEMA:
                _check_schema(key, shape, dtype, dims)
        total = sum(n for _, _, n in headers.values())
        budget = max(MAX_EXPANSION * st.st_size, MIN_BUDGET)
        if total > budget:
            raise ResultFileError(f"refused: its arrays would take {total / 2**20:.0f} MB from a "
                                  f"{st.st_size / 2**20:.1f} MB file (more than {MAX_EXPANSION:g}× expansion)")
        d = {}
        for key in headers:
            if key in SCHEMA:
                with zf.open(key + ".npy") as fh:
                    d[key] = np.lib.format.read_array(fh, allow_pickle=False)
    _check_values(d, dims)
    settings_dict = _json_mapping(d, "settings_json")
    try:
        settings = AnalysisSettings.from_dict(settings_dict) if settings_dict else AnalysisSettings()
    except AnalysisError as exc:
        raise ResultFileError(f"bad settings_json ({exc})") from None
    summary = _json_mapping(d, "summary_json")
    for key, types in SUMMARY_TYPES.items():
        if key in summary and not (isinstance(summary[key], types) and not (
                isinstance(summary[key], bool) and bool not in types)):
            raise ResultFileError(f"summary_json: {key!r} is {type(summary[key]).__name__} {summary[key]!r:.40}")
    if any(not isinstance(w, str) for w in summary.get("warnings", [])):
        raise ResultFileError("summary_json: 'warnings' must be a list of text lines")
    return d, settings, summary


def _npy_header(fh, key: str, member_size: int):
    """``(shape, dtype, data bytes)`` of a ``.npy`` stream, checked against the member's size."""
    try:
        version = np.lib.format.read_magic(fh)
        if version == (1, 0):
            shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh, max_header_size=10000)
        else:
            shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh, max_header_size=10000)
    except (ValueError, EOFError, OSError, SyntaxError) as exc:
        raise ResultFileError(f"damaged array {key!r} ({' '.join(str(exc).split())[:120]})") from None
    if dtype.hasobject:
        raise ResultFileError(f"array {key!r} holds Python objects (never unpickled)")
    n = math.prod(shape) * dtype.itemsize
    header_len = fh.tell() if hasattr(fh, "tell") else None
    if header_len is not None and header_len + n != member_size:
        raise ResultFileError(f"damaged array {key!r}: its header announces shape {shape} ({n} bytes) but the "
                              f"archive holds {max(member_size - header_len, 0)} bytes")
    return tuple(int(x) for x in shape), dtype, n


def _dims(headers) -> dict[str, int]:
    vs, fs = headers["vertices"][0], headers["faces"][0]
    if len(vs) != 2 or vs[1] != 3:
        raise ResultFileError(f"array 'vertices' must be V×3, has shape {vs}")
    if len(fs) != 2 or fs[1] != 3:
        raise ResultFileError(f"array 'faces' must be F×3, has shape {fs}")
    return {"V": vs[0], "F": fs[0]}


def _check_schema(key: str, shape, dtype, dims) -> None:
    kinds, want = SCHEMA[key]
    if dtype.kind not in kinds:
        raise ResultFileError(f"array {key!r} has dtype {dtype}, expected "
                              f"{ {'f': 'floats', 'iu': 'integers', 'b': 'booleans', 'U': 'text'}[kinds]}")
    ok = len(shape) == len(want) and all(w == "k" or (dims[w] if isinstance(w, str) else w) == s
                                         for w, s in zip(want, shape, strict=False))
    if not ok:
        expected = "×".join(str(w) for w in want) or "a scalar"
        raise ResultFileError(f"array {key!r} has shape {shape}, expected {expected} "
                              f"(V = {dims['V']} vertices, F = {dims['F']} faces)")


def _check_values(d, dims) -> None:
    faces = d["faces"]
    if faces.size and (int(faces.min()) < 0 or int(faces.max()) >= dims["V"]):
        bad = int(faces.min()) if int(faces.min()) < 0 else int(faces.max())
        raise ResultFileError(f"face index {bad} out of range (the file has {dims['V']} vertices)")
    if dims["F"] == 0:
        raise ResultFileError("the result has no faces")
    for key in ("vertices", "normals"):
        if not np.isfinite(d[key]).all():
            raise ResultFileError(f"array {key!r} has NaN or infinite values")


def _json_mapping(d, key: str) -> dict:
    if key not in d:
        return {}
    try:
        value = json.loads(str(d[key]))
    except (ValueError, RecursionError) as exc:
        raise ResultFileError(f"{key} is not valid JSON ({' '.join(str(exc).split())[:80]})") from None
    if not isinstance(value, dict):
        raise ResultFileError(f"{key} must be a JSON object, got {type(value).__name__}")
    return value
