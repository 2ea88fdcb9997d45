"""Loop timing: how long each tick took and how many overran their period."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class TickStats:
    ticks: int
    overruns: int
    mean_ms: float
    p50_ms: float
    p95_ms: float
    p99_ms: float
    max_ms: float

    def to_record(self) -> dict[str, float | int]:
        return dict(self.__dict__)


class TickTimer:
    """Collects tick durations (wall-clock compute time) against the period."""

    def __init__(self, period_s: float, capacity: int = 1024) -> None:
        self.period_s = period_s
        self._durations_s = np.zeros(capacity)
        self._count = 0
        self.overruns = 0

    def record(self, duration_s: float) -> None:
        if self._count == len(self._durations_s):
            self._durations_s = np.concatenate([self._durations_s, np.zeros(len(self._durations_s))])
        self._durations_s[self._count] = duration_s
        self._count += 1
        if duration_s > self.period_s:
            self.overruns += 1

    def stats(self) -> TickStats:
        durations_ms = self._durations_s[: self._count] * 1e3
        if self._count == 0:
            return TickStats(0, 0, 0.0, 0.0, 0.0, 0.0, 0.0)
        p50, p95, p99 = np.percentile(durations_ms, [50, 95, 99])
        return TickStats(self._count, self.overruns, float(durations_ms.mean()), float(p50), float(p95), float(p99), float(durations_ms.max()))
