import math

import numpy as np
import pytest

from drivers.state import FlightState, LinkState, VehicleState
from gcs.safety import (
    Command,
    SafetyInputError,
    SafetySetupError,
    Supervisor,
    SwarmSnapshot,
)
from gcs.safety.rules import Rule

from .builders import ARENA, events_of, make_safety, make_supervisor, snapshot


def test_nan_desired_is_dropped_counted_and_reported_once():
    supervisor = make_supervisor()
    state = supervisor.initial_state(2)
    desired = np.array([[np.nan, 0.0, 0.0], [0.2, 0.0, 0.0]])
    counts = []
    for tick in range(3):
        decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]], time_s=0.1 * tick), desired, state)
        state = decision.state
        counts.append(len(events_of(decision, "malformed_input")))
        np.testing.assert_array_equal(decision.setpoints_mps[0], np.zeros(3))
        assert decision.setpoints_mps[1, 0] == pytest.approx(0.2)
    assert counts == [1, 0, 0]
    assert state.dropped_inputs == 3
    (event,) = events_of(
        supervisor.filter(snapshot([[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]]), desired, supervisor.initial_state(2)), "malformed_input"
    )
    assert event.fields == ("desired",) and event.vehicle_id == "v0"


def test_nan_position_keeps_the_last_known_one_and_ages_the_pose():
    supervisor = make_supervisor(pose_timeout_s=0.5, pose_loss_land_s=2.0)
    state = supervisor.initial_state(1)
    decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0]], time_s=0.0), np.zeros((1, 3)), state)
    state = decision.state
    for time_s, expected in ((0.3, Command.FLY), (0.6, Command.HOLD), (2.5, Command.LAND)):
        decision = supervisor.filter(snapshot([[np.nan, 1.0, 1.0]], time_s=time_s), np.zeros((1, 3)), state)
        state = decision.state
        assert decision.commands.tolist() == [expected]
        np.testing.assert_array_equal(state.last_positions_m, [[1.0, 1.0, 1.0]])


def test_a_vehicle_never_seen_is_landed_and_its_event_is_json_safe():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot([[np.nan, np.nan, np.nan]], pose_age_s=[np.inf]), np.zeros((1, 3)), supervisor.initial_state(1))
    assert decision.commands.tolist() == [Command.LAND]
    (event,) = events_of(decision, "pose_stale")
    assert event.age_s is None


def test_negative_pose_age_is_malformed():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0]], pose_age_s=[-1.0]), np.zeros((1, 3)), supervisor.initial_state(1))
    (event,) = events_of(decision, "malformed_input")
    assert event.fields == ("pose_age",)


def test_shape_errors_name_the_field():
    supervisor = make_supervisor()
    with pytest.raises(SafetyInputError, match="positions_m must have shape"):
        snapshot([[1.0, 1.0]])
    with pytest.raises(SafetyInputError, match="desired_mps must have shape"):
        supervisor.filter(snapshot([[1.0, 1.0, 1.0]]), np.zeros((2, 3)), supervisor.initial_state(1))
    with pytest.raises(SafetyInputError, match="state was made for 2"):
        supervisor.filter(snapshot([[1.0, 1.0, 1.0]]), np.zeros((1, 3)), supervisor.initial_state(2))
    with pytest.raises(SafetyInputError, match="unique"):
        SwarmSnapshot(0.0, ("a", "a"), np.zeros((2, 3)), np.zeros((2, 3)), np.zeros(2), np.ones(2, bool), np.ones(2, bool))
    with pytest.raises(SafetyInputError, match="time_s"):
        snapshot([[1.0, 1.0, 1.0]], time_s=math.nan)


def test_setup_errors_name_the_setting():
    with pytest.raises(SafetySetupError, match="period_s"):
        Supervisor(make_safety(), ARENA, 0.0, 0.5)
    with pytest.raises(SafetySetupError, match="separation_m"):
        Supervisor(make_safety(), ARENA, 0.1, float("nan"))
    with pytest.raises(SafetySetupError, match="escape_speed_mps"):
        Supervisor(make_safety(), ARENA, 0.1, 0.5, escape_speed_mps=-1.0)


def test_state_and_decision_arrays_are_read_only():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0]]), np.zeros((1, 3)), supervisor.initial_state(1))
    for array in (decision.setpoints_mps, decision.commands, decision.state.setpoints_mps, decision.state.latched_commands):
        with pytest.raises(ValueError):
            array[0] = 1
    with pytest.raises(TypeError):
        decision.state.intervention_counts[Rule.SPEED_LIMIT] = 5


def test_empty_swarm_is_fine():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot(np.zeros((0, 3))), np.zeros((0, 3)), supervisor.initial_state(0))
    assert decision.setpoints_mps.shape == (0, 3) and decision.events == ()


def test_snapshot_from_driver_states():
    states = [
        VehicleState(
            "a",
            time_s=9.8,
            position_m=(1.0, 2.0, 1.0),
            velocity_mps=(0.1, 0.0, 0.0),
            flight_state=FlightState.FLYING,
            link_state=LinkState.CONNECTED,
        ),
        VehicleState("b", time_s=9.0, flight_state=FlightState.LANDED, link_state=LinkState.LOST),
    ]
    shot = SwarmSnapshot.from_vehicle_states(10.0, states)
    assert shot.vehicle_ids == ("a", "b")
    np.testing.assert_allclose(shot.pose_age_s, [0.2, 1.0])
    assert shot.link_ok.tolist() == [True, False]
    assert shot.airborne.tolist() == [True, False]
    assert np.isnan(shot.positions_m[1]).all()
    mocap = SwarmSnapshot.from_vehicle_states(10.0, states, pose_time_s=[9.95, 9.95])
    np.testing.assert_allclose(mocap.pose_age_s, [0.05, 0.05])


def test_a_pose_age_a_hair_below_zero_is_rounding_not_malformed():
    supervisor = make_supervisor()
    time_s = 0.1 + 0.2  # 0.30000000000000004: a pose stamped this instant, the stamp computed another way
    age = 0.3 - time_s
    assert -1e-15 < age < 0.0
    state = supervisor.initial_state(1)
    for tick in range(3):
        decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0]], time_s=time_s + tick, pose_age_s=[age]), np.zeros((1, 3)), state)
        state = decision.state
        assert events_of(decision, "malformed_input") == []
    assert state.dropped_inputs == 0
    assert state.last_pose_time_s[0] == time_s + 2  # taken as age 0


def test_a_pose_stamped_in_the_future_beyond_the_tolerance_is_still_malformed():
    supervisor = make_supervisor()
    decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0]], pose_age_s=[-1e-4]), np.zeros((1, 3)), supervisor.initial_state(1))
    (event,) = events_of(decision, "malformed_input")
    assert event.fields == ("pose_age",) and decision.state.dropped_inputs == 1


def test_no_pose_yet_is_an_infinite_age_with_no_position_and_is_not_malformed():
    supervisor = make_supervisor()
    shot = snapshot([[np.nan, np.nan, np.nan], [np.nan, 1.0, 1.0]], pose_age_s=[np.inf, 0.0], airborne=[False, True])
    decision = supervisor.filter(shot, np.zeros((2, 3)), supervisor.initial_state(2))
    assert [event.vehicle_id for event in events_of(decision, "malformed_input")] == ["v1"]  # a fresh age needs a position
    assert decision.state.dropped_inputs == 1
