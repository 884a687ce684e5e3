"""Atomic file output: every file congviz writes goes through :func:`atomic_write`.

The data is written to a temporary file in the target's folder and renamed over the target only
when it is complete (and flushed to disk), so a failure (disk full, permission, an exception in
the writer) leaves the old file intact and no temporary file behind. Errors are
:class:`OutputError` with a one-line message naming the *target* and the reason, e.g.
``out.vtp: cannot write: No space left on device (ENOSPC)``.

Writers that produce their file in memory (VTK's XML writers writing to a string, PNG encoders,
``np.savez`` into a buffer) hand the bytes to :func:`atomic_write_bytes`, so no third-party
writer ever touches the target or the disk itself: a full disk is a Python ``OSError`` here, not
a crash inside a C++ writer. The new file gets the old file's permission bits (a new file: the
usual ``0o666`` less the umask), not ``mkstemp``'s private ``0o600``.

Tests inject failures by replacing :data:`_os_write` / :data:`_os_replace` (see
``tests/core/test_atomic.py``).
"""

from __future__ import annotations

import errno
import io
import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path

#: Indirections used for every low-level write and rename (tests replace them to inject ENOSPC, EACCES, ...).
_os_write = os.write
_os_replace = os.replace
_mkstemp = tempfile.mkstemp
#: Size of one ``write`` call (bytes).
CHUNK = 1 << 20


class OutputError(OSError):
    """A file could not be written; ``str(exc)`` is one line naming the target and the reason."""

    def __str__(self) -> str:  # OSError(msg) would print "msg"; keep it exactly that
        return self.args[0] if self.args else "cannot write"


def _reason(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        name = errno.errorcode.get(exc.errno, "")
        text = exc.strerror or os.strerror(exc.errno)
        return f"{text} ({name})" if name else text
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def output_error(path, exc: BaseException) -> OutputError:
    """The :class:`OutputError` for a failed write of ``path`` (keeps the errno)."""
    err = OutputError(f"{path}: cannot write: {_reason(exc)}")
    if isinstance(exc, OSError):
        err.errno = exc.errno
    return err


def check_target(path) -> Path:
    """Raise :class:`OutputError` if ``path`` cannot be a file target (a folder, or a missing parent)."""
    path = Path(path)
    if path.is_dir():
        raise OutputError(f"{path}: cannot write: is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{path}: cannot write: folder {parent} does not exist")
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _new_mode(path: Path) -> int:
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        return 0o666 & ~_umask()


def temporary_prefix(path) -> str:
    """The name prefix of ``path``'s temporary files: ``.NAME.PID-`` (the writing process's id, so
    a clean-up removes only what its own processes made, and a resume knows a dead writer's debris)."""
    return f".{Path(path).name}.{os.getpid()}-"


def temporary_owner(tmp_name: str, target_name: str) -> int | None | bool:
    """The process id that made the temporary file ``tmp_name`` of the target ``target_name``;
    ``None`` for a temporary of the old form (``.NAME.RANDOM``, no id); ``False`` when ``tmp_name``
    is not a temporary of that target."""
    head = f".{target_name}."
    if not tmp_name.startswith(head):
        return False
    rest = tmp_name[len(head):]
    pid, dash, _ = rest.partition("-")
    if dash and pid.isdigit():
        return int(pid)
    return None


def atomic_write(path, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp_path)`` to produce the file, then rename it over ``path``.

    ``write`` receives the path of a fresh temporary file in the target's folder (with the
    target's suffix, so suffix-sniffing writers such as VTK's work) and must write the whole file
    there. On any failure the temporary file is removed, ``path`` is untouched and
    :class:`OutputError` is raised (``KeyboardInterrupt`` is re-raised as it is). A writer that
    leaves the file empty is a failure (some C++ writers report errors only that way).
    """
    path = check_target(path)
    parent = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = _mkstemp(prefix=temporary_prefix(path), suffix=path.suffix, dir=parent)
    except OSError as exc:
        raise output_error(path, exc) from None
    os.close(fd)
    try:
        write(tmp)
        if not os.path.exists(tmp) or os.path.getsize(tmp) == 0:
            raise OutputError(f"{path}: cannot write: the writer produced no data")
        os.chmod(tmp, _new_mode(path))
        _os_replace(tmp, path)
    except KeyboardInterrupt:
        _remove(tmp)
        raise
    except OutputError:
        _remove(tmp)
        raise
    except Exception as exc:  # noqa: BLE001 - every failure becomes one OutputError naming the target
        _remove(tmp)
        raise output_error(path, exc) from None
    _sync_folder(parent)
    return path


def write_all(tmp: str, data: bytes) -> None:
    """Write ``data`` to the file ``tmp`` (in chunks through :data:`_os_write`) and fsync it."""
    view = memoryview(data).cast("B")
    fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC | getattr(os, "O_BINARY", 0))
    try:
        off = 0
        while off < len(view):
            n = _os_write(fd, view[off:off + CHUNK])
            if n <= 0:
                raise OSError(errno.EIO, "short write")
            off += n
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_write`)."""
    return atomic_write(path, lambda tmp: write_all(tmp, data))


def atomic_write_encoded(path, encode: Callable[[], bytes]) -> Path:
    """Write the bytes returned by ``encode()`` to ``path`` atomically; an exception in the encoder
    (out of memory, a broken array) is an :class:`OutputError` naming ``path`` too."""
    return atomic_write(path, lambda tmp: write_all(tmp, encode()))


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def npz_bytes(arrays: dict) -> bytes:
    """A compressed ``.npz`` of ``arrays`` in memory (for :func:`atomic_write_bytes`)."""
    import numpy as np  # here: a batch's pool workers import this module before they set NumPy's threads

    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return buf.getvalue()


def atomic_write_npz(path, arrays: dict) -> Path:
    """Write ``arrays`` as a compressed ``.npz`` to ``path`` atomically."""
    return atomic_write_encoded(path, lambda: npz_bytes(arrays))


def temp_files(folder, name: str) -> list[Path]:
    """Leftover temporary files of target ``name`` in ``folder`` (for tests and checks)."""
    return sorted(Path(folder).glob(f".{name}.*"))


def _sync_folder(folder: Path) -> None:
    """Flush the rename to disk (POSIX); best effort."""
    if os.name != "posix":
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _remove(tmp: str) -> None:
    try:
        os.unlink(tmp)
    except OSError:
        pass
