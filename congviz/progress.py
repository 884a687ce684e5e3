"""Progress on stderr for the long CLI commands (``analyze``, ``lines``, ``render``, ``batch``).

One line, rewritten in place (``\\r`` + erase-line), only when stderr is a terminal and the user
did not pass ``--quiet``; nothing at all otherwise, so pipes and log files stay clean. The
optimiser reports through the ``progress`` callback of :func:`congviz.core.analysis.analyze`
(:class:`congviz.core.optimize.Progress`: iteration, ``c``, elapsed); batches report meshes done /
total. :func:`clear_active` erases the line before an error or "interrupted" message is printed.
"""

from __future__ import annotations

import sys
import time

_ERASE = "\r\x1b[K"
_ACTIVE: list[Reporter] = []


class Reporter:
    """A one-line progress display on ``stream`` (default stderr); ``enabled=False``: does nothing."""

    def __init__(self, enabled: bool, stream=None, label: str = "", interval: float = 0.1):
        self.enabled = bool(enabled)
        self.stream = sys.stderr if stream is None else stream
        self.label = label
        self.interval = float(interval)
        self.t0 = time.perf_counter()
        self._last = -1e9
        self._shown = False
        if self.enabled:
            _ACTIVE.append(self)

    def _write(self, text: str, force: bool = False) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.interval:
            return
        self._last = now
        prefix = f"{self.label}: " if self.label else ""
        try:
            self.stream.write(_ERASE + prefix + text)
            self.stream.flush()
        except (OSError, ValueError):  # the terminal went away: stop reporting
            self.enabled = False
            return
        self._shown = True

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def optimiser(self, p) -> None:
        """The ``progress`` callback of ``analyze``/``optimize_normals``: iteration, c, elapsed. The first
        iteration is always shown (it marks the start of the optimisation, however soon it follows a phase)."""
        self._write(f"iteration {p.iteration}/{p.max_iterations}  c = {p.c:.3e}  {p.seconds:.1f} s",
                    force=p.iteration <= 1)

    def status(self, text: str) -> None:
        """A phase of the work (e.g. ``tracing principal lines``), with the elapsed time."""
        self._write(f"{text}  {self.elapsed:.1f} s", force=True)

    def batch(self, done: int, total: int, failed: int = 0, skipped: int = 0, current: str = "") -> None:
        """Meshes done / total (failed and skipped among them), elapsed."""
        extra = ", ".join(s for s in (f"{failed} failed" if failed else "", f"{skipped} skipped" if skipped else "")
                          if s)
        tail = f"  last: {current}" if current else ""
        self._write(f"{done}/{total} meshes done" + (f" ({extra})" if extra else "") + f"  {self.elapsed:.1f} s"
                    + tail, force=True)

    def clear(self) -> None:
        """Erase the line (before other output on the same stream)."""
        if self.enabled and self._shown:
            try:
                self.stream.write(_ERASE)
                self.stream.flush()
            except (OSError, ValueError):
                pass
            self._shown = False

    def close(self) -> None:
        self.clear()
        if self in _ACTIVE:
            _ACTIVE.remove(self)
        self.enabled = False

    def __enter__(self) -> Reporter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def stderr_is_terminal() -> bool:
    try:
        return sys.stderr is not None and sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


def for_args(args, label: str = "") -> Reporter:
    """A reporter for a CLI command: enabled iff stderr is a terminal and ``args.quiet`` is not set."""
    return Reporter(stderr_is_terminal() and not getattr(args, "quiet", False), label=label)


def clear_active() -> None:
    """Erase and close every active progress line (called before an error or interrupt message)."""
    for r in list(_ACTIVE):
        r.close()
