"""Reading the JSON files congviz takes (sessions, lab states): one guarded path for all of them.

Before parsing: a regular file (a pipe or a device is refused without opening it, so it cannot
hang the reader), at most ``max_bytes`` (read at most that far), UTF-8 (a byte-order mark is
accepted), nested at most ``max_depth`` deep (counted without parsing). The parser accepts only
plain JSON numbers: ``NaN``/``Infinity`` are refused with one line, as is anything else that is
not JSON; integers of more than :data:`MAX_INT_DIGITS` digits are read as floats (so the checks
of their field refuse them, by name).
"""

from __future__ import annotations

import json
import os
import re
import stat
from pathlib import Path

import numpy as np

#: Longest integer literal read as an integer (every integer congviz stores fits in 64 bits).
MAX_INT_DIGITS = 20


class JsonFileError(ValueError):
    """A JSON file that cannot be read; ``str(exc)`` is one line ``"<path>: <problem>"``."""


def json_depth(text: str) -> int:
    """The nesting depth of the arrays and objects of a JSON text, without parsing it (vectorised)."""
    stripped = re.sub(r'"(?:[^"\\]|\\.)*"', "", text)
    b = np.frombuffer(stripped.encode("utf-8", "replace"), dtype=np.uint8)
    if b.size == 0:
        return 0
    step = np.isin(b, (ord("["), ord("{"))).astype(np.int64) - np.isin(b, (ord("]"), ord("}")))
    return int(np.cumsum(step).max(initial=0))


def _no_constants(name: str):
    raise ValueError(f"{name} is not a number here (only finite numbers are)")


def _int(text: str):
    """An integer literal; a longer one than :data:`MAX_INT_DIGITS` as a float (possibly ``inf``),
    so that the field's own check refuses it by name (Python refuses to convert past 4300 digits)."""
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        return float(text)
    return int(text)


def parse_json(text: str, label: str, max_depth: int):
    """``json.loads`` of ``text`` with the depth, constant and integer rules; :class:`JsonFileError`."""
    depth = json_depth(text)
    if depth > max_depth:
        raise JsonFileError(f"{label}: JSON nested {depth} deep (at most {max_depth})")
    try:
        return json.loads(text, parse_constant=_no_constants, parse_int=_int)
    except (ValueError, RecursionError) as exc:
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise JsonFileError(f"{label}: not a JSON file ({first[:200]})") from None


def read_json_file(path, *, what: str, max_bytes: int, max_depth: int):
    """The parsed content of the JSON file ``path`` (``what`` names the kind of file in messages)."""
    p = Path(path)
    try:
        st = os.stat(p)
        if stat.S_ISDIR(st.st_mode):
            raise JsonFileError(f"{p}: is a directory, not a {what}")
        if not stat.S_ISREG(st.st_mode):
            raise JsonFileError(f"{p}: not a regular file (a {what} is a JSON file)")
        if st.st_size > max_bytes:
            raise JsonFileError(f"{p}: too big for a {what} ({st.st_size} bytes; at most {max_bytes})")
        with open(p, "rb") as fh:
            raw = fh.read(max_bytes + 1)
        if len(raw) > max_bytes:
            raise JsonFileError(f"{p}: too big for a {what} (more than {max_bytes} bytes)")
        text = raw.decode("utf-8-sig")
    except FileNotFoundError:
        raise JsonFileError(f"{p}: no such file") from None
    except UnicodeDecodeError:
        raise JsonFileError(f"{p}: cannot read: not UTF-8 text") from None
    except PermissionError:
        raise JsonFileError(f"{p}: permission denied (cannot read the file)") from None
    except OSError as exc:
        raise JsonFileError(f"{p}: cannot read: {exc.strerror or exc}") from None
    return parse_json(text, str(p), max_depth)
