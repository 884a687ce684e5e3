"""Monkey test of the desktop app: random UI actions for a set time, invariants checked after each.

    xvfb-run -a -s "-screen 0 1920x1200x24" python tests/monkey.py --minutes 5 [--seed N]

Actions (weighted at random from ``--seed``): open a mesh (good ones, a garbage file, a missing
file, the hostile files of ``tests/monkey_files.py``: zeros, lying headers, huge coordinates, pipes,
folders, symlink loops), change analysis settings (normality, normals, method, iterations, μ, free boundary),
switch quantity / colour map / symmetric, type colour ranges (also absurd ones), auto range and
lock, overlays (edges, normals, crosses, offset, t), principal/asymptotic lines and their
density, select faces (also out of range), move λ, toggle diagnostics, zoom, standard views,
compare mode and its variants, save results (.npz/.ply), export a screenshot, export lines,
save a session and reopen it, every writer sometimes under an injected disk-full failure,
cancel, and waits of 0–400 ms between actions (so many actions land while a job runs).

Invariants after every action: no exception reached the exception hook; no temporary file left
in the output folder and every output file either complete (it loads) or the previous version
(after an injected failure the old file is byte-identical); and whenever the window is idle the
display matches the settings (the analysis on screen was computed with the panel's settings,
the surface shows the selected quantity with the range the window says it shows, the lines on
screen are of the chosen kind). The app must become idle within ``--idle-timeout`` seconds of a
"settle" action. A failure prints the seed and the action number; ``--seed N`` replays the same
sequence of actions (timing-dependent interleavings may differ).

Report: actions, actions per minute, dialogs shown (expected: bad files, injected failures),
and the failures (none expected).
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import random
import sys
import tempfile
import time
import traceback
from pathlib import Path


class MonkeyFailure(AssertionError):
    pass


def _write_obj(path: Path, mesh) -> str:
    with open(path, "w") as fh:
        fh.write("".join(f"v {a:.17g} {b:.17g} {c:.17g}\n" for a, b, c in mesh.vertices))
        fh.write("".join(f"f {i} {j} {k}\n" for i, j, k in mesh.faces + 1))
    return str(path)


def make_meshes(folder: Path) -> list[str]:
    """Small meshes of every kind (closed, open, saddle, flat), a garbage file and a missing one."""
    from congviz.core.mesh import TriMesh
    from congviz.core.surfaces import cylinder_mesh, icosphere_mesh, saddle_mesh, torus_mesh

    folder.mkdir(parents=True, exist_ok=True)
    import numpy as np

    g = np.linspace(0, 1, 12)
    x, y = np.meshgrid(g, g)
    v = np.c_[x.ravel(), y.ravel(), 0.3 * x.ravel() + 0.2 * y.ravel()]  # a tilted plane
    idx = np.arange(144).reshape(12, 12)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    plane = TriMesh(v, np.r_[np.c_[a, b, d], np.c_[a, d, c]])
    out = [
        _write_obj(folder / "torus.obj", torus_mesh(32, 16)),
        _write_obj(folder / "sphere.obj", icosphere_mesh(2)),
        _write_obj(folder / "cylinder.obj", cylinder_mesh(24, 8)),
        _write_obj(folder / "saddle.obj", saddle_mesh(12)),
        _write_obj(folder / "plane.obj", plane),
    ]
    (folder / "garbage.obj").write_text("this is not a mesh\n")
    out += [str(folder / "garbage.obj"), str(folder / "missing.obj")]
    out += [str(p) for p in hostile_meshes(folder / "hostile")]
    return out


#: The hostile files of ``tests/monkey_files.py`` the app opens too (each must give one error dialog,
#: or open with a warning: the strips).
HOSTILE = ("zeros.ply", "zeros.stl", "claims.ply", "short.stl", "prose.off", "scaled_1e155.obj", "max.obj",
           "nan.obj", "pipe.obj", "folder.obj", "loop.obj", "strips.ply", "empty.obj")


def hostile_meshes(folder: Path) -> list[Path]:
    """:data:`HOSTILE` made by ``monkey_files.hostile_files``."""
    from monkey_files import hostile_files  # beside this file in tests/ (on the path of the tests and of a run)

    files = hostile_files(folder)
    return [files[n] for n in HOSTILE]


class Monkey:
    """Drives one :class:`~congviz.app.window.MainWindow` with random actions (see the module docstring)."""

    def __init__(self, win, workdir: Path, seed: int, wait, idle_timeout: float = 60.0, log=None):
        self.win = win
        self.rng = random.Random(seed)
        self.seed = seed
        self.wait = wait  # wait(ms): process events for ms milliseconds
        self.idle_timeout = idle_timeout
        self.meshes = make_meshes(workdir / "meshes")
        self.out = workdir / "out"
        self.out.mkdir(parents=True, exist_ok=True)
        self.dialogs: list[str] = []
        self.errors: list[str] = []
        self.actions = 0
        self.history: list[str] = []
        self.log = log
        self._expected: dict[str, bytes | None] = {}  # file -> content it must still have (after a failure)
        self._fault = None
        self.counts: dict[str, int] = {}

    # ------------------------------------------------------------------ setup
    def install(self, set_attr=setattr) -> None:
        """Non-blocking dialogs (recorded) and the exception hook (recording errors); ``set_attr``
        may be pytest's ``monkeypatch.setattr`` (undone after the test)."""
        from qtpy.QtWidgets import QMessageBox

        from congviz.app.errors import install_exception_hook

        def capture(parent, title, text, *args, **kwargs):
            self.dialogs.append(str(text))
            return QMessageBox.Ok

        for name in ("critical", "warning", "information"):
            set_attr(QMessageBox, name, staticmethod(capture))
        install_exception_hook(on_error=lambda line, details: self.errors.append(details))

    # ------------------------------------------------------------------ actions
    def actions_table(self):
        return [
            (6, "open", self.a_open), (8, "settings", self.a_settings), (8, "quantity", self.a_quantity),
            (5, "range", self.a_range), (5, "overlays", self.a_overlays), (5, "lines", self.a_lines),
            (6, "inspect", self.a_inspect), (2, "compare", self.a_compare), (3, "camera", self.a_camera),
            (4, "save", self.a_save), (2, "session", self.a_session), (4, "cancel", self.a_cancel),
            (3, "settle", self.a_settle),
        ]

    def a_open(self):
        self.win.open_path(self.rng.choice(self.meshes))

    def a_settings(self):
        sp = self.win.settings_panel
        r = self.rng
        choice = r.randrange(7)
        if choice == 0:
            sp.normality.setCurrentIndex(r.randrange(sp.normality.count()))
        elif choice == 1:
            sp.normals.setCurrentIndex(r.randrange(sp.normals.count()))
        elif choice == 2:
            sp.method.setCurrentIndex(r.randrange(sp.method.count()))
        elif choice == 3:
            sp.max_iterations.setValue(r.choice([1, 2, 5, 10, 30]))
        elif choice == 4:
            sp.regularization.setText(r.choice(["0", "1e-3", "0.1", "1e12", "abc", ""]))
            sp.regularization.editingFinished.emit()
        elif choice == 5:
            sp.free_boundary.setChecked(not sp.free_boundary.isChecked())
        else:
            self.win.run()

    def a_quantity(self):
        from congviz.scene.mesh import QUANTITIES

        r, dp = self.rng, self.win.display_panel
        c = r.randrange(3)
        if c == 0:
            self.win.set_quantity(r.choice(QUANTITIES))
        elif c == 1:
            dp.cmap.setCurrentIndex(r.randrange(dp.cmap.count()))
        else:
            dp.symmetric.setChecked(not dp.symmetric.isChecked())

    def a_range(self):
        r, dp = self.rng, self.win.display_panel
        c = r.randrange(4)
        if c == 0:
            if r.random() < 0.3:  # absurd input
                lo = r.choice(["-1e308", "1e-300", "nan", "x", "0"])
                hi = r.choice(["1e308", "inf", "0", ""])
            else:
                lo, hi = (f"{x:.3g}" for x in sorted((r.uniform(-3, 1), r.uniform(1.01, 3))))
            dp.lo.setText(lo)
            dp.hi.setText(hi)
            dp._typed()
        elif c == 1:
            self.win.auto_range()
        elif c == 2:
            self.win.set_lock(not dp.lock.isChecked())
        else:
            a, b = sorted((r.uniform(-2, 2), r.uniform(-2, 2)))
            self.win._range_dragged(a, b)
            dp.histogram.rangeCommitted.emit(a, b)

    def a_overlays(self):
        op, r = self.win.overlay_panel, self.rng
        w = r.choice([op.edges, op.normals, op.crosses, op.offset, None])
        if w is None:
            op.t_slider.setValue(r.randint(-op.SLIDER, op.SLIDER))
        else:
            w.setChecked(not w.isChecked())

    def a_lines(self):
        op, r = self.win.overlay_panel, self.rng
        if r.random() < 0.3:
            op.density.setValue(r.choice([5, 10, 30, 60]))
        else:
            op.set_lines_kind(r.choice(["", "principal", "asymptotic"]))

    def a_inspect(self):
        win, r = self.win, self.rng
        c = r.randrange(4)
        n = win.analysis.mesh.n_faces if win.analysis is not None else 10
        if c == 0:
            win.select_face(r.choice([r.randrange(max(n, 1)), n + 5, None]))
        elif c == 1:
            win.inspector_panel.lam_slider.setValue(r.randint(-1000, 1000))
        elif c == 2:
            boxes = list(win.inspector_panel.checks.values())
            b = r.choice(boxes)
            b.setChecked(not b.isChecked())
        else:
            win.zoom_to_face()

    def a_compare(self):
        win = self.win
        if self.rng.random() < 0.3 and win.compare_page is not None:
            boxes = [b for b in getattr(win.compare_page.chooser, "boxes", {}).values() if b.isEnabled()]  # as a user
            if boxes:
                b = self.rng.choice(boxes)
                b.setChecked(not b.isChecked())
                return
        win.set_compare_mode(not win.compare_mode)

    def a_camera(self):
        from congviz.app.viewport import VIEWS

        self.win.camera.standard_view(self.rng.choice([n for n, _ in VIEWS]))

    def _with_fault(self, target: Path, write) -> None:
        """Run ``write(target)``; with probability 1/3 under an injected disk-full failure, after
        which ``target`` must be exactly what it was."""
        import congviz.core.atomic as atomic

        fail = self.rng.random() < 1 / 3
        before = target.read_bytes() if target.exists() else None
        real = atomic._os_write
        if fail:
            def full(fd, data):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

            atomic._os_write = full
        try:
            write(target)
        except Exception as exc:  # noqa: BLE001 - writers report through dialogs; OutputError here is fine
            from congviz.core.atomic import OutputError

            if not isinstance(exc, OutputError):
                raise
        finally:
            atomic._os_write = real
        if fail:
            self._expected[str(target)] = before

    def a_save(self):
        win, r = self.win, self.rng
        c = r.randrange(4)
        if c == 0:
            self._with_fault(self.out / r.choice(["r.npz", "r.ply"]), win.files.save_results)
        elif c == 1:
            self._with_fault(self.out / "shot.png", lambda p: win.files.export_screenshot(p, (160, 120)))
        elif c == 2:
            self._with_fault(self.out / "lines.vtp", win.files.export_lines)
        else:
            self._with_fault(self.out / "window.png", win.files.save_window_screenshot)

    def a_session(self):
        p = self.out / "s.congviz.json"
        if p.exists() and self.rng.random() < 0.5:
            self.win.files.open_session(p)
        elif self.win.source is not None:
            self._with_fault(p, self.win.files.save_session)

    def a_cancel(self):
        self.win.cancel()

    def a_settle(self):
        t_end = time.perf_counter() + self.idle_timeout
        while self.win.busy:
            if time.perf_counter() > t_end:
                raise MonkeyFailure(f"not idle {self.idle_timeout:g} s after the last action")
            self.wait(20)

    # ------------------------------------------------------------------ invariants
    def check(self) -> None:
        if self.errors:
            raise MonkeyFailure("exception in a slot:\n" + self.errors[-1])
        self._check_files()
        if not self.win.busy:
            self._check_display()

    def _check_files(self) -> None:
        import numpy as np

        for p in self.out.iterdir():
            if p.name.startswith("."):
                raise MonkeyFailure(f"temporary file left behind: {p.name}")
        for name, content in list(self._expected.items()):
            p = Path(name)
            now = p.read_bytes() if p.exists() else None
            if now != content:
                raise MonkeyFailure(f"{p.name} changed although its write failed")
            del self._expected[name]
        for p in self.out.iterdir():
            suffix = p.suffix.lower()
            try:
                if suffix == ".npz":
                    with np.load(p, allow_pickle=False) as d:
                        d["H"].sum()
                elif suffix == ".png":
                    if not p.read_bytes().startswith(b"\x89PNG\r\n\x1a\n") or b"IEND" not in p.read_bytes()[-32:]:
                        raise ValueError("not a complete PNG")
                elif suffix == ".json":
                    json.loads(p.read_text())
                elif suffix == ".ply":
                    if not p.read_bytes().startswith(b"ply"):
                        raise ValueError("not a PLY")
                elif suffix == ".vtp":
                    if not p.read_bytes().rstrip().endswith(b"</VTKFile>"):
                        raise ValueError("not a complete VTK file")
            except Exception as exc:  # noqa: BLE001
                raise MonkeyFailure(f"{p.name} is not a complete file: {exc}") from None

    def _check_display(self) -> None:
        from congviz.core.analysis import AnalysisError
        from congviz.scene.mesh import SURFACE_NAME

        win = self.win
        a = win.analysis
        if a is None or win.source is None or win.compare_mode:
            return
        try:
            settings = win.current_settings()
        except AnalysisError:
            return  # an invalid value typed in the panel: nothing runs, the old result stays
        if win.jobs.cached((win.source.key, settings)) is not a and a.settings != settings:
            raise MonkeyFailure(f"the result on screen was computed with {a.settings}, the panel says {settings}")
        q = win.quantity()
        if not win.quantity_actions[q].isChecked():
            raise MonkeyFailure(f"the Quantity menu does not show {q}")
        actor = win.viewport.plotter.actors.get(SURFACE_NAME)
        if actor is None:
            raise MonkeyFailure("no surface on screen")
        mapper = actor.mapper
        name = mapper.GetArrayName() if hasattr(mapper, "GetArrayName") else None
        if name and name != q:
            raise MonkeyFailure(f"the surface shows {name}, the panel says {q}")
        want = win.clim_for(q)
        shown = tuple(float(x) for x in mapper.scalar_range)
        close = want is None or all(abs(s - w) <= 1e-9 * max(1.0, abs(w)) for s, w in zip(shown, want, strict=True))
        if not close:
            raise MonkeyFailure(f"the surface's range is {shown}, the window's {want}")
        kind = win.overlay_panel.lines_kind()
        if not kind and win.viewport.visible("lines"):
            raise MonkeyFailure("lines are drawn although none are chosen")

    # ------------------------------------------------------------------ run
    def step(self) -> str:
        table = self.actions_table()
        name, fn = self.rng.choices([(n, f) for _, n, f in table], weights=[w for w, _, _ in table])[0]
        self.actions += 1
        self.counts[name] = self.counts.get(name, 0) + 1
        self.history.append(name)
        if self.log:
            self.log(f"{self.actions:5d} {name}")
        fn()
        self.wait(self.rng.choice([0, 0, 10, 50, 150, 400]))
        self.check()
        return name

    def run(self, seconds: float) -> dict:
        t0 = time.perf_counter()
        failure = None
        try:
            self.win.open_path(self.meshes[0])
            while time.perf_counter() - t0 < seconds:
                self.step()
            self.a_settle()
            self.check()
        except MonkeyFailure as exc:
            failure = str(exc)
        except Exception:  # noqa: BLE001 - a bug in the monkey itself or an escaped exception
            failure = traceback.format_exc()
        elapsed = time.perf_counter() - t0
        return {"seed": self.seed, "actions": self.actions, "seconds": elapsed,
                "actions_per_minute": 60.0 * self.actions / max(elapsed, 1e-9), "dialogs": len(self.dialogs),
                "counts": dict(sorted(self.counts.items())), "failure": failure,
                "last_actions": self.history[-12:]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--minutes", type=float, default=2.0, help="how long to run (default 2)")
    p.add_argument("--seed", type=int, default=None, help="seed to replay (default: random, printed)")
    p.add_argument("--runs", type=int, default=1, help="consecutive runs with seeds seed, seed+1, ...")
    p.add_argument("--idle-timeout", type=float, default=90.0)
    p.add_argument("--verbose", action="store_true", help="print every action")
    args = p.parse_args(argv)
    from qtpy.QtCore import QCoreApplication, QElapsedTimer, QSettings
    from qtpy.QtWidgets import QApplication

    app = QApplication.instance() or QApplication(["congviz-monkey"])
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(10**6)

    def wait(ms):
        t = QElapsedTimer()
        t.start()
        while True:
            QCoreApplication.processEvents()
            if t.elapsed() >= ms:
                break
            time.sleep(0.005)

    from congviz.app.window import MainWindow

    failures = 0
    for k in range(args.runs):
        s = seed + k
        with tempfile.TemporaryDirectory(prefix="congviz-monkey-") as tmp:
            qs = QSettings(str(Path(tmp) / "congviz.ini"), QSettings.IniFormat)
            win = MainWindow(qsettings=qs, persist=True)
            win.resize(1200, 800)
            win.show()
            m = Monkey(win, Path(tmp), s, wait, args.idle_timeout, log=print if args.verbose else None)
            m.install()
            rep = m.run(args.minutes * 60.0 / args.runs)
            win.close()
            wait(50)
        print(f"seed {rep['seed']}: {rep['actions']} actions in {rep['seconds']:.0f} s "
              f"({rep['actions_per_minute']:.0f}/min), {rep['dialogs']} dialogs; "
              + ", ".join(f"{k} {v}" for k, v in rep["counts"].items()))
        if rep["failure"]:
            failures += 1
            print(f"FAILURE (replay: python tests/monkey.py --seed {rep['seed']} --minutes {args.minutes}):\n"
                  f"{rep['failure']}\nlast actions: {' '.join(rep['last_actions'])}")
    print("monkey: " + ("no failures" if failures == 0 else f"{failures} failing run(s)"))
    del app
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
