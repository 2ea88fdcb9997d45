import numpy as np
import pytest

from gcs.config.models import ArenaConfig, BreachAction
from gcs.safety import Command, Geofence, SafetySetupError
from gcs.safety.rules import Rule

from .builders import ARENA, events_of, make_safety, make_supervisor, snapshot


def test_fence_is_the_arena_shrunk_by_the_margin_with_floor_and_ceiling():
    fence = Geofence.from_config(
        ArenaConfig(min_m=(-1.0, 0.0, 0.5), max_m=(3.0, 2.0, 4.0)), make_safety(geofence_margin_m=0.2, floor_m=0.6, ceiling_m=2.0)
    )
    np.testing.assert_allclose(fence.low_m, [-0.8, 0.2, 1.1])
    np.testing.assert_allclose(fence.high_m, [2.8, 1.8, 2.5])


def test_floor_below_the_margin_does_not_lower_the_fence():
    fence = Geofence.from_config(ARENA, make_safety(geofence_margin_m=0.5, floor_m=0.1))
    assert fence.low_m[2] == pytest.approx(0.5)


def test_an_empty_fence_is_a_setup_error_naming_the_axis():
    with pytest.raises(SafetySetupError, match="along z"):
        Geofence.from_config(ARENA, make_safety(floor_m=1.5, ceiling_m=1.0))
    with pytest.raises(SafetySetupError, match="along x"):
        Geofence.from_config(ArenaConfig(max_m=(0.3, 4.0, 2.0)), make_safety(geofence_margin_m=0.2))


def test_setpoint_toward_a_wall_is_clipped_per_axis_to_stop_at_the_wall():
    supervisor = make_supervisor(downdraft={"enabled": False}, max_accel_mps2=100.0)
    state = supervisor.initial_state(1)
    # fence x high is 3.8; 0.05 m to go in 0.1 s allows 0.5 m/s east; north is free.
    decision = supervisor.filter(snapshot([[3.75, 2.0, 1.0]]), np.array([[0.8, 0.5, 0.0]]), state)
    np.testing.assert_allclose(decision.setpoints_mps, [[0.5, 0.5, 0.0]])
    (event,) = events_of(decision, "safety_intervention")
    assert event.rule == Rule.GEOFENCE
    assert decision.commands.tolist() == [Command.FLY]


def test_floor_clips_descent():
    supervisor = make_supervisor(downdraft={"enabled": False}, max_accel_mps2=100.0, floor_m=0.3)
    decision = supervisor.filter(snapshot([[2.0, 2.0, 0.32]]), np.array([[0.0, 0.0, -1.0]]), supervisor.initial_state(1))
    np.testing.assert_allclose(decision.setpoints_mps, [[0.0, 0.0, -0.2]])


def test_breach_return_flies_back_toward_the_nearest_inside_point():
    supervisor = make_supervisor(downdraft={"enabled": False}, breach_action=BreachAction.RETURN, return_speed_mps=0.3)
    state = supervisor.initial_state(1)
    decision = supervisor.filter(snapshot([[3.95, 2.0, 1.0]]), np.array([[1.0, 1.0, 0.0]]), state)
    np.testing.assert_allclose(decision.setpoints_mps, [[-0.3, 0.0, 0.0]])
    assert decision.commands.tolist() == [Command.FLY]
    (breach,) = events_of(decision, "geofence_breach")
    assert breach.action is BreachAction.RETURN
    assert breach.position_m == (3.95, 2.0, 1.0)
    assert decision.state.breached.tolist() == [True]


def test_breach_return_does_not_overshoot_the_fence():
    supervisor = make_supervisor(downdraft={"enabled": False}, return_speed_mps=0.5)
    decision = supervisor.filter(snapshot([[3.81, 2.0, 1.0]]), np.zeros((1, 3)), supervisor.initial_state(1))
    np.testing.assert_allclose(decision.setpoints_mps, [[-0.1, 0.0, 0.0]], atol=1e-12)


def test_breach_event_only_when_the_breach_starts_and_again_after_returning():
    supervisor = make_supervisor(downdraft={"enabled": False})
    state = supervisor.initial_state(1)
    kinds = []
    for tick, x in enumerate([3.9, 3.85, 3.5, 3.9]):
        decision = supervisor.filter(snapshot([[x, 2.0, 1.0]], time_s=0.1 * tick), np.zeros((1, 3)), state)
        state = decision.state
        kinds.append(len(events_of(decision, "geofence_breach")))
    assert kinds == [1, 0, 0, 1]


def test_breach_hold_holds_the_vehicle():
    supervisor = make_supervisor(downdraft={"enabled": False}, breach_action=BreachAction.HOLD)
    decision = supervisor.filter(snapshot([[2.0, 2.0, 0.1]]), np.array([[0.0, 0.0, 1.0]]), supervisor.initial_state(1))
    assert decision.commands.tolist() == [Command.HOLD]
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((1, 3)))
    assert events_of(decision, "geofence_breach")[0].action is BreachAction.HOLD


def test_breach_land_lands_and_latches_even_when_back_inside():
    supervisor = make_supervisor(downdraft={"enabled": False}, breach_action=BreachAction.LAND)
    state = supervisor.initial_state(1)
    decision = supervisor.filter(snapshot([[0.1, 2.0, 1.0]]), np.zeros((1, 3)), state)
    assert decision.commands.tolist() == [Command.LAND]
    decision = supervisor.filter(snapshot([[2.0, 2.0, 1.0]], time_s=0.1), np.array([[0.5, 0.0, 0.0]]), decision.state)
    assert decision.commands.tolist() == [Command.LAND]
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((1, 3)))


def test_grounded_vehicles_outside_the_fence_are_no_breach():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot([[2.0, 2.0, 0.0]], airborne=[False]), np.array([[1.0, 0.0, 1.0]]), supervisor.initial_state(1))
    assert events_of(decision, "geofence_breach") == []
    assert decision.commands.tolist() == [Command.HOLD]
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((1, 3)))


def test_ceiling_is_a_bound():
    supervisor = make_supervisor(downdraft={"enabled": False}, ceiling_m=1.5, max_accel_mps2=100.0)
    decision = supervisor.filter(snapshot([[2.0, 2.0, 1.45]]), np.array([[0.0, 0.0, 1.0]]), supervisor.initial_state(1))
    np.testing.assert_allclose(decision.setpoints_mps, [[0.0, 0.0, 0.5]])
