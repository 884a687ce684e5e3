"""Peak memory (RSS) of congviz on hostile files: garbage named as meshes, headers that announce
more than the file holds, damaged and bomb result files, sessions pointing at huge files.

Each case runs ``congviz ...`` in a fresh process and reports its exit status, its peak resident
memory (``ru_maxrss`` of the child) and the first line of stderr. Large inputs are sparse files
(no disk used); every child runs under an address-space limit so that a reader that does allocate
by a file's claims fails instead of exhausting the machine.

    python benchmarks/hostile_memory.py                 # the installed congviz
    python benchmarks/hostile_memory.py --pythonpath DIR  # another checkout, for an A/B run
    python benchmarks/hostile_memory.py --size-mb 200 --out hostile_memory.json
"""

from __future__ import annotations

import argparse
import io
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

MB = 1 << 20


def sparse(path: Path, size: int, head: bytes = b"") -> Path:
    with open(path, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return path


def ply_claim(path: Path, size: int) -> Path:
    header = (b"ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\n"
              b"property float y\nproperty float z\nelement face 1000000000000\n"
              b"property list uchar int vertex_indices\nend_header\n")
    return sparse(path, size, header)


def stl_count(path: Path, size: int) -> Path:
    n = (size - 84) // 50 * 2  # announces twice what the file holds
    return sparse(path, size, b"binary".ljust(80, b" ") + int(n).to_bytes(4, "little"))


def npz_claim(path: Path) -> Path:
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": "<f8", "fortran_order": False, "shape": (10 ** 12, 3)})
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("vertices.npy", hdr.getvalue() + b"\0" * 4096)
    return path


def npz_bomb(path: Path, n_vertices: int) -> Path:
    """Arrays of consistent shapes, all zeros: ~1000× expansion."""
    V, F = n_vertices, 2 * n_vertices
    shapes = {"vertices": (V, 3), "normals": (V, 3), "normals_initial": (V, 3), "faces": (F, 3), "H": (F,),
              "K": (F,), "k1": (F,), "k2": (F,), "beta": (F,), "residual": (F,), "dir1": (F, 3), "dir2": (F, 3)}
    chunk = b"\0" * (4 * MB)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for key, shape in shapes.items():
            dt = np.dtype("<i8" if key == "faces" else "<f8")
            hdr = io.BytesIO()
            np.lib.format.write_array_header_1_0(hdr, {"descr": dt.str, "fortran_order": False, "shape": shape})
            n = int(np.prod(shape)) * dt.itemsize
            with zf.open(key + ".npy", "w", force_zip64=True) as fh:
                fh.write(hdr.getvalue())
                for i in range(0, n, len(chunk)):
                    fh.write(chunk[: min(len(chunk), n - i)])
    return path


def text_file(path: Path, size: int, line: bytes) -> Path:
    with open(path, "wb") as fh:
        block = line * (MB // len(line))
        for _ in range(size // len(block)):
            fh.write(block)
    return path


def session_to(path: Path, mesh: Path) -> Path:
    path.write_text(json.dumps({"format": "congviz-session", "version": 1, "mesh": {"path": str(mesh)}}))
    return path


def run_case(argv, pythonpath: str | None, limit: int) -> dict:
    env = dict(os.environ)
    cmd = [sys.executable, "-m", "congviz"]
    if pythonpath:  # another checkout first: PYTHONPATH entries come before an editable install's finder
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH")) if p)

    def limits():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    t0 = time.perf_counter()
    proc = subprocess.Popen([*cmd, *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, env=env, preexec_fn=limits)
    err = proc.stderr.read().decode("utf-8", "replace")
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    return {"exit": proc.returncode, "peak_mb": round(usage.ru_maxrss / 1024, 1),
            "seconds": round(time.perf_counter() - t0, 2), "stderr_lines": len(lines),
            "first_line": (lines[0] if lines else "")[:160], "traceback": "Traceback" in err}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size-mb", type=int, default=200, help="size of the garbage files (default 200)")
    ap.add_argument("--huge-gb", type=float, default=5.0, help="size of the huge sparse files (default 5)")
    ap.add_argument("--limit-gb", type=float, default=6.0, help="address-space limit of each child (default 6)")
    ap.add_argument("--pythonpath", help="put this folder first on the children's PYTHONPATH (A/B runs)")
    ap.add_argument("--out", help="also write the rows as JSON here")
    args = ap.parse_args()
    size, huge = args.size_mb * MB, int(args.huge_gb * 1024 * MB)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        cases = {
            f"{args.size_mb} MB zeros .ply": ["analyze", sparse(d / "z.ply", size)],
            f"{args.size_mb} MB zeros .stl": ["analyze", sparse(d / "z.stl", size)],
            f"{args.size_mb} MB zeros .obj": ["analyze", sparse(d / "z.obj", size)],
            f"{args.huge_gb:g} GB zeros .ply": ["analyze", sparse(d / "h.ply", huge)],
            f"{args.huge_gb:g} GB zeros .stl": ["analyze", sparse(d / "h.stl", huge)],
            f"{args.size_mb} MB OBJ of vertices, no faces": ["analyze",
                                                            text_file(d / "v.obj", size, b"v 0.5 1.5 2.5\n")],
            f"{args.size_mb} MB text garbage .obj": ["analyze", text_file(d / "g.obj", size, b"lorem ipsum dolor\n")],
            f"{args.size_mb} MB text garbage .off": ["analyze", text_file(d / "g.off", size, b"lorem ipsum dolor\n")],
            f"{args.size_mb} MB text garbage .stl": ["analyze", text_file(d / "g.stl", size, b"solid lorem ipsum\n")],
            f"{args.size_mb} MB PLY claiming 1e12 vertices": ["analyze", ply_claim(d / "c.ply", size)],
            f"{args.size_mb} MB STL claiming 2x its triangles": ["analyze", stl_count(d / "c.stl", size)],
            "npz claiming 1e12 rows": ["render", npz_claim(d / "c.npz"), "--out", d / "o.png"],
            "npz bomb": ["render", npz_bomb(d / "b.npz", 4_000_000), "--out", d / "o.png"],
            "session -> 2 GB sparse .obj": ["render", "--session",
                                            session_to(d / "s.json", sparse(d / "big.obj", 2048 * MB)),
                                            "--out", d / "o.png"],
        }
        sizes = {name: max(Path(a).stat().st_size for a in argv[1:] if isinstance(a, Path) and a.exists())
                 for name, argv in cases.items()}
        rows = []
        for name, argv in cases.items():
            row = {"case": name, "file_mb": round(sizes[name] / MB, 1),
                   **run_case([str(a) for a in argv], args.pythonpath, int(args.limit_gb * 1024 * MB))}
            rows.append(row)
            print(f"{name:42s} file {row['file_mb']:>8.1f} MB  exit {row['exit']:>3}  peak {row['peak_mb']:>8.1f} MB  "
                  f"{row['seconds']:>6.2f} s  {row['stderr_lines']} line(s){'  TRACEBACK' if row['traceback'] else ''}"
                  f"  {row['first_line'][:90]}", flush=True)
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    if args.out:
        Path(args.out).write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
