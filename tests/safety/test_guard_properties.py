"""Property tests of the separation guard: for any swarm in range, no pair closes faster than its limit."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gcs.config.models import BreachAction
from gcs.safety.guard import SeparationGuard, closing_speeds_mps, pair_units
from gcs.safety.limits import clip_norm

from .builders import (
    ROUNDING_M,
    exact_violations,
    make_supervisor,
    violations_with_margin,
)
from .test_properties import run

GUARD_SETTINGS = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
TOLERANCE_MPS = 1e-6


@pytest.fixture
def guard_spy(monkeypatch):
    """Records what every ``SeparationGuard.apply`` call was given and returned."""
    calls = []
    original = SeparationGuard.apply

    def apply(self, v_mps, obstacle_v_mps, adjustable, box_low, box_high, pairs):
        result = original(self, v_mps, obstacle_v_mps, adjustable, box_low, box_high, pairs)
        calls.append(
            {
                "guard": self,
                "given": v_mps,
                "result": result,
                "obstacle_v": obstacle_v_mps,
                "adjustable": adjustable,
                "box": (box_low, box_high),
                "pairs": pairs,
            }
        )
        return result

    monkeypatch.setattr(SeparationGuard, "apply", apply)
    return calls


@st.composite
def guarded_supervisors(draw, downdraft: bool | None = None):
    period_s = draw(st.sampled_from([0.05, 0.1, 0.25]))
    enabled = draw(st.booleans()) if downdraft is None else downdraft
    return make_supervisor(
        period_s=period_s,
        separation_m=draw(st.floats(0.2, 1.0)),
        max_speed_mps=draw(st.floats(0.3, 3.0)),
        max_accel_mps2=draw(st.floats(0.5, 20.0)),
        geofence_margin_m=draw(st.floats(0.0, 0.5)),
        return_speed_mps=draw(st.floats(0.1, 1.0)),
        breach_action=draw(st.sampled_from(list(BreachAction))),
        downdraft={"enabled": enabled, "radius_m": draw(st.floats(0.1, 0.6)), "vertical_m": draw(st.floats(0.3, 1.5))},
        guard_distance_m=draw(st.floats(0.05, 0.6)),
        guard_response_s=draw(st.floats(0.02, 0.6)),
        guard_rounds=draw(st.integers(1, 8)),
    )


@st.composite
def crowded_swarms(draw, downdraft: bool | None = None, min_count=2, max_count=9):
    """Swarms packed around one point inside the fence, so most pairs are within the guard's reach."""
    supervisor = draw(guarded_supervisors(downdraft))
    fence = supervisor.fence
    count = draw(st.integers(min_count, max_count))
    centre = fence.low_m + draw(hnp.arrays(float, (3,), elements=st.floats(0.0, 1.0))) * (fence.high_m - fence.low_m)
    spread_m = draw(st.floats(0.05, 1.5))
    offsets = draw(hnp.arrays(float, (count, 3), elements=st.floats(-1.0, 1.0))) * spread_m
    positions = np.clip(centre + offsets, fence.low_m, fence.high_m)
    speed = supervisor.safety.max_speed_mps
    velocities = draw(hnp.arrays(float, (count, 3), elements=st.floats(-1.5, 1.5))) * speed
    desired = draw(hnp.arrays(float, (count, 3), elements=st.floats(-3.0, 3.0))) * speed
    previous = clip_norm(draw(hnp.arrays(float, (count, 3), elements=st.floats(-1.0, 1.0))) * speed, speed)
    airborne = draw(hnp.arrays(bool, (count,), elements=st.sampled_from([True, True, True, False])))  # mostly flying
    return supervisor, positions, velocities, desired, previous, airborne


def all_pairs_limits(supervisor, positions, measured_mps, airborne):
    """Every pair with an airborne vehicle, by brute force: (first, second, unit, limit)."""
    first, second = np.triu_indices(len(positions), k=1)
    keep = airborne[first] | airborne[second]
    first, second = first[keep], second[keep]
    unit, distance = pair_units(positions, first, second)
    limit = supervisor.guard.limit_mps(distance, closing_speeds_mps(measured_mps, first, second, unit))
    return first, second, unit, limit


@settings(
    GUARD_SETTINGS, suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
)  # the spy is cleared per example
@given(crowded_swarms())
def test_after_the_guard_every_candidate_pair_closes_no_faster_than_its_limit(guard_spy, swarm):
    guard_spy.clear()
    decision = run(*swarm)
    assert np.all(np.isfinite(decision.setpoints_mps))
    if not guard_spy:
        assert not swarm[-1].any(), "the guard runs whenever a vehicle is steered"
        return
    (call,) = guard_spy
    result, pairs, adjustable = call["result"], call["pairs"], call["adjustable"]
    box_low, box_high = call["box"]
    changed = adjustable & np.any(result != call["given"], axis=1)
    assert np.all((result[changed] >= box_low[changed]) & (result[changed] <= box_high[changed])), "a changed setpoint is inside the box"
    fenced = np.clip(result, box_low, box_high)  # what the geofence rule makes of the rows the guard left alone
    v = np.where(adjustable[:, None], fenced, call["obstacle_v"])
    closing = closing_speeds_mps(v, pairs.first, pairs.second, pairs.unit)
    assert np.all(closing <= pairs.limit_mps + TOLERANCE_MPS)
    assert np.all(np.isfinite(result))
    speeds = np.linalg.norm(result[adjustable], axis=1)
    assert np.all(speeds <= swarm[0].safety.max_speed_mps * (1 + 1e-9))


@GUARD_SETTINGS
@given(crowded_swarms(downdraft=False))
def test_no_pair_in_the_whole_swarm_closes_faster_than_its_limit(swarm):
    """Brute force over all pairs of the supervisor's final setpoints: no pair is missed and the fence clip undoes nothing."""
    supervisor, positions, velocities, _, _, airborne = swarm
    decision = run(*swarm)
    measured = np.where(airborne[:, None], velocities, 0.0)  # as run() hands them over
    flown = np.where(airborne[:, None], decision.setpoints_mps, measured)
    first, second, unit, limit = all_pairs_limits(supervisor, positions, measured, airborne)
    closing = closing_speeds_mps(flown, first, second, unit)
    assert np.all(closing <= limit + TOLERANCE_MPS)


@GUARD_SETTINGS
@given(crowded_swarms(downdraft=True))
def test_with_the_guard_the_fence_and_the_downdraft_rule_still_hold(swarm):
    supervisor, positions, *_ = swarm
    airborne = swarm[-1]
    column = supervisor.safety.downdraft
    decision = run(*swarm)
    assert np.all(np.isfinite(decision.setpoints_mps))
    assert np.all(np.linalg.norm(decision.setpoints_mps, axis=1) <= supervisor.safety.max_speed_mps * (1 + 1e-9))
    after = positions + decision.setpoints_mps * supervisor.period_s
    fence = supervisor.fence
    inside = np.all((after >= fence.low_m - ROUNDING_M) & (after <= fence.high_m + ROUNDING_M), axis=1)
    assert np.all(inside[airborne])
    assume(not exact_violations(positions, column.radius_m, column.vertical_m).any())
    assert not violations_with_margin(after, column.radius_m, column.vertical_m).any()


def test_crowded_swarms_run_the_fallback_and_still_keep_every_limit(guard_spy, monkeypatch):
    """One round only: the rounds leave pairs above their limit, so the fallback has to finish the job."""
    fallbacks = {"stopped_a_vehicle": 0}
    original = SeparationGuard._fall_back

    def fall_back(self, v, *args, **kwargs):
        result = original(self, v, *args, **kwargs)
        fallbacks["stopped_a_vehicle"] += bool(np.any(np.all(result == 0.0, axis=1) & np.any(v != 0.0, axis=1)))
        return result

    monkeypatch.setattr(SeparationGuard, "_fall_back", fall_back)
    rng = np.random.default_rng(21)
    for _ in range(40):
        supervisor = make_supervisor(downdraft={"enabled": False}, guard_rounds=1, max_accel_mps2=20.0)
        count = 12
        positions = np.array([2.0, 2.0, 1.2]) + rng.uniform(-0.35, 0.35, (count, 3))
        velocities = rng.normal(0.0, 0.7, (count, 3))
        airborne = np.ones(count, dtype=bool)
        guard_spy.clear()
        decision = run(supervisor, positions, velocities, rng.normal(0.0, 2.0, (count, 3)), clip_norm(velocities, 1.0), airborne)
        first, second, unit, limit = all_pairs_limits(supervisor, positions, velocities, airborne)
        assert np.all(closing_speeds_mps(decision.setpoints_mps, first, second, unit) <= limit + TOLERANCE_MPS)
    assert fallbacks["stopped_a_vehicle"] > 0
