"""The dry run's geofence is the supervisor's geofence."""

from __future__ import annotations

import numpy as np
import pytest

from gcs.config.cross_checks import fence_of
from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.safety.errors import SafetySetupError
from gcs.safety.geofence import Geofence


def test_the_fence_is_the_supervisors_for_random_settings() -> None:
    rng = np.random.default_rng(8)
    empty = sound = 0
    for _ in range(300):
        low = rng.uniform(-5, 5, 3)
        arena = ArenaConfig(min_m=tuple(low), max_m=tuple(low + rng.uniform(0.5, 6, 3)))
        ceiling = None if rng.random() < 0.3 else float(rng.uniform(0.1, 7))
        safety = SafetyConfig(geofence_margin_m=float(rng.uniform(0, 2)), floor_m=float(rng.uniform(0, 3)), ceiling_m=ceiling)
        fence = fence_of(arena, safety)
        if fence.empty:
            empty += 1
            with pytest.raises(SafetySetupError):
                Geofence.from_config(arena, safety)
        else:
            sound += 1
            supervisor_fence = Geofence.from_config(arena, safety)
            np.testing.assert_array_equal(fence.low_m, supervisor_fence.low_m)
            np.testing.assert_array_equal(fence.high_m, supervisor_fence.high_m)
    assert empty > 20 and sound > 20


def test_the_fence_says_what_sets_its_bottom_and_top() -> None:
    arena = ArenaConfig(max_m=(4.0, 4.0, 3.0))
    assert (fence_of(arena, SafetyConfig()).bottom_key, fence_of(arena, SafetyConfig()).top_key) == (
        "safety.floor_m",
        "safety.geofence_margin_m",
    )
    margin_only = fence_of(arena, SafetyConfig(geofence_margin_m=0.5, floor_m=0.1, ceiling_m=2.0))
    assert (margin_only.bottom_key, margin_only.top_key) == ("safety.geofence_margin_m", "safety.ceiling_m")
