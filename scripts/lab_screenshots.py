"""Screenshots of the face lab (docs/screenshots/lab_*.png: README, docs/app.md) and a set to review.

Usage (needs a display; headless: ``xvfb-run -a -s "-screen 0 1920x1200x24" python scripts/lab_screenshots.py``):

    python scripts/lab_screenshots.py [--out docs/screenshots] [--review DIR]

Writes ``lab_window.png`` (the window at tour step 5 after "Make it normal", version 2) and
``lab_focal_surface.png`` (an off-screen render of the generic face's focal surface) to ``--out``;
with ``--review DIR`` also the window with the default objects, with all objects, and at every
tour step, to DIR.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "screenshots")
    ap.add_argument("--review", type=Path, help="also write review screenshots (default, all, tour) here")
    args = ap.parse_args(argv)
    from qtpy.QtWidgets import QApplication

    from congviz.app.lab import LabWindow
    from congviz.core.atomic import atomic_write
    from congviz.core.lab import OBJECT_KEYS, TOUR, LabState
    from congviz.scene.lab import render_state
    from congviz.scene.render import write_png

    app = QApplication.instance() or QApplication(["lab_screenshots"])
    win = LabWindow(LabState.from_preset("generic"))
    win.resize(1500, 900)
    win.show()

    def settle(n=40):
        for _ in range(n):
            app.processEvents()
            time.sleep(0.01)
        while win.busy or win.animating:
            app.processEvents()

    def grab(path: Path):
        settle()
        img = win.grab_window()
        atomic_write(path, lambda tmp: img.save(str(tmp), "PNG") or None)
        print(f"wrote {path}")

    settle()
    if args.review:
        args.review.mkdir(parents=True, exist_ok=True)
        grab(args.review / "lab_default.png")
        win.set_visible(OBJECT_KEYS)
        grab(args.review / "lab_all.png")
        for k in range(len(TOUR)):
            win.tour_go(k)
            grab(args.review / f"lab_tour{k + 1}.png")
        win.load_preset("generic")
    win.make_normal(2)
    settle()
    win.tour_go(4)  # 5. Principal trihedra and the Monge cone
    grab(args.out / "lab_window.png")
    win.close()

    st = LabState.from_preset("generic", visible=("vectors", "planes_P", "barycenter_line", "focal_points",
                                                  "focal_surface", "regression_parabola"))
    st.lam = -0.8
    img = render_state(st, size=(1000, 750),
                       title="generic face: the two sheets of F, the cubic r (black), r_λ in P_λ (purple)")
    out = args.out / "lab_focal_surface.png"
    atomic_write(out, lambda tmp: write_png(tmp, img))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
