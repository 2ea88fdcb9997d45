"""Running statistics with bounded memory."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mocap.stats import EwmaStats, LogHistogram, RunningStats


def test_running_stats_match_numpy():
    rng = np.random.default_rng(1)
    values = rng.normal(3.0, 2.0, size=1000)
    stats = RunningStats()
    for value in values:
        stats.add(float(value))
    assert stats.count == 1000
    assert stats.mean == pytest.approx(values.mean())
    assert stats.std == pytest.approx(values.std(ddof=1))
    assert (stats.min, stats.max) == (values.min(), values.max())
    assert math.isnan(RunningStats().std)


def test_ewma_tracks_a_changed_level_and_its_spread():
    rng = np.random.default_rng(2)
    stats = EwmaStats(alpha=0.05)
    for value in rng.normal(1.0, 0.1, size=2000):
        stats.add(float(value))
    assert stats.mean == pytest.approx(1.0, abs=0.05)
    assert stats.std == pytest.approx(0.1, rel=0.3)
    for _ in range(400):
        stats.add(5.0)
    assert stats.mean == pytest.approx(5.0, abs=1e-6)
    assert stats.std < 1e-3
    with pytest.raises(ValueError):
        EwmaStats(0.0)


def test_log_histogram_quantiles_within_bin_error():
    rng = np.random.default_rng(3)
    values = rng.lognormal(mean=math.log(5e-4), sigma=0.6, size=50_000)
    histogram = LogHistogram(ratio=1.02)
    for chunk in np.array_split(values, 7):
        histogram.add_many(chunk)
    assert histogram.count == values.size
    for q in (0.5, 0.9, 0.99):
        assert histogram.quantile(q) == pytest.approx(np.quantile(values, q), rel=0.02)
    histogram.add_many(np.array([math.nan, -1.0, 0.0, 1e9]))  # NaN ignored, the rest land in the end bins
    assert histogram.count == values.size + 3
    histogram.reset()
    assert math.isnan(histogram.quantile(0.5))
    with pytest.raises(ValueError):
        histogram.quantile(1.5)
