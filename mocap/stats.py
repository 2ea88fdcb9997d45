"""Running statistics with O(1) memory: no lists that grow with the run."""

from __future__ import annotations

import math

import numpy as np


class EwmaStats:
    """Exponentially weighted mean and variance of a stream of samples.

    ``alpha`` is the weight of the newest sample (0 < alpha <= 1); the first
    sample initialises the mean. Recent behaviour dominates, so a glitch at
    the start of a long session fades out.
    """

    __slots__ = ("alpha", "count", "mean", "variance")

    def __init__(self, alpha: float) -> None:
        if not 0.0 < alpha <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        self.alpha = alpha
        self.count = 0
        self.mean = math.nan
        self.variance = 0.0

    def add(self, value: float) -> None:
        self.count += 1
        if self.count == 1:
            self.mean = value
            return
        diff = value - self.mean
        increment = self.alpha * diff
        self.mean += increment
        self.variance = (1.0 - self.alpha) * (self.variance + diff * increment)

    @property
    def std(self) -> float:
        return math.sqrt(self.variance) if self.count > 1 else math.nan


class RunningStats:
    """Whole-run count, mean, standard deviation, min and max (Welford)."""

    __slots__ = ("_m2", "count", "max", "mean", "min")

    def __init__(self) -> None:
        self.count = 0
        self.mean = math.nan
        self._m2 = 0.0
        self.min = math.inf
        self.max = -math.inf

    def add(self, value: float) -> None:
        self.count += 1
        if self.count == 1:
            self.mean = value
        else:
            delta = value - self.mean
            self.mean += delta / self.count
            self._m2 += delta * (value - self.mean)
        if value < self.min:
            self.min = value
        if value > self.max:
            self.max = value

    @property
    def std(self) -> float:
        return math.sqrt(self._m2 / (self.count - 1)) if self.count > 1 else math.nan


class LogHistogram:
    """Quantiles of positive values from logarithmically spaced bins.

    Bins grow by ``ratio`` from ``low`` to ``high``; a quantile is reported as
    the geometric centre of its bin, so its relative error is below
    ``(ratio - 1) / 2``. Values outside the range land in the end bins.
    """

    def __init__(self, low: float = 1e-6, high: float = 100.0, ratio: float = 1.02) -> None:
        if not (0.0 < low < high) or ratio <= 1.0:
            raise ValueError("LogHistogram needs 0 < low < high and ratio > 1")
        bin_count = math.ceil(math.log(high / low) / math.log(ratio))
        self._log_low = math.log(low)
        self._log_ratio = math.log(ratio)
        self._counts = np.zeros(bin_count + 2, dtype=np.int64)  # + underflow and overflow bins
        self._low = low
        self._ratio = ratio

    @property
    def count(self) -> int:
        return int(self._counts.sum())

    def add_many(self, values: np.ndarray) -> None:
        values = np.asarray(values, dtype=np.float64).reshape(-1)
        values = values[np.isfinite(values)]
        if values.size == 0:
            return
        with np.errstate(divide="ignore"):
            index = np.floor((np.log(np.maximum(values, 1e-300)) - self._log_low) / self._log_ratio).astype(np.int64) + 1
        np.clip(index, 0, self._counts.size - 1, out=index)
        self._counts += np.bincount(index, minlength=self._counts.size)

    def quantile(self, q: float) -> float:
        """The value below which a fraction ``q`` of samples lie (NaN if empty)."""
        if not 0.0 <= q <= 1.0:
            raise ValueError(f"q must be in [0, 1], got {q}")
        total = self.count
        if total == 0:
            return math.nan
        cumulative = np.cumsum(self._counts)
        index = int(np.searchsorted(cumulative, max(1, math.ceil(q * total))))
        if index == 0:
            return self._low
        if index == self._counts.size - 1:
            return self._low * self._ratio ** (self._counts.size - 2)
        return self._low * self._ratio ** (index - 1 + 0.5)

    def reset(self) -> None:
        self._counts[:] = 0
