"""Start-up of congviz's commands: the imports, ``congviz --help`` and ``congviz analyze --json`` as fresh processes.

    python benchmarks/bench_startup.py [--repeat 7] [--mesh assets/bunny.obj ...] [--pythonpath OTHER_CHECKOUT]

Each measurement is a new interpreter (``python -c`` / ``python -m congviz``), timed from start to exit; the
table gives the median and the minimum wall time of ``--repeat`` runs, and, for reference, the stack's plain
import (``import numpy, scipy.sparse``) beside the core's lean one (``congviz.core.scipy_sparse``) and
``import igl``. ``--pythonpath`` runs another checkout the same way, alternately with this one (A/B: the two
columns come from the same minutes). Compile the bytecode first (``python -m compileall -q congviz``) where
``PYTHONDONTWRITEBYTECODE`` is set.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: name → argv after the interpreter
CASES = {
    "import numpy, scipy.sparse": ["-c", "import numpy, scipy.sparse"],
    "import congviz.core.scipy_sparse": ["-c", "import congviz.core.scipy_sparse"],
    "import igl": ["-c", "import igl"],
    "import congviz.core.analysis, congviz.cli.analyze": ["-c", "import congviz.core.analysis, congviz.cli.analyze"],
    "congviz --help": ["-m", "congviz", "--help"],
}


def _run(argv, pythonpath: str) -> float:
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    t0 = time.perf_counter()
    # from a neutral folder: `python -c` / `-m` put the working folder first on the path
    subprocess.run([sys.executable, *argv], env=env, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, cwd=tempfile.gettempdir())
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--mesh", action="append", help="a mesh to analyse (repeatable; default assets/bunny.obj)")
    ap.add_argument("--pythonpath", default="", help="another checkout to run alternately (A/B)")
    args = ap.parse_args(argv)
    cases = dict(CASES)
    for mesh in args.mesh or [str(ROOT / "assets" / "bunny.obj")]:
        cases[f"congviz analyze {Path(mesh).name} --json"] = ["-m", "congviz", "analyze", str(Path(mesh).resolve()),
                                                             "--json"]
    sides = {"this": ""} | ({"other": args.pythonpath} if args.pythonpath else {})
    print(f"| case | {' | '.join(f'{s}: median / min s' for s in sides)} |")
    print(f"|---|{'---|' * len(sides)}")
    for name, case in cases.items():
        times: dict[str, list[float]] = {s: [] for s in sides}
        for _ in range(args.repeat):
            for side, path in sides.items():  # alternately, so that other load slows both alike
                try:
                    times[side].append(_run(case, path))
                except (subprocess.CalledProcessError, OSError):
                    times[side].append(float("nan"))
        cells = [f"{statistics.median(t):.3f} / {min(t):.3f}" for t in times.values()]
        print(f"| {name} | {' | '.join(cells)} |", flush=True)
    print(f"\n(load average {os.getloadavg()[0]:.2f}, {args.repeat} runs each)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
