"""Smoke test of the app on the binding named by ``QT_API`` (run in a subprocess by test_qt_bindings.py:
PyQt5 and PySide6 cannot share one process).

``python qt_smoke.py MESH FACE OUT.png`` opens MESH in a real window, waits for the analysis, inspects
FACE (zoomed), saves a screenshot of the window and prints one JSON line of what it saw.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path


def main(mesh: str, face: int, out: str) -> int:
    import qtpy
    from qtpy.QtCore import QSettings
    from qtpy.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(["congviz-smoke"])
    from congviz.app.window import MainWindow

    errors: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        win = MainWindow(qsettings=QSettings(str(Path(tmp) / "smoke.ini"), QSettings.Format.IniFormat),
                         persist=False, error_handler=errors.append)  # a dialog would block; none expected
        win.resize(1200, 800)
        win.show()
        win.open_path(mesh)

        def wait(cond, timeout=120.0):
            t0 = time.monotonic()
            while not cond():
                if errors or time.monotonic() - t0 > timeout:
                    return False
                app.processEvents()
                time.sleep(0.01)
            return True

        analysed = wait(lambda: win.analysis is not None and not win.busy)
        inspected = analysed and win.select_face(face, zoom=True)
        for _ in range(20):  # let the inspector and the zoomed view paint
            app.processEvents()
            time.sleep(0.01)
        shot = bool(inspected) and win.files.save_window_screenshot(out)
        a = win.analysis
        report = {
            "api": qtpy.API_NAME,
            "qt": qtpy.QT_VERSION,
            "bindings_loaded": sorted(m for m in ("PyQt5", "PyQt6", "PySide2", "PySide6") if m in sys.modules),
            "errors": errors,
            "analysed": bool(analysed),
            "n_faces": None if a is None else int(a.mesh.n_faces),
            "H": None if a is None else [float(x) for x in a.H],
            "inspected": bool(inspected),
            "selected_face": win.selected_face,
            "inspector_H": win.inspector_panel.text("H") if inspected else None,
            "report_H": float(win.report.values["H"]) if inspected else None,
            "window_size": [win.width(), win.height()],
            "screenshot": bool(shot),
        }
        win.close()
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], int(sys.argv[2]), sys.argv[3]))
