"""Gaps in a stream of messages a simulated vehicle receives (how steadily the GCS feeds it)."""

from __future__ import annotations

import numpy as np


class GapRecorder:
    """Arrival times of one stream; reports its gaps.

    ``arrived(time_s, continuing=False)`` starts a new stream (after a hand-over,
    say): the pause before it is not a gap of the stream.
    """

    def __init__(self) -> None:
        self.count = 0
        self._last_s: float | None = None
        self._gaps_s: list[float] = []

    def arrived(self, time_s: float, *, continuing: bool = True) -> None:
        if continuing and self._last_s is not None:
            self._gaps_s.append(time_s - self._last_s)
        self._last_s = time_s
        self.count += 1

    @property
    def max_gap_s(self) -> float:
        return max(self._gaps_s, default=0.0)

    def percentile_gap_s(self, percent: float) -> float:
        return float(np.percentile(self._gaps_s, percent)) if self._gaps_s else 0.0
