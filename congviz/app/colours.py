"""The window's colour state: per quantity a colour map, a symmetric flag, a user-set and a locked range.

One rule gives the range a quantity is drawn with, in the single view and in compare mode alike
(:meth:`ColourState.clim`): **locked, else user-set, else automatic**; only the automatic range
differs (one analysis's values, or all compare variants'). A user range lasts for one result
(:meth:`ColourState.new_result`), a locked one for every result until unlocked. No Qt here: the
window maps the Display panel onto it, sessions read and write it (:meth:`to_session`,
:meth:`apply_session`).
"""

from __future__ import annotations

from collections.abc import Callable

from congviz.scene.mesh import default_cmap, is_signed

Range = tuple[float, float]


class ColourState:
    """The colour settings of every quantity (plain dicts keyed by quantity name)."""

    def __init__(self):
        self.user: dict[str, Range] = {}
        self.locked: dict[str, Range] = {}
        self.symmetric: dict[str, bool] = {}
        self.cmaps: dict[str, str] = {}

    # ------------------------------------------------------------------ the rule
    def is_symmetric(self, q: str) -> bool:
        """Whether ``q``'s range is symmetric about 0 (default: the signed quantities)."""
        return self.symmetric.get(q, is_signed(q))

    def cmap(self, q: str) -> str:
        """The colour map chosen for ``q``, else its default."""
        return self.cmaps.get(q) or default_cmap(q)

    def clim(self, q: str, automatic: Callable[[bool], Range | None]) -> Range | None:
        """The range ``q`` is drawn with: locked, else user-set, else ``automatic(symmetric)``."""
        if q in self.locked:
            return self.locked[q]
        if q in self.user:
            return self.user[q]
        return automatic(self.is_symmetric(q))

    # ------------------------------------------------------------------ changes
    def set_user(self, q: str, lo: float, hi: float) -> None:
        """A range typed or dragged by the user (a locked range moves with it)."""
        r = (float(lo), float(hi))
        self.user[q] = r
        if q in self.locked:
            self.locked[q] = r

    def set_automatic(self, q: str) -> None:
        """Back to the automatic range (unlocks)."""
        self.user.pop(q, None)
        self.locked.pop(q, None)

    def lock(self, q: str, clim: Range | None) -> None:
        if clim is not None:
            self.locked[q] = (float(clim[0]), float(clim[1]))

    def unlock(self, q: str) -> None:
        self.locked.pop(q, None)

    def set_cmap(self, q: str, name: str) -> None:
        """``name`` ``""``: the quantity's default colour map."""
        if name:
            self.cmaps[q] = name
        else:
            self.cmaps.pop(q, None)

    def set_symmetric(self, q: str, on: bool) -> None:
        self.symmetric[q] = bool(on)

    def new_result(self) -> None:
        """A new result is shown: user ranges are dropped, locked ones kept."""
        self.user.clear()

    # ------------------------------------------------------------------ snapshots and sessions
    def snapshot(self) -> tuple:
        return dict(self.user), dict(self.locked), dict(self.symmetric), dict(self.cmaps)

    def restore(self, snap: tuple) -> None:
        self.user, self.locked, self.symmetric, self.cmaps = (dict(x) for x in snap)

    def to_session(self) -> dict:
        """The session file's ``cmaps``, ``symmetric``, ``user_ranges`` and ``locked_ranges``."""
        return {"cmaps": dict(self.cmaps), "symmetric": dict(self.symmetric),
                "user_ranges": {q: list(r) for q, r in self.user.items()},
                "locked_ranges": {q: list(r) for q, r in self.locked.items()}}

    def apply_session(self, data: dict) -> None:
        """Colour maps, symmetric flags and locked ranges of a validated session (the user
        ranges are applied with :meth:`add_user_ranges` once the session's result is shown)."""
        self.cmaps = dict(data["cmaps"])
        self.symmetric = dict(data["symmetric"])
        self.locked = {q: (float(r[0]), float(r[1])) for q, r in data["locked_ranges"].items()}

    def add_user_ranges(self, ranges: dict) -> None:
        self.user.update({q: (float(r[0]), float(r[1])) for q, r in ranges.items()})
