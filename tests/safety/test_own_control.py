"""``Supervisor.filter(own_control=...)``: a vehicle its own controller flies (a spare climbing into the search)
is supervised but not steered, and the others treat it as an obstacle moving at its measured velocity."""

import numpy as np

from gcs.safety import Command, Rule

from .builders import events_of, make_supervisor, snapshot

CLIMBER = np.array([True, False])


def test_a_climbing_vehicle_is_not_steered_and_its_manoeuvre_goes_on() -> None:
    supervisor = make_supervisor()
    positions_m = [[1.0, 1.0, 0.1], [3.0, 3.0, 1.0]]  # the climber is still below the floor: no geofence return for it
    desired = np.array([[0.5, 0.0, 0.0], [0.2, 0.0, 0.0]])
    decision = supervisor.filter(snapshot(positions_m), desired, supervisor.initial_state(2), own_control=CLIMBER)
    assert decision.commands.tolist() == [Command.FLY, Command.FLY]
    assert np.all(decision.setpoints_mps[0] == 0.0), "nothing is streamed to it"
    assert np.allclose(decision.setpoints_mps[1], [0.2, 0.0, 0.0]), "the other is steered as ever"
    assert not events_of(decision, "geofence_breach") and not decision.state.breached[0]
    steered = supervisor.filter(snapshot(positions_m), desired, supervisor.initial_state(2))
    assert events_of(steered, "geofence_breach"), "without own_control the same vehicle would be outside the fence"


def test_the_per_vehicle_rules_still_hold_or_land_a_climbing_vehicle() -> None:
    supervisor = make_supervisor(battery={"critical_fraction": 0.1})
    positions_m = [[1.0, 1.0, 0.5], [3.0, 3.0, 1.0]]
    stale = supervisor.filter(
        snapshot(positions_m, pose_age_s=[1.0, 0.0]), np.zeros((2, 3)), supervisor.initial_state(2), own_control=CLIMBER
    )
    assert stale.commands.tolist() == [Command.HOLD, Command.FLY]
    flat = supervisor.filter(
        snapshot(positions_m, battery_fraction=[0.05, 0.9]), np.zeros((2, 3)), supervisor.initial_state(2), own_control=CLIMBER
    )
    assert flat.commands.tolist() == [Command.LAND, Command.FLY] and events_of(flat, "battery_critical")


def test_the_others_brake_for_a_climbing_vehicle_at_its_measured_velocity() -> None:
    supervisor = make_supervisor()
    positions_m = np.array([[2.0, 2.0, 0.6], [2.0, 2.0, 1.3]])  # the climber 0.7 m below a searcher
    velocities_mps = np.array([[0.0, 0.0, 0.8], [0.0, 0.0, 0.0]])
    desired = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -0.8]])  # the searcher asked to descend onto it
    decision = supervisor.filter(
        snapshot(positions_m, velocities_mps=velocities_mps), desired, supervisor.initial_state(2), own_control=CLIMBER
    )
    assert decision.setpoints_mps[1, 2] > -0.8 + 1e-6, "the searcher's descent is cut"
    assert decision.state.intervention_counts[Rule.SEPARATION_GUARD] >= 1
    guard_vehicles = {event.vehicle_id for event in events_of(decision, "safety_intervention") if event.rule is Rule.SEPARATION_GUARD}
    assert guard_vehicles == {"v1"}, "only the steered vehicle's setpoint is changed"
