"""Injected write failures for the atomic writers (:mod:`congviz.core.atomic`), shared by the tests."""

from __future__ import annotations

import errno
import os


class WriteFault:
    """Makes :mod:`congviz.core.atomic` fail like a full disk (``ENOSPC`` after ``after`` bytes: the
    temporary file is left half-written, as on a real full disk) or a write-protected folder
    (``EACCES`` when the temporary file is created). ``calls`` counts the failures raised."""

    def __init__(self, monkeypatch):
        self.monkeypatch = monkeypatch
        self.calls = 0

    def disk_full(self, after: int = 100) -> None:
        import congviz.core.atomic as atomic

        state = {"written": 0}
        real = os.write

        def write(fd, data):
            room = after - state["written"]
            if room <= 0:
                self.calls += 1
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            n = real(fd, bytes(data[:room]))
            state["written"] += n
            return n

        self.monkeypatch.setattr(atomic, "_os_write", write)

    def permission(self) -> None:
        import congviz.core.atomic as atomic

        def mkstemp(*args, **kwargs):
            self.calls += 1
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES))

        self.monkeypatch.setattr(atomic, "_mkstemp", mkstemp)

    def rename(self, code: int = errno.EXDEV) -> None:
        import congviz.core.atomic as atomic

        def replace(src, dst):
            self.calls += 1
            raise OSError(code, os.strerror(code))

        self.monkeypatch.setattr(atomic, "_os_replace", replace)

    def inject(self, kind: str) -> str:
        """Inject ``kind`` ("ENOSPC", "EACCES" or "EXDEV"); returns the errno name the message must show."""
        {"ENOSPC": self.disk_full, "EACCES": self.permission, "EXDEV": self.rename}[kind]()
        return kind


def assert_untouched(folder, target, old: bytes | None) -> None:
    """The target is as it was (``old``; ``None``: absent) and no temporary file is left in ``folder``."""
    from pathlib import Path

    target = Path(target)
    if old is None:
        assert not target.exists()
    else:
        assert target.read_bytes() == old
    left = [p.name for p in Path(folder).iterdir() if p.name.startswith(f".{target.name}.")]
    assert left == [], left
