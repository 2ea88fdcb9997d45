"""The separation guard: its envelope, hand-worked cases, its pairs, and its place in the supervisor."""

import numpy as np
import pytest

from gcs.config.models import ArenaConfig, BreachAction
from gcs.safety import Command, SafetySetupError, Supervisor, pairs
from gcs.safety.guard import SeparationGuard, closing_speeds_mps, pair_units
from gcs.safety.rules import Rule
from gcs.safety.supervisor import GUARD_VEHICLE_RESPONSE_S

from .builders import (
    ARENA,
    PERIOD_S,
    SEPARATION_M,
    events_of,
    make_safety,
    make_supervisor,
    snapshot,
)

GUARD_DISTANCE_M = 0.5 * SEPARATION_M  # the default d_min of make_supervisor()
BRAKE_MPS2 = 4.0  # the default max_accel_mps2 of SafetyConfig
RESPONSE_S = PERIOD_S + GUARD_VEHICLE_RESPONSE_S
Y_M, Z_M = 2.0, 1.0


def guard(**changes) -> SeparationGuard:
    settings = {
        "guard_distance_m": GUARD_DISTANCE_M,
        "brake_decel_mps2": BRAKE_MPS2,
        "response_s": RESPONSE_S,
        "max_speed_mps": 1.0,
        "opening_speed_mps": 0.3,
    }
    settings.update(changes)
    return SeparationGuard(**settings)


def on_a_line(*xs: float) -> np.ndarray:
    return np.array([[x, Y_M, Z_M] for x in xs])


def east(*speeds: float) -> np.ndarray:
    return np.array([[speed, 0.0, 0.0] for speed in speeds])


def flying(xs, velocities, desired=None, *, supervisor=None, link_ok=None, **changes):
    """One tick of vehicles on an east-west line that already fly ``velocities`` (setpoints and measured)."""
    supervisor = supervisor or make_supervisor(downdraft={"enabled": False}, **changes)
    velocities = np.asarray(velocities, dtype=float)
    state = supervisor.initial_state(len(xs)).with_changes(setpoints_mps=velocities)
    shot = snapshot(on_a_line(*xs), velocities_mps=velocities, link_ok=link_ok)
    return supervisor.filter(shot, velocities if desired is None else desired, state)


def closing_of(setpoints_mps: np.ndarray, positions_m: np.ndarray, first: int, second: int) -> float:
    unit, _ = pair_units(positions_m, np.array([first]), np.array([second]))
    return float(closing_speeds_mps(setpoints_mps, np.array([first]), np.array([second]), unit)[0])


# ------------------------------------------------------------------ envelope


def test_the_limit_is_the_speed_that_stops_the_pair_at_the_guard_distance():
    """Flown for T then braked at A, a pair closing at c_max stops exactly at d_min."""
    g = guard()
    distances = np.array([0.3, 0.5, 1.0, 2.0])
    limit = g.limit_mps(distances)
    stopping_m = limit * RESPONSE_S + limit**2 / (2.0 * BRAKE_MPS2)
    np.testing.assert_allclose(stopping_m, distances - GUARD_DISTANCE_M, rtol=1e-12)
    assert np.all(np.diff(limit) > 0.0)


def test_the_limit_is_zero_at_and_inside_the_guard_distance():
    np.testing.assert_array_equal(guard().limit_mps(np.array([0.0, 0.1, GUARD_DISTANCE_M])), 0.0)


def test_a_pair_measured_closing_faster_than_its_setpoints_gets_the_tighter_limit():
    g = guard()
    distance = np.array([1.0])
    measured = np.array([2.0])
    expected = np.sqrt(2.0 * BRAKE_MPS2 * (1.0 - GUARD_DISTANCE_M - 2.0 * RESPONSE_S))
    np.testing.assert_allclose(g.limit_mps(distance, measured), [expected])
    assert g.limit_mps(distance, measured)[0] < g.limit_mps(distance)[0]
    np.testing.assert_array_equal(g.limit_mps(distance, -measured), g.limit_mps(distance))  # opening now: no tighter


def test_inside_the_guard_distance_the_target_opens_the_gap():
    g = guard()
    limit = g.limit_mps(np.array([0.2, 0.24]))
    target = g.target_mps(np.array([0.2, 0.24]), limit)
    np.testing.assert_allclose(target, [-min(0.3, 0.05 / RESPONSE_S), -0.01 / RESPONSE_S])


def test_the_reach_is_where_the_limit_reaches_a_closing_speed():
    g = guard()
    for closing in (0.5, 2.0, 6.0):
        np.testing.assert_allclose(g.limit_mps(g.reach_m(closing)), closing, rtol=1e-12)


# ---------------------------------------------------------------- hand cases


def test_a_head_on_pair_is_slowed_to_the_envelope_half_each():
    xs = (1.4, 2.6)  # 1.2 m apart, closing at 2 m/s
    decision = flying(xs, east(1.0, -1.0))
    limit = np.sqrt(2.0 * BRAKE_MPS2 * (1.2 - GUARD_DISTANCE_M - 2.0 * RESPONSE_S))  # the measured closing decides
    np.testing.assert_allclose(decision.setpoints_mps, east(limit / 2.0, -limit / 2.0), atol=1e-9)
    assert closing_of(decision.setpoints_mps, on_a_line(*xs), 0, 1) <= limit + 1e-9
    guard_events = [event for event in events_of(decision, "safety_intervention") if event.rule == Rule.SEPARATION_GUARD]
    assert [event.vehicle_id for event in guard_events] == ["v0", "v1"]
    assert guard_events[0].setpoint_before == (1.0, 0.0, 0.0)
    assert guard_events[0].setpoint_after == pytest.approx((limit / 2.0, 0.0, 0.0))
    assert decision.state.intervention_counts[Rule.SEPARATION_GUARD] == 2


def test_a_pair_starting_from_rest_gets_the_commanded_envelope():
    xs = (1.7, 2.3)  # 0.6 m apart, nobody moving yet
    supervisor = make_supervisor(downdraft={"enabled": False}, max_accel_mps2=40.0)  # the request passes the accel limit
    decision = supervisor.filter(snapshot(on_a_line(*xs)), east(1.0, -1.0), supervisor.initial_state(2))
    expected = guard(brake_decel_mps2=40.0).limit_mps(np.array([0.6]))[0]
    assert expected < 2.0
    np.testing.assert_allclose(decision.setpoints_mps, east(expected / 2.0, -expected / 2.0), atol=1e-9)


def test_a_receding_pair_is_untouched():
    decision = flying((1.9, 2.1), east(-1.0, 1.0))
    np.testing.assert_array_equal(decision.setpoints_mps, east(-1.0, 1.0))
    assert not [event for event in decision.events if getattr(event, "rule", None) == Rule.SEPARATION_GUARD]
    assert decision.state.intervention_counts[Rule.SEPARATION_GUARD] == 0


def test_a_pair_inside_the_guard_distance_is_pushed_apart():
    xs = (1.9, 2.05)  # 0.15 m apart, inside d_min = 0.25 m, asking to close further
    supervisor = make_supervisor(downdraft={"enabled": False})
    decision = supervisor.filter(snapshot(on_a_line(*xs)), east(0.5, -0.5), supervisor.initial_state(2))
    opening = min(0.3, (GUARD_DISTANCE_M - 0.15) / RESPONSE_S)  # the escape speed is return_speed_mps = 0.3
    np.testing.assert_allclose(decision.setpoints_mps, east(-opening / 2.0, opening / 2.0), atol=1e-9)
    assert closing_of(decision.setpoints_mps, on_a_line(*xs), 0, 1) < 0.0


def test_three_in_a_line_the_middle_one_standing_still_is_not_pushed():
    xs = (1.4, 2.0, 2.6)
    decision = flying(xs, east(1.0, 0.0, -1.0))
    limit = np.sqrt(2.0 * BRAKE_MPS2 * (0.6 - GUARD_DISTANCE_M - 1.0 * RESPONSE_S))
    np.testing.assert_allclose(decision.setpoints_mps, east(limit, 0.0, -limit), atol=1e-9)


def test_three_in_a_line_all_moving_every_pair_keeps_its_limit():
    xs = (1.4, 2.0, 2.55)
    velocities = east(1.0, -0.6, -1.0)
    decision = flying(xs, velocities)
    g = make_supervisor(downdraft={"enabled": False}).guard
    positions = on_a_line(*xs)
    for first, second in ((0, 1), (0, 2), (1, 2)):
        unit, distance = pair_units(positions, np.array([first]), np.array([second]))
        measured = closing_speeds_mps(velocities, np.array([first]), np.array([second]), unit)
        limit = g.limit_mps(distance, measured)[0]
        assert closing_of(decision.setpoints_mps, positions, first, second) <= limit + 1e-9
    assert np.all(np.linalg.norm(decision.setpoints_mps, axis=1) <= 1.0 + 1e-12)


def test_against_an_obstacle_the_steered_vehicle_takes_all_of_it():
    xs = (1.4, 2.0)
    decision = flying(xs, east(1.0, 0.0), link_ok=[True, False])
    assert decision.commands.tolist() == [Command.FLY, Command.HOLD]
    limit = np.sqrt(2.0 * BRAKE_MPS2 * (0.6 - GUARD_DISTANCE_M - 1.0 * RESPONSE_S))
    np.testing.assert_allclose(decision.setpoints_mps, east(limit, 0.0), atol=1e-9)


def test_an_obstacle_drifting_in_too_fast_makes_the_steered_vehicle_fly_away():
    supervisor = make_supervisor(downdraft={"enabled": False})
    xs = (1.6, 2.2)
    state = supervisor.initial_state(2)
    shot = snapshot(on_a_line(*xs), velocities_mps=east(0.0, -1.5), link_ok=[True, False])
    decision = supervisor.filter(shot, east(0.3, 0.0), state)
    np.testing.assert_allclose(decision.setpoints_mps, east(-1.0, 0.0), atol=1e-9)  # away at the speed limit


def test_the_guard_may_break_the_acceleration_limit_but_never_the_speed_limit():
    decision = flying((1.6, 2.4), east(1.0, -1.0))  # measured closing 2 m/s, 0.8 m apart: no room to close at all
    np.testing.assert_allclose(decision.setpoints_mps, 0.0, atol=1e-12)
    change_mps = np.linalg.norm(decision.setpoints_mps - east(1.0, -1.0), axis=1)
    assert np.all(change_mps > 4.0 * PERIOD_S)


def test_pushes_stay_inside_the_fence():
    xs = (0.21, 0.36)  # the fence starts at x = 0.2 m; 0.15 m apart
    supervisor = make_supervisor(downdraft={"enabled": False})
    decision = supervisor.filter(snapshot(on_a_line(*xs)), np.zeros((2, 3)), supervisor.initial_state(2))
    after = on_a_line(*xs) + decision.setpoints_mps * PERIOD_S
    assert np.all(after[:, 0] >= supervisor.fence.low_m[0] - 1e-12)
    assert decision.setpoints_mps[1, 0] > 0.0  # the free one opens the gap
    assert closing_of(decision.setpoints_mps, on_a_line(*xs), 0, 1) < 0.0


def test_a_vehicle_flying_back_into_the_fence_is_an_obstacle_to_the_guard():
    supervisor = make_supervisor(downdraft={"enabled": False}, breach_action=BreachAction.RETURN)
    positions = np.array([[0.1, Y_M, Z_M], [0.5, Y_M, Z_M]])  # the first is outside the fence (x < 0.2 m)
    state = supervisor.initial_state(2).with_changes(setpoints_mps=east(0.0, -1.0))
    decision = supervisor.filter(snapshot(positions, velocities_mps=east(0.0, -1.0)), east(0.0, -1.0), state)
    returned = supervisor.fence.return_velocity(positions[:1], supervisor.return_speed_mps, PERIOD_S)[0]
    np.testing.assert_allclose(decision.setpoints_mps[0], returned)
    unit, distance = pair_units(positions, np.array([0]), np.array([1]))
    limit = supervisor.guard.limit_mps(distance, closing_speeds_mps(east(0.0, -1.0), np.array([0]), np.array([1]), unit))[0]
    assert closing_of(decision.setpoints_mps, positions, 0, 1) <= limit + 1e-9


def test_vehicles_at_different_heights_are_guarded_in_three_dimensions():
    positions = np.array([[2.0, 2.0, 1.0], [2.3, 2.3, 1.3]])
    supervisor = make_supervisor(downdraft={"enabled": False}, max_accel_mps2=40.0)
    toward = (positions[1] - positions[0]) / np.linalg.norm(positions[1] - positions[0])
    decision = supervisor.filter(snapshot(positions), np.stack([toward, -toward]), supervisor.initial_state(2))
    limit = supervisor.guard.limit_mps(np.array([np.linalg.norm(positions[1] - positions[0])]))[0]
    assert closing_of(decision.setpoints_mps, positions, 0, 1) == pytest.approx(limit, abs=1e-9)
    np.testing.assert_allclose(np.cross(decision.setpoints_mps, toward), 0.0, atol=1e-12)  # still along the line


# ------------------------------------------------------- the supervisor's rule


def test_separation_guard_false_switches_the_rule_off():
    supervisor = make_supervisor(downdraft={"enabled": False}, separation_guard=False)
    assert supervisor.guard is None and Rule.SEPARATION_GUARD not in supervisor.rules
    decision = flying((1.6, 2.4), east(1.0, -1.0), supervisor=supervisor)
    np.testing.assert_array_equal(decision.setpoints_mps, east(1.0, -1.0))
    assert Rule.SEPARATION_GUARD not in decision.state.intervention_counts


def test_the_guard_runs_between_the_acceleration_limit_and_the_geofence():
    supervisor = make_supervisor()
    assert supervisor.rules == (Rule.SPEED_LIMIT, Rule.ACCEL_LIMIT, Rule.SEPARATION_GUARD, Rule.GEOFENCE, Rule.DOWNDRAFT)


def test_defaults_follow_the_settings():
    supervisor = make_supervisor(max_accel_mps2=3.0, separation_m=0.6)
    assert supervisor.guard.guard_distance_m == pytest.approx(0.3)
    assert supervisor.guard.brake_decel_mps2 == pytest.approx(3.0)
    assert supervisor.guard.response_s == pytest.approx(PERIOD_S + GUARD_VEHICLE_RESPONSE_S)
    chosen = make_supervisor(guard_distance_m=0.15, guard_decel_mps2=2.0, guard_response_s=0.5, guard_rounds=3)
    assert (chosen.guard.guard_distance_m, chosen.guard.brake_decel_mps2, chosen.guard.response_s, chosen.guard.max_rounds) == (
        0.15,
        2.0,
        0.5,
        3,
    )


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("guard_distance_m", 0.0),
        ("guard_distance_m", float("nan")),
        ("guard_decel_mps2", -1.0),
        ("guard_response_s", float("inf")),
        ("guard_rounds", 0),
    ],
)
def test_bad_guard_settings_are_named(option, value):
    with pytest.raises(SafetySetupError, match=option):
        Supervisor(make_safety(), ARENA, PERIOD_S, SEPARATION_M, **{option: value})


def test_grounded_pairs_are_left_alone():
    supervisor = make_supervisor(downdraft={"enabled": False})
    shot = snapshot(on_a_line(1.9, 2.0), airborne=[False, False])
    decision = supervisor.filter(shot, east(1.0, -1.0), supervisor.initial_state(2))
    np.testing.assert_array_equal(decision.setpoints_mps, 0.0)
    assert decision.state.intervention_counts[Rule.SEPARATION_GUARD] == 0


# -------------------------------------------------------------------- pairs


@pytest.mark.parametrize("fast_speed_mps", [0.0, 3.0])
def test_candidate_pairs_hold_every_pair_any_bounded_setpoint_could_push_over_its_limit(fast_speed_mps):
    """Brute force over all pairs: a pair left out keeps its limit whatever the setpoints within the bound.

    With ``fast_speed_mps`` some vehicles (steered and obstacles) move faster than the steered bound,
    so the search around fast vehicles runs too.
    """
    rng = np.random.default_rng(11)
    g = guard(max_speed_mps=1.0)
    checked_near_the_reach = 0
    searched_alone = 0  # vehicles too fast for the shared near pairs
    for _ in range(25):
        count = 80
        positions = rng.random((count, 3)) * np.array([5.0, 5.0, 2.0])
        adjustable = rng.random(count) < 0.7
        measured = rng.normal(0.0, 0.4, (count, 3))
        fast = rng.random(count) < 0.1
        measured[fast] *= (
            fast_speed_mps / np.maximum(np.linalg.norm(measured[fast], axis=1, keepdims=True), 1e-12) if fast_speed_mps else 1.0
        )
        obstacle_v = measured
        setpoints = rng.normal(0.0, 0.6, (count, 3))
        near = pairs.pairs_within(positions, g.near_radius_m(setpoints, positions, obstacle_v, measured, adjustable))
        listed = g.candidate_pairs(setpoints, positions, obstacle_v, measured, adjustable, near)
        bounds = g.vehicle_speed_bounds_mps(setpoints, positions, obstacle_v, measured, adjustable)
        searched_alone += int(np.sum(bounds > g.shared_bound_mps(setpoints, adjustable, bounds)))
        listed_keys = set((listed.first * count + listed.second).tolist())
        bound = g.speed_bound_mps(setpoints, adjustable)
        first, second = np.triu_indices(count, k=1)
        involved = adjustable[first] | adjustable[second]
        first, second = first[involved], second[involved]
        unit, distance = pair_units(positions, first, second)
        limit = g.limit_mps(distance, closing_speeds_mps(measured, first, second, unit))
        unlisted = np.array([key not in listed_keys for key in (first * count + second).tolist()])
        for _ in range(6):  # setpoints anywhere within the bound, many right at it
            direction = rng.normal(size=(count, 3))
            length = bound * np.minimum(rng.random((count, 1)) * 2.0, 1.0)
            trial = np.where(adjustable[:, None], direction / np.linalg.norm(direction, axis=1, keepdims=True) * length, obstacle_v)
            closing = closing_speeds_mps(trial, first, second, unit)
            assert np.all(closing[unlisted] <= limit[unlisted] + 1e-12)
        checked_near_the_reach += int(np.sum(unlisted & (limit < 3.0 * bound)))
    assert checked_near_the_reach > 50
    assert (searched_alone > 0) == (fast_speed_mps > 0.0)


def test_the_guard_does_not_depend_on_which_pair_search_ran(monkeypatch):
    supervisor = make_supervisor(arena=ArenaConfig(max_m=(12.0, 12.0, 3.0)))
    rng = np.random.default_rng(12)
    count = 400
    positions = supervisor.fence.low_m + rng.random((count, 3)) * (supervisor.fence.high_m - supervisor.fence.low_m)
    velocities = rng.normal(0.0, 0.8, (count, 3))
    desired = rng.normal(0.0, 1.5, (count, 3))
    state = supervisor.initial_state(count).with_changes(setpoints_mps=np.clip(velocities, -0.5, 0.5))
    shot = snapshot(positions, velocities_mps=velocities, link_ok=rng.random(count) < 0.95)
    decisions = []
    for minimum in (0, 10**9):
        monkeypatch.setattr(pairs, "NEIGHBOUR_SEARCH_MIN_VEHICLES", minimum)
        decisions.append(supervisor.filter(shot, desired, state))
    neighbour, everything = decisions
    np.testing.assert_array_equal(neighbour.setpoints_mps, everything.setpoints_mps)
    assert neighbour.events == everything.events
    assert neighbour.state.intervention_counts[Rule.SEPARATION_GUARD] > 10
