"""Monkey test of the command line with hostile files: what an attacker or an unlucky user opens.

    python tests/monkey_files.py --minutes 3 [--seed N] [--folder DIR]

Files (:func:`hostile_files`, made once): zeros and text garbage under every mesh suffix, PLY and
STL headers that announce more than the file holds, triangle strips, huge and tiny coordinates
(1e-200 … 1e308), NaN, truncated and bomb result files, npy headers claiming 1e12 rows, sessions
and lab states that are pipes, devices, folders, symlink loops, deep, non-finite, with a BOM or
asking for huge images. Then, for the time given, random picks of a file (or a random mutation of a
valid one: truncated, bytes flipped, a chunk repeated, a number replaced by a huge one) and a
command (``analyze``, ``analyze --json``, ``render``, ``render --session``, ``lab --state``,
``batch``) run in a fresh process under an address-space limit.

Invariants of every run: exit status 0 or 2 (``batch``: 1 when a mesh failed); no traceback;
stderr holds only congviz's own lines (``warning:``, ``congviz:``, argparse's usage); the
process ends within ``--timeout`` seconds (no hang) with peak memory under ``--max-rss-mb``.
A failure prints the seed, the command and the file.
:func:`hostile_files` also feeds the app's monkey (``monkey.py``) its bad files.
"""

from __future__ import annotations

import argparse
import io
import json
import os
import random
import resource
import struct
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

MB = 1 << 20


def _obj_text(V, F) -> str:
    return ("".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in np.asarray(V, float))
            + "".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in np.asarray(F)))


def _sphere():
    import trimesh

    m = trimesh.creation.icosphere(2)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _sparse(path: Path, size: int, head: bytes = b"") -> Path:
    with open(path, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return path


def _npz_bytes(V, F) -> bytes:
    from congviz import analyze
    from congviz.core.mesh import TriMesh

    return analyze(TriMesh(V, F), max_iterations=2).to_npz_bytes()


def _with_member(good: bytes, key: str, raw: bytes) -> bytes:
    src = zipfile.ZipFile(io.BytesIO(good))
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for info in src.infolist():
            if info.filename != key + ".npy":
                zf.writestr(info.filename, src.read(info.filename))
        zf.writestr(key + ".npy", raw)
    return buf.getvalue()


def _npy_header(shape, descr="<f8") -> bytes:
    hdr = io.BytesIO()
    np.lib.format.write_array_header_1_0(hdr, {"descr": descr, "fortran_order": False, "shape": shape})
    return hdr.getvalue()


def hostile_files(folder: Path) -> dict[str, Path]:
    """The fixed set of hostile files (name → path) in ``folder``; also the valid ones they mutate."""
    folder.mkdir(parents=True, exist_ok=True)
    V, F = _sphere()
    files: dict[str, Path] = {}

    def put(name: str, content) -> Path:
        p = folder / name
        p.write_bytes(content if isinstance(content, bytes) else content.encode("utf-8"))
        files[name] = p
        return p

    good_obj = put("good.obj", _obj_text(V, F))
    put("good.off", f"OFF\n{len(V)} {len(F)} 0\n" + "".join(f"{x!r} {y!r} {z!r}\n" for x, y, z in V.tolist())
        + "".join(f"3 {a} {b} {c}\n" for a, b, c in F.tolist()))
    tris = V[F].astype("<f4")
    stl = b"congviz".ljust(80, b" ") + struct.pack("<I", len(F)) + b"".join(
        struct.pack("<3f", 0, 0, 0) + t.tobytes() + b"\0\0" for t in tris)
    put("good.stl", stl)
    ply_head = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(V)}\nproperty double x\nproperty double y\n"
                f"property double z\nelement face {len(F)}\nproperty list uchar int vertex_indices\nend_header\n")
    body = V.astype("<f8").tobytes() + b"".join(struct.pack("<B3i", 3, *f) for f in F.tolist())
    put("good.ply", ply_head.encode() + body)
    for ext in (".obj", ".off", ".ply", ".stl", ".glb", ".gltf"):
        files[f"zeros{ext}"] = _sparse(folder / f"zeros{ext}", 8 * MB)
        put(f"prose{ext}", "lorem ipsum dolor sit amet\n" * 2000)
    put("claims.ply", ply_head.replace(f"element vertex {len(V)}", "element vertex 1000000000000").encode() + body)
    put("short.stl", stl[: len(stl) // 2])
    put("long.stl", stl + b"\0" * 100000)
    put("strips.ply", "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
                      "element tristrips 1\nproperty list int int vertex_indices\nend_header\n"
                      "0 0 0\n1 0 0\n0 1 0\n1 1 0.3\n4 0 1 2 3\n")
    for k in (-200, -150, -100, 80, 100, 150, 155, 300):
        put(f"scaled_1e{k}.obj", _obj_text(V * 10.0 ** k, F))
    put("max.obj", "v -1e308 0 0\nv 1e308 0 0\nv 0 1e308 0\nv 0 0 1e308\nf 1 2 3\nf 1 2 4\nf 2 3 4\nf 1 3 4\n")
    put("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    put("empty.obj", "")
    put("bom.obj", b"\xef\xbb\xbf" + good_obj.read_bytes())
    (folder / "folder.obj").mkdir(exist_ok=True)
    files["folder.obj"] = folder / "folder.obj"
    fifo = folder / "pipe.obj"
    if not fifo.exists():
        os.mkfifo(fifo)
    files["pipe.obj"] = fifo
    loop = folder / "loop.obj"
    if not loop.is_symlink():
        os.symlink(folder / "loop2.obj", loop)
        os.symlink(loop, folder / "loop2.obj")
    files["loop.obj"] = loop

    good_npz = _npz_bytes(V, F)
    put("good.npz", good_npz)
    put("cut.npz", good_npz[: len(good_npz) // 2])
    put("claims.npz", _with_member(good_npz, "H", _npy_header((10 ** 12,)) + b"\0" * 64))
    put("history.npz", _with_member(good_npz, "history", _npy_header((4,)) + b"\0" * 32))
    put("settings.npz", _with_member(good_npz, "settings_json",
                                     _npy_header((), "<U9") + "{not json".encode("utf-32-le")))
    faces = np.array(F)
    faces[0, 0] = -1
    buf = io.BytesIO()
    np.lib.format.write_array(buf, faces)
    put("negative.npz", _with_member(good_npz, "faces", buf.getvalue()))
    bomb = io.BytesIO()
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        n_v = 400_000
        for key, shape in {"vertices": (n_v, 3), "faces": (2 * n_v, 3), "normals": (n_v, 3)}.items():
            zf.writestr(key + ".npy", _npy_header(shape, "<i8" if key == "faces" else "<f8")
                        + b"\0" * (int(np.prod(shape)) * 8))
    put("bomb.npz", bomb.getvalue())

    session = {"format": "congviz-session", "version": 1, "mesh": {"path": str(good_obj)}}
    put("good.session.json", json.dumps(session))
    put("bom.session.json", b"\xef\xbb\xbf" + json.dumps(session).encode())
    put("huge_view.session.json", json.dumps({**session, "viewport_size": [16384, 16384]}))
    put("compare.session.json", json.dumps({**session, "viewport_size": [4096, 4096], "compare": {
        "enabled": True, "variants": ["v1", "v2", "jet", "normal-cycles"]}}))
    for what in ("pipe.obj", "folder.obj", "loop.obj", "zeros.ply"):
        put(f"mesh_{what}.session.json", json.dumps({**session, "mesh": {"path": str(files[what])}}))
    put("deep.session.json", "[" * 100000 + "]" * 100000)
    put("face.session.json", json.dumps({**session, "inspector": {"face": 10 ** 6}}))
    put("good.state.json", json.dumps({"preset": "generic"}))
    for name, text in {
        "inf_seed": '{"preset": "random", "seed": Infinity}',
        "long_seed": '{"preset": "random", "seed": ' + "7" * 5000 + "}",
        "neg_seed": '{"preset": "random", "seed": -1}',
        "deep": '{"a": ' + "[" * 100000 + "]" * 100000 + "}",
        "nan_camera": '{"preset": "generic", "camera": {"position": [NaN, 0, 0], "focal_point": [0, 0, 0], '
                      '"view_up": [0, 0, 1]}}',
        "big_camera": '{"preset": "generic", "camera": {"position": [1e308, 0, 0], "focal_point": [0, 0, 0], '
                      '"view_up": [0, 0, 1]}}',
        "big_lambda": '{"preset": "generic", "lambda": 1e300}',
    }.items():
        put(f"{name}.state.json", text)
    return files


def mutate(data: bytes, rng: random.Random) -> bytes:
    """A random corruption of ``data``: truncated, bytes flipped, a chunk repeated or a number huge."""
    kind = rng.choice(("truncate", "flip", "repeat", "huge"))
    if not data:
        return data
    if kind == "truncate":
        return data[: rng.randrange(len(data))]
    b = bytearray(data)
    if kind == "flip":
        for _ in range(rng.randint(1, 20)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        return bytes(b)
    if kind == "repeat":
        i = rng.randrange(len(b))
        j = min(len(b), i + rng.randint(1, 4096))
        return bytes(b[:j] + b[i:j] * rng.randint(1, 50) + b[j:])
    text = data.decode("latin-1")
    digits = [i for i, c in enumerate(text) if c.isdigit()]
    if not digits:
        return data
    i = rng.choice(digits)
    return (text[:i] + rng.choice(("1e308", "9" * 400, "-1e-320", "nan", "inf")) + text[i + 1:]).encode("latin-1")


def commands_for(name: str, path: Path, out: Path) -> list[list[str]]:
    """The commands a file of this kind is thrown at."""
    p = str(path)
    if name.endswith(".state.json"):
        return [["lab", "--state", p, "--out", str(out / "lab.png"), "--size", "160x120"]]
    if name.endswith(".session.json"):
        return [["render", "--session", p, "--out", str(out / "s.png"), "--size", "160x120"]]
    if name.endswith(".npz"):
        return [["render", p, "--out", str(out / "r.png"), "--size", "160x120"]]
    return [["analyze", p, "--max-iterations", "3"], ["analyze", p, "--json", "--max-iterations", "3"],
            ["render", p, "--out", str(out / "m.png"), "--size", "160x120", "--max-iterations", "3"],
            ["batch", p, "--out", str(out / "batch"), "--workers", "1", "--max-iterations", "3"]]


OWN_LINES = ("warning:", "congviz:", "congviz ", "usage:", "  ", "wrote ")
_PEAK = [0.0]


def check_run(argv, timeout: float, max_rss_mb: float, program=None) -> str | None:
    """Run ``congviz argv`` (or ``program + argv``) in a fresh process; the broken invariant (one
    line) or ``None``."""
    limit = int(max(max_rss_mb * 4, 4096) * MB)

    def limits():
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    program = [sys.executable, "-m", "congviz"] if program is None else list(program)
    proc = subprocess.Popen([*program, *argv], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, preexec_fn=limits)
    try:
        _, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return f"no answer within {timeout:g} s (a hang)"
    # the largest child so far: this run is the one that went above the limit when it raised it
    before = _PEAK[0]
    rss = _PEAK[0] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    text = err.decode("utf-8", "replace")
    if "Traceback" in text:
        return f"traceback: {text.strip().splitlines()[-1][:200]}"
    allowed = (0, 1, 2) if argv and argv[0] == "batch" else (0, 2)  # batch: 1 = some meshes failed (rows say why)
    if proc.returncode not in allowed:
        return f"exit status {proc.returncode}: {text.strip()[:200]}"
    foreign = [ln for ln in text.splitlines() if ln.strip() and not ln.startswith(OWN_LINES)]
    if foreign:
        return f"stderr line not congviz's own: {foreign[0][:200]!r}"
    if rss > max_rss_mb and rss > before:
        return f"peak memory {rss:.0f} MB above {max_rss_mb:g} MB"
    return None


def run(seconds: float, seed: int, folder: Path, timeout: float = 120.0, max_rss_mb: float = 1024.0) -> dict:
    rng = random.Random(seed)
    # RUSAGE_CHILDREN's peak is over every child this process ever waited for (a test run's earlier
    # tests too): only a run that raises it counts, so it starts from where it is now
    _PEAK[0] = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    files = hostile_files(folder / "files")
    valid = [n for n in files if n.startswith("good.")]
    out = folder / "out"
    out.mkdir(exist_ok=True)
    runs, failures = 0, []
    queue = [(n, files[n]) for n in files]  # every fixed file once, then mutations
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        if queue:
            name, path = queue.pop(0)
        else:
            name = rng.choice(valid)
            path = folder / f"mutant{Path(name).suffix if not name.endswith('.json') else ''}"
            if name.endswith(".json"):
                path = folder / ("mutant" + name[name.index("."):])
            path.write_bytes(mutate(files[name].read_bytes(), rng))
        for argv in commands_for(name, path, out):
            if queue or rng.random() < 0.5 or argv[0] == "analyze":
                problem = check_run(argv, timeout, max_rss_mb)
                runs += 1
                if problem:
                    failures.append({"seed": seed, "file": name, "command": "congviz " + " ".join(argv),
                                     "problem": problem})
                    print(f"FAIL {name}: congviz {' '.join(argv)}: {problem}", flush=True)
            if time.monotonic() - t0 >= seconds:
                break
    return {"seed": seed, "runs": runs, "seconds": round(time.monotonic() - t0, 1), "failures": failures}


def main() -> int:
    ap = argparse.ArgumentParser(description="throw hostile files at the congviz command line")
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--folder", help="work folder (default: a temporary one)")
    ap.add_argument("--timeout", type=float, default=120.0, help="seconds one command may take")
    ap.add_argument("--max-rss-mb", type=float, default=1024.0, help="peak memory one command may take")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.folder) if args.folder else Path(tmp)
        rep = run(args.minutes * 60, args.seed, folder, args.timeout, args.max_rss_mb)
    print(json.dumps(rep, indent=1))
    return 1 if rep["failures"] else 0


if __name__ == "__main__":
    sys.exit(main())
