"""The supervisor's obstacle rule: no filtered setpoint enters an obstacle's exclusion zone, for any input in range."""

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from gcs.config.models import BreachAction
from gcs.obstacles import Box, Cylinder, ObstacleSet
from gcs.safety import Command, ObstacleIntrusion, Rule, SafetyIntervention, SafetySetupError, Supervisor
from gcs.safety.limits import clip_norm

from .builders import ARENA, PERIOD_S, SEPARATION_M, make_safety, snapshot

PROPERTY_SETTINGS = settings(max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
ROUNDING_M = 1e-9

PILLAR = Cylinder("pillar", (1.5, 2.0), 0.3, 0.0, 2.5)
LOW_BOX = Box("table", (2.4, 0.6, 0.0), (3.4, 1.6, 0.9))
HANGING_BOX = Box("lamp", (0.4, 2.8, 1.4), (1.2, 3.6, 2.5))
SHORT_PILLAR = Cylinder("post", (3.0, 3.0), 0.25, 0.0, 1.2)
OBSTACLES = ObstacleSet.of([PILLAR, LOW_BOX, HANGING_BOX, SHORT_PILLAR])


def make_supervisor(period_s=PERIOD_S, radii_m=None, **changes):
    return Supervisor(make_safety(**changes), ARENA, period_s, SEPARATION_M, obstacles=OBSTACLES, vehicle_radii_m=radii_m)


@st.composite
def swarms(draw, min_count=1, max_count=6):
    """(supervisor, positions in the fence outside every zone, velocities, desired, previous setpoints, airborne)."""
    count = draw(st.integers(min_count, max_count))
    radii = draw(hnp.arrays(float, (count,), elements=st.floats(0.02, 0.15)))
    supervisor = make_supervisor(
        period_s=draw(st.sampled_from([0.05, 0.1, 0.25])),
        radii_m=radii,
        max_speed_mps=draw(st.floats(0.3, 3.0)),
        max_accel_mps2=draw(st.floats(0.5, 20.0)),
        geofence_margin_m=draw(st.floats(0.0, 0.3)),
        return_speed_mps=draw(st.floats(0.1, 1.0)),
        obstacle_margin_m=draw(st.floats(0.0, 0.3)),
        breach_action=draw(st.sampled_from(list(BreachAction))),
        downdraft={"enabled": draw(st.booleans()), "radius_m": draw(st.floats(0.1, 0.5)), "vertical_m": draw(st.floats(0.3, 1.5))},
    )
    fence = supervisor.fence
    unit = draw(hnp.arrays(float, (count, 3), elements=st.floats(0.0, 1.0)))
    positions = fence.low_m + unit * (fence.high_m - fence.low_m)
    velocities = draw(hnp.arrays(float, (count, 3), elements=st.floats(-5.0, 5.0)))
    desired = draw(hnp.arrays(float, (count, 3), elements=st.floats(-20.0, 20.0)))
    previous = clip_norm(draw(hnp.arrays(float, (count, 3), elements=st.floats(-5.0, 5.0))), supervisor.safety.max_speed_mps)
    airborne = draw(hnp.arrays(bool, (count,)))
    return supervisor, positions, velocities, desired, previous, airborne


def run(supervisor, positions, velocities, desired, previous, airborne):
    state = supervisor.initial_state(len(positions)).with_changes(setpoints_mps=np.where(airborne[:, None], previous, 0.0))
    velocities = np.where(airborne[:, None], velocities, 0.0)
    return supervisor.filter(snapshot(positions, velocities_mps=velocities, airborne=airborne), desired, state)


def zone_gaps(supervisor, positions):
    gaps, _ = supervisor.obstacles.gaps(positions)
    return gaps


@PROPERTY_SETTINGS
@given(swarms())
def test_no_filtered_setpoint_enters_an_obstacle_within_one_period(swarm):
    supervisor, positions, *_ = swarm
    assume(np.all(zone_gaps(supervisor, positions) >= 0.0))
    decision = run(*swarm)
    after = positions + decision.setpoints_mps * supervisor.period_s
    assert np.all(zone_gaps(supervisor, after) >= -ROUNDING_M)


@PROPERTY_SETTINGS
@given(swarms())
def test_a_vehicle_inside_a_zone_goes_no_deeper_into_it(swarm):
    supervisor, positions, *_ = swarm
    gaps = zone_gaps(supervisor, positions)
    assume(np.any(gaps < 0.0))
    decision = run(*swarm)
    after = positions + decision.setpoints_mps * supervisor.period_s
    inside = gaps < 0.0
    # the zone the vehicle is inside: its gap does not shrink (convexity: the distance grows along the normal)
    assert np.all(zone_gaps(supervisor, after)[inside] >= gaps[inside] - ROUNDING_M)


@PROPERTY_SETTINGS
@given(swarms())
def test_the_obstacle_rule_never_breaks_the_speed_limit_or_the_fence(swarm):
    supervisor, positions, *_ = swarm
    airborne = swarm[-1]
    decision = run(*swarm)
    speeds = np.linalg.norm(decision.setpoints_mps, axis=1)
    assert np.all(speeds <= supervisor.safety.max_speed_mps + 1e-9)
    after = positions + decision.setpoints_mps * supervisor.period_s
    fence = supervisor.fence
    assert np.all(np.all((after >= fence.low_m - ROUNDING_M) & (after <= fence.high_m + ROUNDING_M), axis=1)[airborne])


def test_a_vehicle_flying_at_a_pillar_is_braked_and_the_rule_says_so():
    supervisor = make_supervisor(radii_m=[0.05], max_accel_mps2=20.0)
    start = np.array([[1.5, 1.4, 1.0]])  # 0.6 m south of the pillar's axis, 0.1 m from its zone (0.3 + 0.05 + 0.15)
    decision = supervisor.filter(snapshot(start), np.array([[0.0, 1.0, 0.0]]), supervisor.initial_state(1))
    exclusion = supervisor.obstacles
    expected_mps = float(exclusion.approach_speed_mps(np.array(0.1)))
    np.testing.assert_allclose(decision.setpoints_mps, [[0.0, expected_mps, 0.0]], atol=1e-12)
    assert [event.rule for event in decision.events if isinstance(event, SafetyIntervention)] == [Rule.OBSTACLE]
    assert decision.state.intervention_counts[Rule.OBSTACLE] == 1


def test_a_vehicle_may_slide_along_a_face_and_fly_away_from_it():
    supervisor = make_supervisor(radii_m=[0.05], max_accel_mps2=100.0)
    on_surface = snapshot([[2.2 - 1e-9, 1.1, 0.5]])  # at the table's zone (0.2 m west of it), level with its middle
    state = supervisor.initial_state(1)
    along = supervisor.filter(on_surface, np.array([[0.0, 0.5, 0.1]]), state)
    np.testing.assert_allclose(along.setpoints_mps, [[0.0, 0.5, 0.1]])
    away = supervisor.filter(on_surface, np.array([[-0.5, 0.0, 0.0]]), state)
    np.testing.assert_allclose(away.setpoints_mps, [[-0.5, 0.0, 0.0]])
    into = supervisor.filter(on_surface, np.array([[0.5, 0.3, 0.0]]), state)
    np.testing.assert_allclose(into.setpoints_mps, [[0.0, 0.3, 0.0]], atol=1e-8)


def test_a_vehicle_inside_a_zone_flies_out_and_an_event_names_the_obstacle():
    supervisor = make_supervisor(radii_m=[0.05, 0.05])
    positions = np.array([[1.5, 2.45, 1.0], [0.5, 0.5, 1.0]])  # the first 0.45 m from the pillar's axis: inside its 0.5 m zone
    state = supervisor.initial_state(2)
    decision = supervisor.filter(snapshot(positions), np.array([[0.0, -0.5, 0.0], [0.0, 0.0, 0.0]]), state)
    intrusions = [event for event in decision.events if isinstance(event, ObstacleIntrusion)]
    assert [(event.vehicle_id, event.obstacle) for event in intrusions] == [("v0", "pillar")]
    assert abs(intrusions[0].depth_m - 0.05) < 1e-9
    assert decision.setpoints_mps[0, 1] > 0.0, "it is sent out through the nearest side, north"
    assert decision.command_of(0) is Command.FLY
    again = supervisor.filter(snapshot(positions, time_s=0.1), np.zeros((2, 3)), decision.state)
    assert not [event for event in again.events if isinstance(event, ObstacleIntrusion)], "one event when it enters, not every tick"


@PROPERTY_SETTINGS
@given(st.floats(0.0, 5.0), st.floats(0.1, 30.0), st.floats(0.05, 1.0))
def test_the_approach_speed_brakes_exactly_to_the_surface(gap_m, decel_mps2, response_s):
    exclusion = make_supervisor(period_s=0.05, max_accel_mps2=decel_mps2).obstacles
    exclusion = type(exclusion)(OBSTACLES, np.zeros(1), 0.05, decel_mps2, max(response_s, 0.05), 0.3)
    speed = float(exclusion.approach_speed_mps(np.array(gap_m)))
    travelled_m = speed * exclusion.response_s + speed**2 / (2.0 * decel_mps2)
    assert abs(travelled_m - gap_m) <= 1e-9 * max(1.0, gap_m)
    assert speed * exclusion.period_s <= gap_m + 1e-12


def test_without_obstacles_the_rule_does_not_run():
    plain = Supervisor(make_safety(), ARENA, PERIOD_S, SEPARATION_M)
    empty = Supervisor(make_safety(), ARENA, PERIOD_S, SEPARATION_M, obstacles=ObstacleSet.of([]))
    for supervisor in (plain, empty):
        assert Rule.OBSTACLE not in supervisor.rules
        assert Rule.OBSTACLE not in supervisor.initial_state(2).intervention_counts
    assert Rule.OBSTACLE in make_supervisor().rules


def test_unknown_positions_are_not_bounded_and_give_finite_setpoints():
    supervisor = make_supervisor(radii_m=[0.05, 0.05])
    positions = np.array([[np.nan, np.nan, np.nan], [1.5, 1.2, 1.0]])
    decision = supervisor.filter(snapshot(positions), np.ones((2, 3)), supervisor.initial_state(2))
    assert np.all(np.isfinite(decision.setpoints_mps))


def test_a_take_off_climbing_into_an_obstacle_is_held_before_it_enters():
    supervisor = make_supervisor(radii_m=[0.05, 0.05])
    under_lamp = [0.8, 3.2, 1.15]  # the lamp's zone starts 0.2 m below its bottom (1.4 m): 0.05 m above
    clear = [3.5, 3.5, 1.0]
    climbing = np.array([[0.0, 0.0, 0.8], [0.0, 0.0, 0.8]])
    decision = supervisor.watch(snapshot([under_lamp, clear], velocities_mps=climbing), supervisor.initial_state(2))
    assert [decision.command_of(0), decision.command_of(1)] == [Command.HOLD, Command.FLY]
    (event,) = [event for event in decision.events if isinstance(event, ObstacleIntrusion)]
    assert event.vehicle_id == "v0" and event.obstacle == "lamp" and "one period on: holding" in event.reason
    again = supervisor.watch(snapshot([under_lamp, clear], time_s=0.1, velocities_mps=climbing), decision.state)
    assert not [event for event in again.events if isinstance(event, ObstacleIntrusion)]


def test_one_radius_per_vehicle_or_none():
    with pytest.raises(SafetySetupError, match="vehicle_radii_m has 2 radii for 3 vehicles"):
        make_supervisor(radii_m=[0.05, 0.05]).initial_state(3)
    assert make_supervisor().initial_state(3).vehicle_count == 3
