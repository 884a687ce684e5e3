"""Exception safety of the app: a global exception hook that never lets one error kill the window.

PyQt aborts the process (SIGABRT) when an exception escapes a slot and ``sys.excepthook`` is
Python's default. :func:`install_exception_hook` replaces the hook: the error is logged (with its
traceback) to the log file (:func:`log_path`: ``$CONGVIZ_LOG``, else the user's cache folder) and
to stderr, shown in an :class:`ErrorDialog` (one line, the details on demand and a "Copy details"
button; non-modal, one dialog at a time, later errors are added to it), and every open main window
is asked to go back to its last good state (``MainWindow.recover_from_error``). The event loop
goes on.

``install_exception_hook(on_error=...)`` replaces the dialog (``congviz view --screenshot``
prints one line on stderr and exits with status 2 instead).
"""

from __future__ import annotations

import logging
import logging.handlers
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from qtpy.QtCore import Qt
from qtpy.QtGui import QFontDatabase
from qtpy.QtWidgets import (
    QApplication,
    QDialog,
    QHBoxLayout,
    QLabel,
    QPlainTextEdit,
    QPushButton,
    QStyle,
    QVBoxLayout,
)

LOGGER = logging.getLogger("congviz")
#: At most this many dialogs' worth of errors are kept in one dialog (a loop raising in every paint
#: event must not grow the dialog without end; everything is still logged).
MAX_DETAILS = 20


def log_path() -> Path:
    """Where unexpected errors are logged: ``$CONGVIZ_LOG``, else ``$XDG_CACHE_HOME/congviz/congviz.log``."""
    env = os.environ.get("CONGVIZ_LOG")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "congviz" / "congviz.log"


#: The log is rotated when it would grow past this size: ``congviz.log`` → ``congviz.log.1`` … ``.3``.
LOG_MAX_BYTES = 1 << 20
LOG_BACKUPS = 3


class AppendLogHandler(logging.handlers.RotatingFileHandler):
    """A rotating log whose every record is one ``write`` on an ``O_APPEND`` descriptor: two apps
    logging at once, or a crash in the middle, never interleave or tear records (a record is in
    the file whole or not at all, up to the OS's atomic append size). A torn last line of an old
    log (a power cut) does not run into the next record: it starts on a new line."""

    def __init__(self, path, max_bytes: int = LOG_MAX_BYTES, backups: int = LOG_BACKUPS):
        super().__init__(path, maxBytes=max_bytes, backupCount=backups, encoding="utf-8", delay=True)

    def emit(self, record) -> None:
        try:
            data = (self.format(record) + "\n").encode("utf-8", "replace")
            if self.shouldRollover(record):
                self.doRollover()
            fd = os.open(self.baseFilename, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            try:
                size = os.fstat(fd).st_size
                if size:
                    with open(self.baseFilename, "rb") as fh:
                        fh.seek(size - 1)
                        if fh.read(1) != b"\n":
                            data = b"\n" + data
                os.write(fd, data)
            finally:
                os.close(fd)
        except Exception:  # noqa: BLE001 - logging must never raise into the app
            self.handleError(record)

    def shouldRollover(self, record) -> bool:  # noqa: N802 - logging's name
        try:
            size = os.path.getsize(self.baseFilename)
        except OSError:
            return False
        return self.maxBytes > 0 and size + len(self.format(record)) + 1 > self.maxBytes

    def doRollover(self) -> None:  # noqa: N802 - logging's name
        if self.stream:
            self.stream.close()
            self.stream = None
        for i in range(self.backupCount - 1, 0, -1):
            src, dst = f"{self.baseFilename}.{i}", f"{self.baseFilename}.{i + 1}"
            if os.path.exists(src):
                os.replace(src, dst)
        if os.path.exists(self.baseFilename):
            os.replace(self.baseFilename, f"{self.baseFilename}.1")


def _ensure_log_handler() -> Path | None:
    path = log_path()
    for h in LOGGER.handlers:
        if isinstance(h, logging.FileHandler) and Path(h.baseFilename) == path.resolve():
            return path
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = AppendLogHandler(path)
    except OSError:
        return None
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    LOGGER.addHandler(handler)
    LOGGER.setLevel(logging.INFO)
    return path


def summary(exc: BaseException) -> str:
    """One line for the user: the error type and the first line of its message."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text else type(exc).__name__


class ErrorDialog(QDialog):
    """The error dialog: a one-line summary, the traceback on demand, "Copy details" and "Close"."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setWindowTitle("congviz: unexpected error")
        self.setObjectName("congvizErrorDialog")
        self.setAttribute(Qt.WA_DeleteOnClose, False)
        self.count = 0
        self._details: list[str] = []
        icon = QLabel()
        icon.setPixmap(self.style().standardIcon(QStyle.SP_MessageBoxCritical).pixmap(40, 40))
        self.message = QLabel()
        self.message.setWordWrap(True)
        self.message.setTextInteractionFlags(Qt.TextSelectableByMouse)
        self.message.setMinimumWidth(420)
        self.details = QPlainTextEdit()
        self.details.setReadOnly(True)
        self.details.setLineWrapMode(QPlainTextEdit.NoWrap)
        self.details.setFont(QFontDatabase.systemFont(QFontDatabase.FixedFont))
        self.details.setVisible(False)
        self.details.setMinimumHeight(220)
        self.details.setMinimumWidth(600)
        self.copy_button = QPushButton("Copy details")
        self.copy_button.clicked.connect(self.copy_details)
        self.toggle_button = QPushButton("Show details")
        self.toggle_button.clicked.connect(self._toggle)
        self.close_button = QPushButton("Close")
        self.close_button.setDefault(True)
        self.close_button.clicked.connect(self.accept)
        top = QHBoxLayout()
        top.addWidget(icon, 0, Qt.AlignTop)
        top.addWidget(self.message, 1)
        buttons = QHBoxLayout()
        buttons.addWidget(self.toggle_button)
        buttons.addWidget(self.copy_button)
        buttons.addStretch(1)
        buttons.addWidget(self.close_button)
        lay = QVBoxLayout(self)
        lay.addLayout(top)
        lay.addWidget(self.details, 1)
        lay.addLayout(buttons)

    def add_error(self, line: str, details: str, log: Path | None) -> None:
        self.count += 1
        if len(self._details) < MAX_DETAILS:
            self._details.append(details)
        more = "" if self.count == 1 else f"<br>({self.count} errors since this dialog opened; all are logged.)"
        where = f"Details were written to {log}." if log is not None else "Details are below."
        self.message.setText(
            f"<b>Something went wrong:</b> {_html(line)}<br><br>The app keeps running and what you had on "
            f"screen is kept. {_html(where)}<br>Please report it with the details (Copy details).{more}")
        self.details.setPlainText("\n".join(self._details))

    def details_text(self) -> str:
        return "\n".join(self._details)

    def copy_details(self) -> str:
        text = self.details_text()
        QApplication.clipboard().setText(text)
        self.copy_button.setText("Copied")
        return text

    def _toggle(self) -> None:
        show = not self.details.isVisible()
        self.details.setVisible(show)
        self.toggle_button.setText("Hide details" if show else "Show details")
        self.adjustSize()

    def done(self, r):  # a closed dialog starts afresh next time
        super().done(r)
        self.count = 0
        self._details = []
        self.copy_button.setText("Copy details")


def _html(text: str) -> str:
    return str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


class ExceptionHook:
    """The installed hook (``sys.excepthook``); see the module docstring."""

    def __init__(self, on_error: Callable[[str, str], None] | None = None):
        self.on_error = on_error
        self.dialog: ErrorDialog | None = None
        self.errors: list[str] = []  # one line per error, for tests and the monkey script
        self._inside = False
        self.previous = sys.excepthook

    def __call__(self, exc_type, exc, tb) -> None:
        if issubclass(exc_type, KeyboardInterrupt):
            app = QApplication.instance()
            if app is not None:
                app.exit(130)
            return
        details = "".join(traceback.format_exception(exc_type, exc, tb))
        line = summary(exc)
        self.errors.append(line)
        log = _ensure_log_handler()
        LOGGER.error("unexpected error: %s\n%s", line, details)
        print(f"congviz: unexpected error: {line} (details in {log or 'the dialog'})", file=sys.stderr)
        if self._inside:  # an error while handling an error: logged, nothing more
            return
        self._inside = True
        try:
            self._recover()
            if self.on_error is not None:
                self.on_error(line, details)
            else:
                self._show(line, details, log)
        except Exception:  # noqa: BLE001 - the hook itself must never raise
            LOGGER.error("error in the exception hook:\n%s", traceback.format_exc())
        finally:
            self._inside = False

    @staticmethod
    def _recover() -> None:
        app = QApplication.instance()
        if app is None:
            return
        for w in app.topLevelWidgets():
            recover = getattr(w, "recover_from_error", None)
            if callable(recover):
                try:
                    recover()
                except Exception:  # noqa: BLE001 - logged; the app goes on
                    LOGGER.error("recovery failed:\n%s", traceback.format_exc())

    def _show(self, line: str, details: str, log: Path | None) -> None:
        if QApplication.instance() is None:
            return
        if self.dialog is None:
            parent = next((w for w in QApplication.topLevelWidgets() if hasattr(w, "recover_from_error")), None)
            self.dialog = ErrorDialog(parent)
        self.dialog.add_error(line, details, log)
        if not self.dialog.isVisible():
            self.dialog.show()  # non-modal: the event loop goes on, nothing waits on the dialog
        self.dialog.raise_()


_HOOK: ExceptionHook | None = None


def install_exception_hook(on_error: Callable[[str, str], None] | None = None) -> ExceptionHook:
    """Install (or re-configure) the global hook; returns it."""
    global _HOOK
    if _HOOK is None or sys.excepthook is not _HOOK:
        _HOOK = ExceptionHook(on_error)
        sys.excepthook = _HOOK
    else:
        _HOOK.on_error = on_error
    return _HOOK


def uninstall_exception_hook() -> None:
    global _HOOK
    if _HOOK is not None and sys.excepthook is _HOOK:
        sys.excepthook = _HOOK.previous
    _HOOK = None
