"""Entry point of ``congviz view`` (and of ``congviz`` without arguments): :func:`run_app`.

``congviz view MESH --screenshot FILE.png [--show Q] [--lines KIND] [--size WxH]`` opens the
window, waits for the analysis (and the lines), saves a screenshot of the whole window and exits
0; bad input is one line on stderr and exit status 2 (no traceback). Screenshot runs neither read
nor write the user's saved settings, so scripted figures are reproducible.

``--inspect-face N`` selects face N in the inspector and zooms to it; ``--session FILE.json``
reopens a saved session (a changed mesh is a warning on stderr; with ``--screenshot`` the window
is saved once the session is fully restored).
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from congviz.core.analysis import AnalysisSettings
from congviz.core.atomic import OutputError
from congviz.core.io import SUPPORTED_EXTENSIONS

# Qt, the window and the scene are imported inside run_app and check_args: bad arguments are
# reported, and ``congviz --help`` answers, without loading Qt and VTK (~1 s).

EXIT_OK, EXIT_USAGE = 0, 2
#: How long ``--screenshot`` waits for the analysis before giving up (seconds).
SCREENSHOT_TIMEOUT = float(os.environ.get("CONGVIZ_SCREENSHOT_TIMEOUT", "600"))


class AppError(Exception):
    """Bad input to ``congviz view`` (printed as one line, exit status 2)."""


def parse_size(text: str) -> tuple[int, int]:
    w, sep, h = str(text).lower().partition("x")
    try:
        if not sep:
            raise ValueError
        size = int(w), int(h)
    except ValueError:
        raise AppError(f"--size: expected WxH (e.g. 1400x900), got {text!r}") from None
    if not (200 <= size[0] <= 8192 and 200 <= size[1] <= 8192):
        raise AppError(f"--size: width and height must be between 200 and 8192, got {text!r}")
    return size


def check_args(args) -> dict:
    """Validate the ``view`` arguments before any window opens; raises :class:`AppError`."""
    from congviz.scene.mesh import QUANTITIES

    out = {"size": parse_size(getattr(args, "size", None) or "1400x900")}
    show = getattr(args, "show", None) or "H"
    if show not in QUANTITIES:
        raise AppError(f"--show: unknown quantity {show!r} (choose {', '.join(QUANTITIES)})")
    out["show"] = show
    mesh = getattr(args, "mesh", None)
    if mesh:
        p = Path(mesh)
        if not p.exists():
            raise AppError(f"{p}: no such file")
        if p.is_dir():
            raise AppError(f"{p}: is a directory")
        if p.suffix.lower() not in SUPPORTED_EXTENSIONS:
            raise AppError(f"{p}: unknown mesh format {p.suffix or '(no extension)'}; supported: "
                           f"{', '.join(SUPPORTED_EXTENSIONS)}")
    face = getattr(args, "inspect_face", None)
    if face is not None and face < 0:
        raise AppError(f"--inspect-face: expected a face index >= 0, got {face}")
    session = getattr(args, "session", None)
    if session:
        if mesh:
            raise AppError("give either a mesh or --session (the session names its mesh)")
        from congviz.scene.session import SessionError, read_session, resolve_source

        try:
            out["session"] = read_session(session)
            resolve_source(out["session"], session)  # a missing mesh is an error before any window
        except SessionError as exc:
            raise AppError(str(exc)) from None
    shot = getattr(args, "screenshot", None)
    if shot:
        sp = Path(shot)
        if sp.suffix.lower() != ".png":
            raise AppError(f"{sp}: screenshots are PNG files (use a .png name)")
        parent = sp.parent if str(sp.parent) else Path(".")
        if not parent.is_dir():
            raise AppError(f"{sp}: folder {parent} does not exist")
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                                                 or os.environ.get("QT_QPA_PLATFORM")):
        raise AppError("no display (DISPLAY is not set): run under a desktop session or `xvfb-run congviz view ...`; "
                       "for headless figures use congviz.scene.render.render_analysis")
    return out


def _fail(message: str) -> int:
    print(f"congviz: error: {message}", file=sys.stderr)
    return EXIT_USAGE


def run_app(args) -> int:
    """Run the desktop app for the parsed ``congviz view`` arguments; returns the exit status."""
    try:
        opts = check_args(args)
    except AppError as exc:
        return _fail(str(exc))
    from qtpy.QtCore import Qt, QTimer
    from qtpy.QtWidgets import QApplication

    app = QApplication.instance() or QApplication([sys.argv[0] if sys.argv else "congviz"])
    app.setApplicationName("congviz")
    app.setOrganizationName("congviz")

    from congviz.app.window import MainWindow

    screenshot = getattr(args, "screenshot", None)
    status = {"code": EXIT_OK}

    def failed(message):
        if status.get("failed"):
            return
        status["failed"] = True
        status["code"] = _fail(message)
        # queued: a failure found before app.exec_() runs (e.g. while the session is applied)
        # must still end the loop once it starts, not be lost and leave the run hanging
        QTimer.singleShot(0, lambda: app.exit(status["code"]))

    if screenshot:  # errors are reported on stderr (exit 2), not in a dialog
        win = MainWindow(persist=False, error_handler=failed,
                         warning_handler=lambda message: None)  # report_warning already prints it
    else:
        win = MainWindow(persist=True)
    normality = getattr(args, "normality", None)
    if screenshot:
        win.settings_panel.set_settings(AnalysisSettings(normality=normality or 2))
    elif normality and normality != 2:
        win.settings_panel.set_settings(AnalysisSettings(**{**win.current_settings().to_dict(), "weights": {},
                                                            "normality": normality}))
    up = getattr(args, "up", None)
    if up:
        win.forced_up = up  # every mesh of this run opens with it, the file's own axis aside
    session = getattr(args, "session", None)
    if not session:
        win.set_quantity(opts["show"])
        if getattr(args, "lines", None):
            win.overlay_panel.set_lines_kind(args.lines)
    face = getattr(args, "inspect_face", None)
    if face is not None:
        state = {"face": face}

        def inspect(analysis):
            if state.get("face") is None or win.pending_session is not None:
                return
            if win.select_face(state.pop("face"), zoom=True):
                win.maybe_idle()

        win.analysisShown.connect(inspect, Qt.ConnectionType.QueuedConnection)  # after a session's own face

    from congviz.app.errors import install_exception_hook, uninstall_exception_hook

    if screenshot:
        win.resize(*opts["size"])

        # an unexpected error in a slot: one line on stderr and exit status 2, no dialog
        install_exception_hook(on_error=lambda line, details: failed(f"unexpected error: {line}"))

        def done():
            if win.analysis is None or win.busy:
                return
            if face is not None and win.selected_face != face:
                return
            if win.overlay_panel.lines_kind() and win.lines is None and not win.lines_error:
                return
            if win.lines_error:
                print(f"warning: lines: {win.lines_error}", file=sys.stderr)
            QTimer.singleShot(50, save)

        def save():
            if status.get("failed"):
                return
            try:
                win.files.save_window_screenshot(screenshot)
            except OutputError as exc:
                failed(str(exc))
                return
            QTimer.singleShot(0, lambda: app.exit(EXIT_OK))

        def timeout():
            failed(f"the analysis did not finish within {SCREENSHOT_TIMEOUT:g} s")

        win.idle.connect(done)
        QTimer.singleShot(int(SCREENSHOT_TIMEOUT * 1000), timeout)
    else:
        install_exception_hook()  # an error in a slot: a dialog, logged; the window goes on

    win.show()
    try:
        if session:
            win.files.open_session(session)
        elif getattr(args, "mesh", None):
            win.open_path(args.mesh)
        else:
            win.open_initial()
    except Exception:  # noqa: BLE001 - as in a slot: the hook reports it, the loop still runs
        sys.excepthook(*sys.exc_info())
    try:
        code = app.exec()
    finally:
        uninstall_exception_hook()
    if win.isVisible():
        win.close()
    return status["code"] if screenshot else int(code)
