"""Atomic file output: every file congviz writes goes through :func:`atomic_write`.

The data is written to a temporary file in the target's folder and renamed over the target only
when it is complete, so a failure (disk full, permission, an exception in the writer) leaves the
old file intact and no temporary file behind. Errors are :class:`OutputError` with a one-line
message naming the *target* and the reason.
"""

from __future__ import annotations

import errno
import os
import tempfile
from collections.abc import Callable
from pathlib import Path


class OutputError(OSError):
    """A file could not be written; ``str(exc)`` is one line naming the target and the reason."""


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        name = errno.errorcode.get(exc.errno, "")
        text = exc.strerror or os.strerror(exc.errno)
        return f"{text} ({name})" if name else text
    return str(exc) or type(exc).__name__


def check_target(path) -> Path:
    """Raise :class:`OutputError` if ``path`` cannot be a file target (a folder, or a missing parent)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: cannot write: is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write: folder {parent} does not exist")
    return path


def atomic_write(path, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` to produce the file, then rename it over ``path``.

    ``write`` receives the path of a fresh temporary file in the target's folder (with the
    target's suffix, so suffix-sniffing writers such as VTK's work) and must write the whole file
    there. On any failure the temporary file is removed, ``path`` is untouched and
    :class:`OutputError` is raised (``KeyboardInterrupt`` is re-raised as it is).
    """
    path = check_target(path)
    parent = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=parent)
    except OSError as exc:
        raise OutputError(f"{path}: cannot write: {_reason(exc)}") from None
    os.close(fd)
    try:
        write(tmp)
        if not os.path.exists(tmp) or (os.path.getsize(tmp) == 0):
            raise OutputError(f"{path}: cannot write: the writer produced no data")
        os.replace(tmp, path)
    except KeyboardInterrupt:
        _remove(tmp)
        raise
    except OutputError:
        _remove(tmp)
        raise
    except Exception as exc:
        _remove(tmp)
        raise OutputError(f"{path}: cannot write: {_reason(exc)}") from None
    return path


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""

    def write(tmp: str) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, write)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass
