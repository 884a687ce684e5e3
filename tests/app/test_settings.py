"""The saved settings and the error log survive failures: the settings ini is replaced
atomically (a full disk or a crash leaves the old file), the log is append-only and rotated."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import textwrap

import pytest
from faults import assert_untouched


def _store(path):
    from congviz.app.settings import SettingsStore

    return SettingsStore(path)


def test_settings_roundtrip_replaces_the_file(tmp_path):
    from qtpy.QtCore import QByteArray

    p = tmp_path / "congviz.ini"
    s = _store(p)
    s.setValue("recent", ["/a/b.obj", "/c d/é.ply"])
    s.setValue("geometry", QByteArray(b"\x00\x01binary\xff"))
    s.setValue("quantity", "K")
    s.sync()
    inode = os.stat(p).st_ino
    back = _store(p)
    assert back.value("recent") == ["/a/b.obj", "/c d/é.ply"] and back.value("quantity") == "K"
    assert bytes(back.value("geometry")) == b"\x00\x01binary\xff" and not back.problem
    back.setValue("quantity", "H")
    back.sync()
    assert os.stat(p).st_ino != inode  # renamed over, not rewritten in place
    assert _store(p).value("quantity") == "H"
    assert sorted(os.listdir(tmp_path)) == ["congviz.ini"]  # no temporary file left


@pytest.mark.parametrize("kind", ["EACCES", "EXDEV"])
def test_settings_write_failure_keeps_the_old_file(tmp_path, write_fault, kind):
    from congviz.core.atomic import OutputError

    p = tmp_path / "congviz.ini"
    s = _store(p)
    s.setValue("last_mesh", "/old.obj")
    s.sync()
    old = p.read_bytes()
    s.setValue("last_mesh", "/new.obj")
    name = write_fault.inject(kind)
    with pytest.raises(OutputError, match=f"congviz.ini: cannot write: .*{name}"):
        s.sync()
    assert_untouched(tmp_path, p, old)


def test_settings_on_a_full_disk_keep_the_old_file(tmp_path):
    """A real short write (RLIMIT_FSIZE, as on a full disk): Qt's own QSettings.sync() leaves a
    truncated file and reports no error; the store refuses to rename and the old file stays."""
    p = tmp_path / "congviz.ini"
    s = _store(p)
    s.setValue("recent", ["x" * 5000])
    s.sync()
    old = p.read_bytes()
    child = textwrap.dedent(f"""
        import resource, signal, sys
        from qtpy.QtCore import QCoreApplication
        app = QCoreApplication([])
        from congviz.app.settings import SettingsStore
        from congviz.core.atomic import OutputError
        s = SettingsStore({str(p)!r})
        s.setValue("recent", ["y" * 9000])
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2000, 2000))
        try:
            s.sync()
        except OutputError as exc:
            print("refused:", exc)
            sys.exit(3)
    """)
    r = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=60,
                       env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    assert r.returncode == 3, r.stdout + r.stderr
    assert "congviz.ini: cannot write" in r.stdout
    assert_untouched(tmp_path, p, old)


def test_unreadable_settings_are_ignored_and_replaced(qtbot, tmp_path, dialogs):
    from qtpy.QtCore import QSettings

    from congviz.app.window import MainWindow

    p = tmp_path / "congviz.ini"
    p.write_bytes(b"[General\nquantity=\x00\xff\xfe[[[\n")
    win = MainWindow(qsettings=QSettings(str(p), QSettings.Format.IniFormat))
    qtbot.addWidget(win)
    assert "unreadable settings file ignored" in win.qsettings.problem
    assert win.quantity() == "H"  # the defaults
    win.set_quantity("K")
    win.close()
    back = _store(p)
    assert not back.problem and back.value("quantity") == "K"


def test_log_is_appended_whole_and_rotated(tmp_path):
    from congviz.app.errors import AppendLogHandler

    path = tmp_path / "congviz.log"
    path.write_bytes(b"2026 ERROR a torn last line without newl")  # an earlier crash mid-write
    log = logging.getLogger("congviz.test_log")
    log.propagate = False
    h = AppendLogHandler(path, max_bytes=4000, backups=2)
    h.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    log.addHandler(h)
    try:
        log.error("first\ntraceback line")
        lines = path.read_text().splitlines()
        assert lines[0].endswith("newl") and lines[1] == "ERROR first" and lines[2] == "traceback line"
        for i in range(200):
            log.error("record %03d %s", i, "x" * 40)
    finally:
        log.removeHandler(h)
        h.close()
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["congviz.log", "congviz.log.1", "congviz.log.2"]  # at most 2 backups
    assert all(f.stat().st_size <= 4000 for f in tmp_path.iterdir())
    last = path.read_text().splitlines()
    assert last[-1] == "ERROR record 199 " + "x" * 40
    records = [ln for f in ("congviz.log.2", "congviz.log.1", "congviz.log") for ln in
               (tmp_path / f).read_text().splitlines()]
    nums = [int(r.split()[2]) for r in records if r.startswith("ERROR record")]
    assert nums == list(range(nums[0], 200))  # whole records, in order, none torn across files
