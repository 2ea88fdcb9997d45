"""Supervisor.watch: takeoff and landing, flown by the vehicles' own controllers."""

import numpy as np
import pytest

from gcs.config.models import BreachAction
from gcs.safety import Command, SafetyInputError

from .builders import events_of, make_supervisor, snapshot


def watch(supervisor, frames, **columns):
    """Watch ticks of the given positions (one list per tick); other snapshot columns per tick by keyword."""
    state = supervisor.initial_state(len(frames[0]))
    decisions = []
    for tick, positions in enumerate(frames):
        extra = {name: values[tick] for name, values in columns.items()}
        decision = supervisor.watch(snapshot(positions, time_s=0.1 * tick, **extra), state)
        state = decision.state
        decisions.append(decision)
    return decisions


def test_healthy_vehicles_fly_on_with_no_setpoints_and_no_intervention_counted():
    supervisor = make_supervisor()
    (decision,) = watch(supervisor, [[[1.0, 1.0, 0.5], [3.0, 3.0, 0.8]]])
    assert decision.commands.tolist() == [Command.FLY, Command.FLY]
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((2, 3)))
    assert decision.events == ()
    assert set(decision.state.intervention_counts.values()) == {0}


@pytest.mark.parametrize(
    ("breach_action", "command", "reported"),
    [
        (BreachAction.RETURN, Command.HOLD, BreachAction.HOLD),
        (BreachAction.HOLD, Command.HOLD, BreachAction.HOLD),
        (BreachAction.LAND, Command.LAND, BreachAction.LAND),
    ],
)
def test_outside_the_fence_holds_or_lands_since_no_return_setpoint_is_streamed(breach_action, command, reported):
    supervisor = make_supervisor(breach_action=breach_action)
    frames = [[[1.0, 1.0, 1.0], [3.95, 2.0, 1.0]], [[1.0, 1.0, 1.0], [3.5, 2.0, 1.0]]]
    decisions = watch(supervisor, frames)
    assert decisions[0].commands.tolist() == [Command.FLY, command]
    (breach,) = events_of(decisions[0], "geofence_breach")
    assert breach.vehicle_id == "v1" and breach.action is reported
    assert decisions[1].commands.tolist() == [Command.FLY, Command.LAND if command == Command.LAND else Command.FLY]


def test_the_vehicle_above_another_ones_column_is_held_until_the_column_is_clear():
    supervisor = make_supervisor(downdraft={"radius_m": 0.3, "vertical_m": 1.0})
    frames = [
        [[1.0, 1.0, 1.6], [1.1, 1.0, 1.0], [3.0, 3.0, 1.0]],
        [[1.0, 1.0, 1.6], [1.1, 1.0, 0.7], [3.0, 3.0, 1.0]],
        [[1.0, 1.0, 1.6], [1.1, 1.0, 0.0], [3.0, 3.0, 1.0]],
    ]
    decisions = watch(supervisor, frames, airborne=[[True] * 3, [True] * 3, [True, False, True]])
    assert [decision.commands.tolist() for decision in decisions] == [
        [Command.HOLD, Command.FLY, Command.FLY],
        [Command.HOLD, Command.FLY, Command.FLY],
        [Command.FLY, Command.HOLD, Command.FLY],  # the lower one has landed (on the ground: HOLD, nothing is sent)
    ]
    conflicts = [events_of(decision, "column_conflict") for decision in decisions]
    assert [len(found) for found in conflicts] == [1, 0, 0]
    (event,) = conflicts[0]
    assert (event.vehicle_id, event.other_id) == ("v0", "v1")
    assert event.horizontal_m == pytest.approx(0.1) and event.height_m == pytest.approx(0.6)
    assert decisions[1].state.column_held.tolist() == [True, False, False]


def test_the_column_hold_never_weakens_a_latched_landing_and_is_off_with_the_downdraft_rule():
    supervisor = make_supervisor()
    state = supervisor.initial_state(2)
    state, _ = supervisor.land_all(state, 0.0, ("v0", "v1"))
    decision = supervisor.watch(snapshot([[1.0, 1.0, 1.6], [1.1, 1.0, 1.0]]), state)
    assert decision.commands.tolist() == [Command.LAND, Command.LAND]
    assert events_of(decision, "column_conflict") == []
    off = make_supervisor(downdraft={"enabled": False})
    (decision,) = watch(off, [[[1.0, 1.0, 1.6], [1.1, 1.0, 1.0]]])
    assert decision.commands.tolist() == [Command.FLY, Command.FLY]


def test_per_vehicle_rules_act_in_the_watch_too():
    supervisor = make_supervisor(battery={"critical_v_per_cell": 3.3}, link={"degraded_for_s": 0.0})
    frames = [[[1.0, 1.0, 0.5], [2.0, 1.0, 0.5], [3.0, 1.0, 0.5], [1.0, 3.0, 0.5]]]
    (decision,) = watch(
        supervisor,
        frames,
        pose_age_s=[[0.6, 0.3, 0.0, 0.0]],
        battery_v_per_cell=[[3.9, 3.9, 3.2, 3.9]],
        link_quality=[[1.0, 1.0, 1.0, 0.1]],
    )
    # stale: held; braked: nothing is streamed, it goes on; critical battery: lands; degraded link: held
    assert decision.commands.tolist() == [Command.HOLD, Command.FLY, Command.LAND, Command.HOLD]
    assert {event.kind for event in decision.events} == {"pose_stale", "battery_critical", "link_degraded"}


def test_close_pairs_are_reported_and_a_filter_tick_can_follow_a_watch_tick():
    supervisor = make_supervisor()
    (decision,) = watch(supervisor, [[[1.0, 1.0, 1.0], [1.3, 1.0, 1.0]]])
    (warning,) = events_of(decision, "separation_warning")
    assert warning.distance_m == pytest.approx(0.3)
    after = supervisor.filter(snapshot([[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]], time_s=0.1), np.full((2, 3), 1.0), decision.state)
    np.testing.assert_allclose(np.linalg.norm(after.setpoints_mps, axis=1), 0.4)  # the accel limit starts from hovering


def test_watch_refuses_a_snapshot_of_another_swarm():
    supervisor = make_supervisor()
    with pytest.raises(SafetyInputError, match="snapshot has 1 vehicles but the state was made for 2"):
        supervisor.watch(snapshot([[1.0, 1.0, 1.0]]), supervisor.initial_state(2))


def test_below_the_fence_floor_is_the_way_up_and_down_but_above_the_ceiling_is_a_breach():
    supervisor = make_supervisor(floor_m=0.3, ceiling_m=2.0)
    (decision,) = watch(supervisor, [[[1.0, 1.0, 0.02], [3.0, 3.0, 0.15], [2.0, 2.0, 2.2]]])
    assert decision.commands.tolist() == [Command.FLY, Command.FLY, Command.HOLD]
    assert [event.vehicle_id for event in events_of(decision, "geofence_breach")] == ["v2"]


def test_the_column_event_names_the_nearest_vehicle_below():
    supervisor = make_supervisor(downdraft={"radius_m": 0.4, "vertical_m": 1.0})
    (decision,) = watch(supervisor, [[[1.0, 1.0, 1.8], [1.3, 1.0, 1.0], [1.0, 1.05, 1.2], [1.0, 1.35, 1.5]]])
    # v1 (0.30 m off), v2 (0.05 m) and v3 (0.35 m) are all in v0's column; v1 in v2's; v2 (0.30 m off) in v3's
    found = [(event.vehicle_id, event.other_id, round(event.horizontal_m, 6)) for event in events_of(decision, "column_conflict")]
    assert found == [("v0", "v2", 0.05), ("v2", "v1", round(float(np.hypot(0.3, 0.05)), 6)), ("v3", "v2", 0.3)]
    assert decision.commands.tolist() == [Command.HOLD, Command.FLY, Command.HOLD, Command.HOLD]  # only the lowest goes on


def test_the_watch_reports_no_brake_and_the_next_filter_tick_brakes_a_pose_still_too_old():
    supervisor = make_supervisor(pose_brake_s=0.25)
    (decision,) = watch(supervisor, [[[1.0, 1.0, 1.0]]], pose_age_s=[[0.3]])
    assert decision.commands.tolist() == [Command.FLY] and decision.events == ()
    after = supervisor.filter(snapshot([[1.0, 1.0, 1.0]], time_s=0.1, pose_age_s=[0.4]), np.full((1, 3), 0.3), decision.state)
    assert [event.action for event in events_of(after, "pose_stale")] == ["brake"]
    np.testing.assert_array_equal(after.setpoints_mps, np.zeros((1, 3)))
