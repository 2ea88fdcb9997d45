"""The stale-pose brake: zero setpoint with command FLY from pose_brake_s, then hold and land as before."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from gcs.config.loader import MissionFileError, parse_mission
from gcs.config.models import SafetyConfig
from gcs.safety import Command
from gcs.safety.rules import Rule

from .builders import events_of, make_supervisor, snapshot

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"


def fly(supervisor, ages, desired=0.2):
    state = supervisor.initial_state(1)
    decisions = []
    for tick, age in enumerate(ages):
        decision = supervisor.filter(snapshot([[1.0, 2.0, 1.0]], time_s=0.1 * tick, pose_age_s=[age]), np.full((1, 3), desired), state)
        state = decision.state
        decisions.append(decision)
    return decisions


def test_a_pose_older_than_pose_brake_s_brakes_with_fly_and_zero_setpoint_then_recovers():
    supervisor = make_supervisor(pose_brake_s=0.25, pose_timeout_s=0.5, pose_loss_land_s=2.0)
    decisions = fly(supervisor, [0.0, 0.3, 0.35, 0.0])
    assert [decision.commands.tolist() for decision in decisions] == [[Command.FLY]] * 4
    assert decisions[0].setpoints_mps[0, 0] > 0.0
    np.testing.assert_array_equal(decisions[1].setpoints_mps, np.zeros((1, 3)))
    np.testing.assert_array_equal(decisions[2].setpoints_mps, np.zeros((1, 3)))
    assert decisions[3].setpoints_mps[0, 0] > 0.0
    brakes = [events_of(decision, "pose_stale") for decision in decisions]
    assert [len(found) for found in brakes] == [0, 1, 0, 0]
    assert brakes[1][0].action == "brake" and brakes[1][0].age_s == 0.3
    assert len(events_of(decisions[3], "pose_recovered")) == 1
    assert decisions[2].state.pose_braked.tolist() == [True] and decisions[3].state.pose_braked.tolist() == [False]


def test_after_the_brake_come_the_hold_and_the_landing():
    supervisor = make_supervisor(pose_brake_s=0.25, pose_timeout_s=0.5, pose_loss_land_s=2.0)
    decisions = fly(supervisor, [0.3, 0.6, 2.5, 0.0])
    assert [decision.commands.tolist()[0] for decision in decisions] == [Command.FLY, Command.HOLD, Command.LAND, Command.LAND]
    assert [event.action for decision in decisions for event in events_of(decision, "pose_stale")] == ["brake", "hold", "land"]


def test_a_braked_vehicle_is_an_obstacle_at_its_last_position_like_a_held_one():
    supervisor = make_supervisor()
    positions = [[1.0, 2.0, 1.0], [1.35, 2.0, 1.0]]
    desired = np.array([[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    state = supervisor.filter(snapshot(positions), desired, supervisor.initial_state(2)).state
    braked = supervisor.filter(snapshot(positions, time_s=0.1, pose_age_s=[0.3, 0.0]), desired, state)
    held = supervisor.filter(snapshot(positions, time_s=0.1, pose_age_s=[0.6, 0.0]), desired, state)
    assert braked.commands.tolist() == [Command.FLY, Command.FLY] and held.commands.tolist() == [Command.HOLD, Command.FLY]
    np.testing.assert_array_equal(braked.setpoints_mps, held.setpoints_mps)
    guarded = braked.state.intervention_counts[Rule.SEPARATION_GUARD] - state.intervention_counts[Rule.SEPARATION_GUARD]
    assert (
        guarded == 1 and braked.setpoints_mps[1, 0] > -0.4
    )  # the other one is slowed down for it (the accel limit alone would allow about -0.7)


def test_pose_brake_s_must_be_below_pose_timeout_s():
    with pytest.raises(ValidationError, match=r"safety\.pose_brake_s: must be less than safety\.pose_timeout_s"):
        SafetyConfig(pose_brake_s=0.5, pose_timeout_s=0.5)
    text = EXAMPLE.read_text().replace("pose_timeout_s: 0.5", "pose_timeout_s: 0.2")
    with pytest.raises(MissionFileError) as error:
        parse_mission(text)
    assert "safety.pose_brake_s: must be less than safety.pose_timeout_s (0.2), got 0.25" in error.value.report()
    with pytest.raises(ValidationError, match=r"safety\.pose_loss_land_s: must be at least safety\.pose_timeout_s"):
        SafetyConfig(pose_timeout_s=0.5, pose_loss_land_s=0.4)


@settings(max_examples=100, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(ages=st.lists(st.one_of(st.floats(0.0, 3.0), st.just(float("inf"))), min_size=1, max_size=30), brake_s=st.floats(0.05, 0.45))
def test_brake_window_is_fly_with_zero_setpoint_and_one_event_per_onset(ages, brake_s):
    supervisor = make_supervisor(pose_brake_s=brake_s, pose_timeout_s=0.5, pose_loss_land_s=2.0)
    decisions = fly(supervisor, ages)
    braked_before, landed = False, False
    for age, decision in zip(ages, decisions, strict=True):
        command = Command(int(decision.commands[0]))
        landed = landed or age > 2.0
        braking = brake_s < age <= 0.5
        if landed:
            assert command == Command.LAND
        elif braking:
            assert command == Command.FLY
            np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((1, 3)))
        brake_events = [event for event in events_of(decision, "pose_stale") if event.action == "brake"]
        assert len(brake_events) <= 1
        if brake_events:
            assert braking and not braked_before
        braked_before = bool(decision.state.pose_braked[0])
        assert braked_before == (braking and not landed) or landed
