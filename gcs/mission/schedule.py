"""When each tick of the mission loop is due, and what to do after a stall.

Ticks are due at ``start_s + k * period_s`` on the mission's clock. A tick
that starts behind its due time is late by that much. After a stall (the
process was stopped, a call blocked) the loop does not run the missed ticks
one after another, which would send a burst of setpoints computed for times
that are gone: it runs the latest due tick at once and counts the ones in
between as skipped (and late).
"""

from __future__ import annotations

import math


class TickSchedule:
    """Due times of a loop with a fixed period; skips what a stall missed."""

    def __init__(self, start_s: float, period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be positive and finite, got {period_s!r}")
        self.start_s = float(start_s)
        self.period_s = float(period_s)
        self.index = 0  # the tick due next
        self.skipped = 0  # ticks never run because a stall overtook them

    @property
    def due_s(self) -> float:
        """When the next tick is due."""
        return self.start_s + self.index * self.period_s

    def lag_s(self, now_s: float) -> float:
        """How far behind its due time a tick starting at ``now_s`` is."""
        return max(0.0, now_s - self.due_s)

    def advance(self, now_s: float) -> int:
        """Move to the next tick after the one just run; returns how many due ticks were skipped.

        The next tick is the following one, or, if more than one has fallen
        due by ``now_s``, the latest of them.
        """
        following = self.index + 1
        latest_due = math.floor((now_s - self.start_s) / self.period_s + 1e-9)
        skipped = max(0, latest_due - following)
        self.index = following + skipped
        self.skipped += skipped
        return skipped
