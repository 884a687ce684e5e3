"""The app's saved settings (recent meshes, panels, window geometry, the up axis chosen per file): an
ini file written atomically, and :class:`WindowPreferences`, what the main window keeps in it.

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

import json
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from qtpy.QtCore import QSettings

from congviz.app.errors import LOGGER
from congviz.core.analysis import AnalysisError, AnalysisSettings
from congviz.core.atomic import atomic_write, output_error
from congviz.scene.mesh import QUANTITIES
from congviz.scene.up import UP_AXES

#: Entries of File ▸ Open Recent.
MAX_RECENT = 10
#: Files whose up axis (View ▸ Up axis) is remembered; the oldest choices are dropped first.
MAX_UP_CHOICES = 500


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


class WindowPreferences:
    """What the main window ``win`` keeps in its :class:`SettingsStore` ``store`` (``win.prefs``): the
    analysis settings, quantity, colour maps, overlays and layout (restored when the window opens,
    saved when it closes), the recent meshes and the up axis the user chose for each file (written
    at once, so a crash keeps them). ``persist=False``: nothing is read or written."""

    def __init__(self, win, store, persist: bool = True):
        self.win = win
        self.store = store
        self.persist = persist
        self._recent: list[str] | None = None

    def sync(self) -> None:
        """Write the saved settings now (atomically); a failure is a status-bar message, not an error."""
        try:
            self.store.sync()
        except OSError as exc:
            self.win.statusBar().showMessage(f"settings not saved: {exc}", 8000)

    # ------------------------------------------------------------------ recent meshes
    def recent(self) -> list[str]:
        """File ▸ Open Recent, newest first."""
        if self._recent is None:
            value = self.store.value("recent", []) if self.persist else []
            if isinstance(value, str):
                value = [value]
            self._recent = [str(v) for v in (value or [])]
        return list(self._recent)

    def add_recent(self, path: str) -> None:
        """``path`` to the top of Recent and as the mesh ``congviz`` opens next time."""
        recent = [p for p in self.recent() if p != path]
        recent.insert(0, path)
        self._recent = recent[:MAX_RECENT]
        if self.persist:
            self.store.setValue("recent", self._recent)
            self.store.setValue("last_mesh", path)
            self.sync()  # Recent survives a crash of the app
        self.update_recent_menu()

    def update_recent_menu(self) -> None:
        menu = self.win.recent_menu
        menu.clear()
        recent = self.recent()
        for p in recent:
            menu.addAction(p, lambda p=p: self.win.open_path(p))
        menu.setEnabled(bool(recent))

    def last_mesh(self) -> str:
        """The mesh open when the app last closed (``""``: none, or not persistent)."""
        return str(self.store.value("last_mesh", "") or "") if self.persist else ""

    # ------------------------------------------------------------------ the up axis per file
    def _up_choices(self) -> dict[str, str]:
        try:
            choices = json.loads(str(self.store.value("up_axes", "{}")))
        except ValueError:
            return {}
        if not isinstance(choices, dict):
            return {}
        return {str(k): str(v) for k, v in choices.items() if v in UP_AXES}

    def up_choice(self, path) -> str | None:
        """The up axis the user chose for the file ``path`` (View ▸ Up axis), or ``None``."""
        return self._up_choices().get(str(path)) if self.persist and path else None

    def remember_up(self, path, axis: str) -> None:
        """Remember ``axis`` for the file ``path`` (the newest choice last; the oldest dropped beyond
        :data:`MAX_UP_CHOICES`)."""
        if not self.persist or not path or axis not in UP_AXES:
            return
        choices = self._up_choices()
        choices.pop(str(path), None)
        choices[str(path)] = axis
        while len(choices) > MAX_UP_CHOICES:
            choices.pop(next(iter(choices)))
        self.store.setValue("up_axes", json.dumps(choices))
        self.sync()

    # ------------------------------------------------------------------ the window's state
    def restore(self) -> None:
        """The saved analysis settings, quantity, colour maps, overlays and dock layout into the window."""
        q, win = self.store, self.win
        try:
            s = AnalysisSettings.from_dict(json.loads(str(q.value("analysis_settings", "{}"))))
            win.settings_panel.set_settings(replace(s, move_vertices=False))
        except (AnalysisError, ValueError, TypeError):
            pass
        quantity = str(q.value("quantity", "H"))
        if quantity in QUANTITIES:
            win.display_panel.set_quantity(quantity)
        try:
            win.colours.cmaps = {k: str(v) for k, v in json.loads(str(q.value("cmaps", "{}"))).items()}
        except (ValueError, AttributeError):
            win.colours.cmaps = {}
        op = win.overlay_panel
        for name in ("edges", "normals", "crosses"):
            getattr(op, name).setChecked(str(q.value(f"overlay_{name}", "false")).lower() == "true")
        op.set_lines_kind(str(q.value("lines", "")))
        if q.value("state") is not None:
            win.restoreState(q.value("state"))

    def save(self) -> None:
        """The window's settings to the store, written atomically (closing: a failure is a warning on
        stderr and in the log, and the old settings file is intact)."""
        q, win = self.store, self.win
        try:
            q.setValue("analysis_settings", json.dumps(win.current_settings().to_dict()))
        except AnalysisError:
            pass
        q.setValue("quantity", win.quantity())
        q.setValue("cmaps", json.dumps(win.colours.cmaps))
        op = win.overlay_panel
        for name in ("edges", "normals", "crosses"):
            q.setValue(f"overlay_{name}", "true" if getattr(op, name).isChecked() else "false")
        q.setValue("lines", op.lines_kind())
        q.setValue("geometry", win.saveGeometry())
        q.setValue("state", win.saveState())
        try:
            q.sync()
        except OSError as exc:  # closing: no dialog
            print(f"warning: settings not saved: {exc}", file=sys.stderr)
            LOGGER.warning("settings not saved: %s", exc)
