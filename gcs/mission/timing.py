"""Loop timing: how long each tick took and how many overran their period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TickStats:
    """Tick compute times, and how far ticks started behind the wall clock.

    ``late_ticks`` / ``max_lag_ms``: a tick that starts more than one period
    behind its due time on the mission's clock is late (the wall clock for
    real vehicles; simulated time only lags where a call blocked the loop).
    ``skipped_ticks`` were never run because a stall overtook them; they
    count as late too.
    """

    ticks: int
    overruns: int
    mean_ms: float
    p50_ms: float
    p95_ms: float
    p99_ms: float
    max_ms: float
    late_ticks: int = 0
    max_lag_ms: float = 0.0
    skipped_ticks: int = 0

    def to_record(self) -> dict[str, float | int]:
        return dict(self.__dict__)


class TickTimer:
    """Collects tick durations (wall-clock compute time) against the period."""

    def __init__(self, period_s: float, capacity: int = 1024) -> None:
        self.period_s = period_s
        self._durations_s = np.zeros(capacity)
        self._count = 0
        self.overruns = 0
        self.late_ticks = 0
        self.skipped_ticks = 0
        self.max_lag_s = 0.0

    def record(self, duration_s: float) -> None:
        if self._count == len(self._durations_s):
            self._durations_s = np.concatenate([self._durations_s, np.zeros(len(self._durations_s))])
        self._durations_s[self._count] = duration_s
        self._count += 1
        if duration_s > self.period_s:
            self.overruns += 1

    def record_lag(self, lag_s: float) -> None:
        """How far behind its wall-clock schedule a tick started."""
        self.max_lag_s = max(self.max_lag_s, lag_s)
        if lag_s > self.period_s:
            self.late_ticks += 1

    def record_skipped(self, count: int) -> None:
        """Ticks a stall overtook: never run, counted late."""
        self.skipped_ticks += count
        self.late_ticks += count

    def stats(self) -> TickStats:
        durations_ms = self._durations_s[: self._count] * 1e3
        if self._count == 0:
            return TickStats(0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, self.late_ticks, self.max_lag_s * 1e3, self.skipped_ticks)
        p50, p95, p99 = np.percentile(durations_ms, [50, 95, 99])
        return TickStats(
            self._count,
            self.overruns,
            float(durations_ms.mean()),
            float(p50),
            float(p95),
            float(p99),
            float(durations_ms.max()),
            self.late_ticks,
            self.max_lag_s * 1e3,
            self.skipped_ticks,
        )
