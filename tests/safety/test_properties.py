"""Property tests: the supervisor's guarantees hold for any input in range."""

import json

import numpy as np
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gcs.config.models import BreachAction
from gcs.safety import Command
from gcs.safety.limits import clip_norm

from .builders import (
    ARENA,
    ROUNDING_M,
    exact_violations,
    make_supervisor,
    snapshot,
    violations_with_margin,
)

PROPERTY_SETTINGS = settings(max_examples=120, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])

unit_floats = st.floats(0.0, 1.0, allow_nan=False)
speeds = st.floats(-5.0, 5.0, allow_nan=False)


@st.composite
def supervisors(draw):
    period_s = draw(st.sampled_from([0.05, 0.1, 0.25]))
    settings_ = {
        "max_speed_mps": draw(st.floats(0.3, 3.0)),
        "max_accel_mps2": draw(st.floats(0.5, 20.0)),
        "geofence_margin_m": draw(st.floats(0.0, 0.5)),
        "return_speed_mps": draw(st.floats(0.1, 1.0)),
        "breach_action": draw(st.sampled_from(list(BreachAction))),
        "downdraft": {"enabled": True, "radius_m": draw(st.floats(0.1, 0.6)), "vertical_m": draw(st.floats(0.3, 1.5))},
    }
    return make_supervisor(period_s=period_s, **settings_)


@st.composite
def swarms(draw, min_count=2, max_count=8):
    """(supervisor, positions inside the fence, velocities, desired, previous setpoints, airborne)."""
    supervisor = draw(supervisors())
    count = draw(st.integers(min_count, max_count))
    fence = supervisor.fence
    unit = draw(hnp.arrays(float, (count, 3), elements=unit_floats))
    positions = np.clip(fence.low_m + unit * (fence.high_m - fence.low_m), fence.low_m, fence.high_m)
    velocities = draw(hnp.arrays(float, (count, 3), elements=speeds))
    desired = draw(hnp.arrays(float, (count, 3), elements=st.floats(-20.0, 20.0)))
    previous = clip_norm(draw(hnp.arrays(float, (count, 3), elements=speeds)), supervisor.safety.max_speed_mps)
    airborne = draw(hnp.arrays(bool, (count,)))
    return supervisor, positions, velocities, desired, previous, airborne


def run(supervisor, positions, velocities, desired, previous, airborne):
    state = supervisor.initial_state(len(positions)).with_changes(setpoints_mps=np.where(airborne[:, None], previous, 0.0))
    # vehicles not steered are predicted with their measured velocity: keep grounded ones still
    velocities = np.where(airborne[:, None], velocities, 0.0)
    return supervisor.filter(snapshot(positions, velocities_mps=velocities, airborne=airborne), desired, state)


@PROPERTY_SETTINGS
@given(swarms(min_count=1))
def test_every_airborne_vehicle_stays_inside_the_fence_for_one_period(swarm):
    supervisor, positions, *_ = swarm
    airborne = swarm[-1]
    decision = run(*swarm)
    after = positions + decision.setpoints_mps * supervisor.period_s
    fence = supervisor.fence
    inside = np.all((after >= fence.low_m - ROUNDING_M) & (after <= fence.high_m + ROUNDING_M), axis=1)
    assert np.all(inside[airborne])


@PROPERTY_SETTINGS
@given(swarms())
def test_no_downdraft_violation_is_created_within_one_period(swarm):
    supervisor, positions, *_ = swarm
    column = supervisor.safety.downdraft
    assume(not exact_violations(positions, column.radius_m, column.vertical_m).any())
    decision = run(*swarm)
    after = positions + decision.setpoints_mps * supervisor.period_s
    assert not violations_with_margin(after, column.radius_m, column.vertical_m).any()


@st.composite
def stacked_pairs(draw):
    """A supervisor and two airborne vehicles, the second inside the first's column."""
    supervisor = draw(supervisors())
    fence = supervisor.fence
    column = supervisor.safety.downdraft
    assume(np.all(fence.high_m[:2] - fence.low_m[:2] > 2.0 * column.radius_m))
    upper = fence.low_m + draw(hnp.arrays(float, (3,), elements=unit_floats)) * (fence.high_m - fence.low_m)
    angle = draw(st.floats(0.0, 2.0 * np.pi))
    distance = draw(st.floats(0.0, 0.999)) * column.radius_m
    drop = draw(st.floats(0.001, 0.999)) * column.vertical_m
    lower = upper + np.array([distance * np.cos(angle), distance * np.sin(angle), -drop])
    positions = np.stack([upper, lower])
    assume(np.all((positions >= fence.low_m) & (positions <= fence.high_m)))
    assume(exact_violations(positions, column.radius_m, column.vertical_m)[0, 1])
    velocities = draw(hnp.arrays(float, (2, 3), elements=speeds))
    desired = draw(hnp.arrays(float, (2, 3), elements=st.floats(-20.0, 20.0)))
    previous = clip_norm(draw(hnp.arrays(float, (2, 3), elements=speeds)), supervisor.safety.max_speed_mps)
    return supervisor, positions, velocities, desired, previous


@PROPERTY_SETTINGS
@given(stacked_pairs())
def test_a_vehicle_inside_a_column_is_moved_out_sideways(pair):
    supervisor, positions, velocities, desired, previous = pair
    decision = run(supervisor, positions, velocities, desired, previous, np.ones(2, dtype=bool))
    upper_v, lower_v = decision.setpoints_mps
    assert lower_v[2] <= 0.0, "the lower vehicle climbs toward the upper one"
    assert upper_v[2] >= 0.0, "the upper vehicle descends toward the lower one"
    after = positions + decision.setpoints_mps * supervisor.period_s
    horizontal_before = np.hypot(*(positions[1, :2] - positions[0, :2]))
    horizontal_after = np.hypot(*(after[1, :2] - after[0, :2]))
    assert horizontal_after > horizontal_before


@PROPERTY_SETTINGS
@given(
    supervisors(),
    st.integers(1, 6).flatmap(
        lambda count: st.tuples(
            hnp.arrays(float, (count, 3), elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
            hnp.arrays(float, (count, 3), elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
            hnp.arrays(float, (count, 3), elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
            hnp.arrays(float, (count,), elements=st.floats(allow_nan=True, allow_infinity=True, width=32)),
            hnp.arrays(bool, (count,)),
            hnp.arrays(bool, (count,)),
        )
    ),
)
def test_outputs_are_always_finite_and_events_json_ready(supervisor, arrays):
    positions, velocities, desired, ages, link_ok, airborne = arrays
    state = supervisor.initial_state(len(positions))
    for tick in range(2):
        decision = supervisor.filter(
            snapshot(positions, time_s=tick * 0.1, velocities_mps=velocities, pose_age_s=ages, link_ok=link_ok, airborne=airborne),
            desired,
            state,
        )
        state = decision.state
        assert np.all(np.isfinite(decision.setpoints_mps))
        assert set(decision.commands.tolist()) <= {command.value for command in Command}
        speeds_ = np.linalg.norm(decision.setpoints_mps, axis=1)
        assert np.all(speeds_ <= supervisor.safety.max_speed_mps * (1 + 1e-9))
        for event in decision.events:
            json.dumps(event.to_record(), allow_nan=False)


@PROPERTY_SETTINGS
@given(
    swarms(min_count=1, max_count=5),
    st.sampled_from(["land_all", "emergency_stop"]),
    st.integers(0, 3),
    st.lists(hnp.arrays(float, (5, 3), elements=st.floats(-10.0, 10.0)), min_size=5, max_size=5),
)
def test_operator_actions_latch(swarm, action, action_tick, later_desired):
    supervisor, positions, velocities, _, _, airborne = swarm
    count = len(positions)
    state = supervisor.initial_state(count)
    ids = tuple(f"v{index}" for index in range(count))
    expected = Command.LAND if action == "land_all" else Command.STOP
    for tick, requested in enumerate(later_desired):
        if tick == action_tick:
            state, events = getattr(supervisor, action)(state, tick * 0.1, ids)
            assert [event.kind for event in events] == ["operator_action"]
            assert np.all(state.latched_commands == expected)
        decision = supervisor.filter(
            snapshot(positions, time_s=tick * 0.1, velocities_mps=velocities, airborne=airborne), requested[:count], state
        )
        state = decision.state
        if tick >= action_tick:
            assert np.all(decision.commands == expected)
            assert np.all(decision.setpoints_mps == 0.0)


@settings(max_examples=40, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(swarms(min_count=2, max_count=6), st.lists(hnp.arrays(float, (6, 3), elements=st.floats(-5.0, 5.0)), min_size=6, max_size=6))
def test_closed_loop_flight_keeps_the_fence_and_creates_no_column_violation(swarm, desired_per_tick):
    """Vehicles that track their setpoints exactly, tick after tick."""
    supervisor, positions, _, _, _, _ = swarm
    column = supervisor.safety.downdraft
    assume(not exact_violations(positions, column.radius_m, column.vertical_m).any())
    count = len(positions)
    state = supervisor.initial_state(count)
    fence = supervisor.fence
    for tick, desired in enumerate(desired_per_tick):
        decision = supervisor.filter(snapshot(positions, time_s=tick * supervisor.period_s), desired[:count], state)
        state = decision.state
        new_positions = positions + decision.setpoints_mps * supervisor.period_s
        assert np.all(new_positions >= fence.low_m - 1e-6) and np.all(new_positions <= fence.high_m + 1e-6)
        assert not violations_with_margin(new_positions, column.radius_m, column.vertical_m, margin_m=1e-6).any()
        positions = new_positions
    assert ARENA.contains(tuple(positions[0]))
