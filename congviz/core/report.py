"""The run report: what an analysis did, as the lines the CLI prints and the app shows."""

from __future__ import annotations


def tradeoff_text(s: dict) -> str:
    """What the optimisation did, in one line, from a :meth:`Analysis.summary` (CLI and app)."""
    def g(x, f=".3g"):
        return "–" if x is None else format(x, f)

    rule = s.get("regularization_rule")
    mu = "moving vertices" if s.get("move_vertices") else f"μ {g(s.get('regularization'))} ({rule})"
    return (f"trade-off: {mu}, patch {s.get('patch')}: c {g(s.get('residual_c_initial'))} → {g(s.get('residual_c'))}, "
            f"mean β {g(s.get('beta_mean_initial'), '.3f')}° → {g(s.get('beta_mean'), '.3f')}°, "
            f"mean normal turn {g(s.get('normal_turn_mean'), '.3f')}°")
