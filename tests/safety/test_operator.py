import numpy as np
import pytest

from gcs.safety import Command, OperatorMode, SafetyInputError

from .builders import events_of, make_supervisor, snapshot

POSITIONS = [[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]]
IDS = ("v0", "v1")


def test_land_all_is_immediate_latched_and_overrides_flying():
    supervisor = make_supervisor()
    state = supervisor.initial_state(2)
    state, events = supervisor.land_all(state, 1.5, IDS)
    assert state.latched_commands.tolist() == [Command.LAND, Command.LAND]
    assert state.operator_mode is OperatorMode.LAND_ALL
    (event,) = events
    assert (event.kind, event.action, event.vehicle_id, event.time_s, event.vehicle_ids) == ("operator_action", "land_all", None, 1.5, IDS)
    for tick in range(3):
        decision = supervisor.filter(snapshot(POSITIONS, time_s=2.0 + tick), np.ones((2, 3)), state)
        state = decision.state
        assert decision.commands.tolist() == [Command.LAND, Command.LAND]
        np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((2, 3)))


def test_emergency_stop_overrides_land_all_and_land_all_cannot_undo_it():
    supervisor = make_supervisor()
    state = supervisor.initial_state(2)
    state, _ = supervisor.land_all(state, 0.0, IDS)
    state, _ = supervisor.emergency_stop(state, 0.1, IDS)
    assert state.latched_commands.tolist() == [Command.STOP, Command.STOP]
    state, (event,) = supervisor.land_all(state, 0.2, IDS)
    assert state.operator_mode is OperatorMode.EMERGENCY_STOP
    assert state.latched_commands.tolist() == [Command.STOP, Command.STOP]
    assert "already latched" in event.reason


def test_monitors_keep_running_after_an_operator_action():
    supervisor = make_supervisor(separation_m=0.5)
    state, _ = supervisor.emergency_stop(supervisor.initial_state(2), 0.0, IDS)
    decision = supervisor.filter(snapshot([[1.0, 1.0, 1.0], [1.2, 1.0, 1.0]]), np.zeros((2, 3)), state)
    assert len(events_of(decision, "separation_warning")) == 1


def test_operator_action_with_the_wrong_vehicle_count_is_an_error():
    supervisor = make_supervisor()
    with pytest.raises(SafetyInputError, match="3 vehicle ids"):
        supervisor.land_all(supervisor.initial_state(2), 0.0, ("a", "b", "c"))


def test_summary_reports_counts_and_latches():
    supervisor = make_supervisor()
    state, _ = supervisor.land_all(supervisor.initial_state(2), 0.0, IDS)
    summary = supervisor.summary(state)
    assert summary["operator_mode"] == "land_all"
    assert summary["latched"] == {"land": 2, "stop": 0}
    assert summary["min_separation_m"] is None
    assert set(summary["intervention_counts"]) == {"speed_limit", "accel_limit", "separation_guard", "geofence", "downdraft"}
    unguarded = make_supervisor(separation_guard=False)
    assert set(unguarded.summary(unguarded.initial_state(2))["intervention_counts"]) == {
        "speed_limit",
        "accel_limit",
        "geofence",
        "downdraft",
    }
