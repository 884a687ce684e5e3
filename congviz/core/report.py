"""The run report: what an analysis did, as the lines the CLI prints and the app shows (one builder,
from :meth:`congviz.core.result.Analysis.summary`)."""

from __future__ import annotations


def _g(x, f=".3g") -> str:
    return "–" if x is None else format(x, f)


def tradeoff_text(s: dict) -> str:
    """What the optimisation did, in one line, from a :meth:`Analysis.summary` (CLI and app)."""
    rule = s.get("regularization_rule")
    mu = "moving vertices" if s.get("move_vertices") else f"μ {_g(s.get('regularization'))} ({rule})"
    return (f"trade-off: {mu}, patch {s.get('patch')}: c {_g(s.get('residual_c_initial'))} → "
            f"{_g(s.get('residual_c'))}, mean β {_g(s.get('beta_mean_initial'), '.3f')}° → "
            f"{_g(s.get('beta_mean'), '.3f')}°, mean normal turn {_g(s.get('normal_turn_mean'), '.3f')}°")


def run_line(s: dict) -> str:
    """``normality v2: c = …, n = …, 3 iterations, 0.12 s`` (``(not converged)`` at the iteration cap), or
    the comparison method and its time."""
    if s.get("method", "congruence") != "congruence":
        return f"method {s['method']}: {_g(s.get('seconds'), '.2f')} s"
    it = s.get("iterations", 0)
    return (f"normality v{s['normality']}: c = {_g(s.get('residual_c'), '.3e')}, n = {_g(s.get('residual_n'), '.3e')}, "
            f"{it} iteration{'' if it == 1 else 's'}, {_g(s.get('seconds'), '.2f')} s"
            + ("" if s.get("converged", True) else " (not converged)"))


def displacement_line(s: dict) -> str | None:
    """How far ``--denoise`` moved the vertices (``None`` for fixed vertices)."""
    d = s.get("displacement")
    if d is None:
        return None
    return (f"vertices moved: max {_g(d.get('max'), '.4g')}, RMS {_g(d.get('rms'), '.4g')} (file units; "
            f"{_g(d.get('max_edge'), '.3f')} / {_g(d.get('rms_edge'), '.3f')} mean edge lengths)")


def report_lines(s: dict) -> list[str]:
    """The run's lines: :func:`run_line`, :func:`tradeoff_text` (the congruence method) and
    :func:`displacement_line` where the vertices moved."""
    lines = [run_line(s)]
    if s.get("method", "congruence") == "congruence":
        lines.append(tradeoff_text(s))
    d = displacement_line(s)
    if d is not None:
        lines.append(d)
    return lines
