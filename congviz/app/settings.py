"""The app's saved settings (recent meshes, panels, window geometry): an ini file written atomically.

Qt's ``QSettings`` writes its file itself, whenever it likes (an event-loop timer, its destructor),
and does not report a short write: with the file size limited (a full disk), ``sync()`` left a
truncated ini and ``status()`` said ``NoError`` (Qt 5.15). :class:`SettingsStore` keeps the values
in memory and writes them only in :meth:`SettingsStore.sync`: Qt encodes the ini into a temporary
file of :func:`congviz.core.atomic.atomic_write`, the temporary file is read back and compared,
and only then renamed over the target. A failure leaves the old file intact and raises
:class:`~congviz.core.atomic.OutputError` naming the target; an unreadable file is ignored (the
defaults are used, :attr:`SettingsStore.problem` says why) and replaced at the next save.
"""

from __future__ import annotations

import os
from pathlib import Path

from qtpy.QtCore import QSettings

from congviz.core.atomic import atomic_write, output_error


def default_settings_path() -> Path:
    """Where Qt keeps the settings of organisation/application ``congviz`` (the native ini path)."""
    return Path(QSettings(QSettings.Format.IniFormat, QSettings.Scope.UserScope, "congviz", "congviz").fileName())


def _read_ini(path: Path) -> tuple[dict, str]:
    q = QSettings(str(path), QSettings.Format.IniFormat)
    if q.status() != QSettings.Status.NoError:
        return {}, f"{path}: unreadable settings file ignored (the defaults are used)"
    return {k: q.value(k) for k in q.allKeys()}, ""


def _read_back(path: Path) -> tuple[dict, str]:
    """Read ``path`` as it is on disk: through a copy under a new name, since Qt answers a file it
    has just written from its in-process cache."""
    import tempfile

    try:
        fd, copy = tempfile.mkstemp(prefix=f".{path.name}.check.", suffix=".ini", dir=path.parent)
    except OSError:  # a read-only folder: read it directly
        return _read_ini(path)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(path.read_bytes())
        return _read_ini(Path(copy))
    finally:
        os.unlink(copy)


def _plain(v):
    """A value as the ini gives it back (numbers and booleans come back as strings)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return str(v)
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


class SettingsStore:
    """``value``/``setValue``/``sync`` like ``QSettings`` (the subset the window uses), saved atomically."""

    def __init__(self, path):
        self.path = Path(path)
        self.problem = ""
        self._values: dict = {}
        if self.path.is_file():
            self._values, self.problem = _read_back(self.path)

    @classmethod
    def from_qsettings(cls, qsettings: QSettings) -> SettingsStore:
        """A store on ``qsettings``' ini file (the tests' isolated settings); ``qsettings`` itself is
        only re-read, never written."""
        return cls(qsettings.fileName())

    def value(self, key: str, default=None):
        return self._values.get(key, default)

    def setValue(self, key: str, value) -> None:  # noqa: N802 - QSettings' name
        self._values[key] = value

    def contains(self, key: str) -> bool:
        return key in self._values

    def allKeys(self) -> list[str]:  # noqa: N802 - QSettings' name
        return list(self._values)

    def sync(self) -> Path:
        """Write every value to :attr:`path` atomically; raises :class:`~congviz.core.atomic.OutputError`."""
        values = dict(self._values)

        def write(tmp: str) -> None:
            if not values:
                Path(tmp).write_text("[General]\n", encoding="utf-8")
                return
            q = QSettings(tmp, QSettings.Format.IniFormat)
            q.clear()
            for k, v in values.items():
                q.setValue(k, v)
            q.sync()
            if q.status() != QSettings.Status.NoError:
                raise OSError(f"Qt could not write the settings (status {int(q.status())})")
            del q
            back, problem = _read_back(Path(tmp))
            if problem or {k: _plain(v) for k, v in back.items()} != {k: _plain(v) for k, v in values.items()}:
                # a short write (full disk) that Qt did not report: the ini parses, cut short
                raise OSError("the settings written could not be read back (disk full?)")
            with open(tmp, "rb") as fh:  # on disk before the rename (a crash then keeps old or new)
                os.fsync(fh.fileno())

        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise output_error(self.path, exc) from None
        return atomic_write(self.path, write)
