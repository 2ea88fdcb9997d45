"""filter_moves: the sideways moves to a landing spot pass the supervisor's rules, and the landing latch stays."""

import numpy as np

from gcs.obstacles import Box, ObstacleSet
from gcs.safety import Command, Rule, Supervisor
from gcs.safety.landing_moves import filter_moves
from tests.safety.builders import ARENA, PERIOD_S, SEPARATION_M, make_safety, make_supervisor, snapshot

IDS = ("v0", "v1", "v2")


def _landing(supervisor, count=3):
    state, _ = supervisor.land_all(supervisor.initial_state(count), 0.0, IDS[:count])
    return state


def test_only_the_movers_are_steered_and_every_latch_is_back_afterwards():
    supervisor = make_supervisor()
    state = _landing(supervisor)
    positions = [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0], [1.0, 3.0, 1.0]]
    desired = np.array([[0.2, 0.0, 0.0], [0.2, 0.0, 0.0], [0.0, 0.2, 0.0]])
    moving = np.array([True, False, False])
    decision = filter_moves(supervisor, snapshot(positions), desired, state, moving)
    assert decision.commands.tolist() == [Command.FLY, Command.LAND, Command.LAND]
    assert np.allclose(decision.setpoints_mps[0], [0.2, 0.0, 0.0]) and not decision.setpoints_mps[1:].any()
    assert decision.state.latched_commands.tolist() == [Command.LAND] * 3
    assert decision.state.operator_mode is state.operator_mode


def test_a_move_toward_a_hovering_vehicle_is_braked_by_the_separation_guard():
    supervisor = make_supervisor()
    state = _landing(supervisor, 2)
    positions = [[1.0, 1.0, 1.0], [1.3, 1.0, 1.0]]  # 0.05 m outside the guard's 0.25 m
    decision = filter_moves(
        supervisor, snapshot(positions, ids=IDS[:2]), np.array([[0.5, 0.0, 0.0], [0.0, 0.0, 0.0]]), state, [True, False]
    )
    assert decision.setpoints_mps[0, 0] < 0.5, "braked"
    assert 0.3 - decision.setpoints_mps[0, 0] * PERIOD_S > 0.25, "the gap stays open one period on"
    assert decision.state.intervention_counts[Rule.SEPARATION_GUARD] == 1


def test_a_move_into_an_obstacle_is_slowed_to_stop_at_its_zone():
    crate = ObstacleSet.of([Box("crate", (1.2, 0.5, 0.0), (2.0, 1.5, 2.0))])  # its zone starts at x = 1.2 - 0.05 - 0.15
    supervisor = Supervisor(make_safety(), ARENA, PERIOD_S, SEPARATION_M, obstacles=crate, vehicle_radii_m=[0.05])
    state = _landing(supervisor, 1)
    decision = filter_moves(supervisor, snapshot([[0.9, 1.0, 1.0]], ids=IDS[:1]), np.array([[1.0, 0.0, 0.0]]), state, [True])
    assert 0.0 < decision.setpoints_mps[0, 0] < 1.0, "slowed, not stopped"
    assert 0.9 + decision.setpoints_mps[0, 0] * PERIOD_S < 1.0, "still outside the zone one period on"
    assert decision.state.intervention_counts[Rule.OBSTACLE] == 1


def test_a_stale_pose_stops_the_move_and_an_emergency_stop_is_never_lifted():
    supervisor = make_supervisor()
    state = _landing(supervisor, 2)
    stale = snapshot([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]], ids=IDS[:2], pose_age_s=[1.0, 0.0])
    decision = filter_moves(supervisor, stale, np.full((2, 3), 0.1), state, [True, True])
    assert decision.commands.tolist() == [Command.HOLD, Command.FLY]
    assert decision.state.latched_commands.tolist() == [Command.LAND, Command.LAND]
    stopped, _ = supervisor.emergency_stop(state, 0.0, IDS[:2])
    decision = filter_moves(
        supervisor, snapshot([[1.0, 1.0, 1.0], [3.0, 1.0, 1.0]], ids=IDS[:2]), np.full((2, 3), 0.1), stopped, [True, True]
    )
    assert decision.commands.tolist() == [Command.STOP, Command.STOP] and not decision.setpoints_mps.any()
