"""The operator's per-vehicle actions and the paused search, in the supervisor (pure, no mission)."""

import numpy as np

from gcs.safety import Command

from .builders import make_supervisor, snapshot

POSITIONS = [[1.0, 1.0, 1.0], [3.0, 3.0, 1.0], [1.0, 3.0, 1.0]]
IDS = ("v0", "v1", "v2")
DESIRED = np.full((3, 3), 0.2)


def test_a_held_vehicle_gets_hold_and_no_setpoint_while_the_others_are_steered_until_it_is_resumed():
    supervisor = make_supervisor()
    state, (event,) = supervisor.hold_vehicle(supervisor.initial_state(3), 1.0, 1, "v1", held=True)
    assert (event.kind, event.action, event.vehicle_id, event.vehicle_ids) == ("operator_action", "hold", "v1", ("v1",))
    decision = supervisor.filter(snapshot(POSITIONS, time_s=1.1), DESIRED, state)
    assert decision.commands.tolist() == [Command.FLY, Command.HOLD, Command.FLY]
    np.testing.assert_array_equal(decision.setpoints_mps[1], np.zeros(3))
    assert np.all(np.abs(decision.setpoints_mps[[0, 2]]) > 0.0)
    state, (event,) = supervisor.hold_vehicle(decision.state, 1.2, 1, "v1", held=False)
    assert event.action == "resume"
    assert supervisor.filter(snapshot(POSITIONS, time_s=1.3), DESIRED, state).commands.tolist() == [Command.FLY] * 3


def test_a_hold_never_weakens_a_landing_and_landing_one_vehicle_leaves_the_others_flying():
    supervisor = make_supervisor()
    state, (event,) = supervisor.land_vehicle(supervisor.initial_state(3), 0.5, 2, "v2")
    assert (event.action, event.vehicle_id) == ("land", "v2")
    state, _ = supervisor.hold_vehicle(state, 0.6, 2, "v2", held=True)
    for tick in range(3):
        decision = supervisor.filter(snapshot(POSITIONS, time_s=0.7 + 0.1 * tick), DESIRED, state)
        state = decision.state
        assert decision.commands.tolist() == [Command.FLY, Command.FLY, Command.LAND]
    state, _ = supervisor.hold_vehicle(state, 1.0, 2, "v2", held=False)
    assert supervisor.filter(snapshot(POSITIONS, time_s=1.1), DESIRED, state).commands[2] == Command.LAND, "latched"


def test_a_paused_search_holds_every_vehicle_in_filter_and_watch_and_resuming_keeps_the_single_holds():
    supervisor = make_supervisor()
    state, _ = supervisor.hold_vehicle(supervisor.initial_state(3), 0.0, 0, "v0", held=True)
    state, (event,) = supervisor.pause_search(state, 0.1, IDS, paused=True)
    assert (event.action, event.vehicle_id, event.vehicle_ids) == ("pause_search", None, IDS)
    decision = supervisor.filter(snapshot(POSITIONS, time_s=0.2), DESIRED, state)
    assert decision.commands.tolist() == [Command.HOLD] * 3
    np.testing.assert_array_equal(decision.setpoints_mps, np.zeros((3, 3)))
    assert supervisor.watch(snapshot(POSITIONS, time_s=0.3), decision.state).commands.tolist() == [Command.HOLD] * 3
    state, (event,) = supervisor.pause_search(decision.state, 0.4, IDS, paused=False)
    assert event.action == "resume_search" and not state.search_paused
    assert supervisor.filter(snapshot(POSITIONS, time_s=0.5), DESIRED, state).commands.tolist() == [Command.HOLD, Command.FLY, Command.FLY]


def test_the_fence_names_the_axis_and_the_bound_a_point_is_outside_of():
    fence = make_supervisor().fence
    inside = (fence.low_m + fence.high_m) / 2.0
    assert fence.why_outside(inside) is None
    below = inside.copy()
    below[2] = fence.low_m[2] - 0.05
    assert fence.why_outside(below).startswith(f"z {below[2]:.2f} m is below the floor margin (z must be within")
    east = inside.copy()
    east[0] = fence.high_m[0] + 1.0
    assert (
        fence.why_outside(east)
        == f"x {east[0]:.2f} m is outside the fence (x must be within {fence.low_m[0]:.2f} .. {fence.high_m[0]:.2f} m)"
    )
