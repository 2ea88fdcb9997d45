"""Operator commands on a real fast mission: through the supervisor, acted on, refused with a reason,
and each one an ``operator`` event in the flight log."""

import asyncio
from pathlib import Path

import numpy as np

from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.console.commands import OperatorCommand
from gcs.log.reader import read_flight_log
from gcs.mission import Mission
from gcs.outcome import Outcome, Phase

SMALL_MISSION = Path(__file__).resolve().parents[1] / "tui" / "small-search.yaml"


def far_goal_mission(log_path: Path) -> Mission:
    """The small mission with its goal far from the vehicles (the search lasts until the operator moves it)."""
    config = load_mission(SMALL_MISSION)
    goals = config.goals.model_copy(update={"positions_m": [(5.0, 5.0, 2.5)]})
    return Mission(config.model_copy(update={"goals": goals}), fast=True, log_path=log_path)


async def until(mission: Mission, condition, what: str, limit_s: float = 60.0) -> None:
    """Let the mission fly until ``condition()``, within ``limit_s`` of simulated time."""
    deadline_s = mission.clock.now_s() + limit_s
    while not condition():
        assert mission.clock.now_s() < deadline_s, f"gave up waiting for {what}"
        await asyncio.sleep(0)


async def test_hold_pause_land_and_goals_in_flight_act_through_the_supervisor_and_are_logged(tmp_path: Path) -> None:
    mission = far_goal_mission(tmp_path / "flight.mcap")
    task = asyncio.get_running_loop().create_task(mission.run())
    sim = {driver.vehicle_id: driver for driver in mission.drivers}
    await until(mission, lambda: mission.phase is Phase.SEARCH and mission._step >= 3, "the search")

    below = mission.operator(OperatorCommand.set_goal(0, (1.0, 1.0, 0.1)))
    assert not below.accepted and below.reason.startswith("z 0.10 m is below the floor margin")
    assert not mission.operator(OperatorCommand.resume("sim1")).accepted, "sim1 is not held"

    assert mission.operator(OperatorCommand.pause_search()).accepted
    paused_s = mission.clock.now_s()
    await until(mission, lambda: mission.clock.now_s() >= paused_s + 0.2, "the tick under way to end")
    step, time_s = mission._step, mission.clock.now_s()
    await until(mission, lambda: mission.clock.now_s() >= time_s + 1.0, "a paused second")
    assert mission._step == step, "no step is spent while paused"
    assert all(driver.state.flight_state is FlightState.HOLDING for driver in mission.drivers)
    assert mission.operator(OperatorCommand.resume_search()).accepted
    await until(mission, lambda: mission._step >= step + 3, "the search going on")

    assert mission.operator(OperatorCommand.hold("sim2")).accepted
    await until(mission, lambda: sim["sim2"].state.flight_state is FlightState.HOLDING, "sim2 holding")
    assert mission.operator(OperatorCommand.land("sim3")).accepted
    await until(mission, lambda: sim["sim3"].state.flight_state is FlightState.LANDED, "sim3 landed")
    assert sim["sim1"].state.flight_state is FlightState.FLYING and mission.phase is Phase.SEARCH, "the others fly on"
    assert mission.operator(OperatorCommand.hold("sim3")).reason == "sim3 is already landing"

    held_at = tuple(float(value) for value in sim["sim2"].state.position_m)
    assert mission.operator(OperatorCommand.set_goal(1, held_at)).accepted, "a second goal, where sim2 holds"
    flying_at = tuple(float(value) for value in sim["sim1"].state.position_m)
    assert mission.operator(OperatorCommand.set_goal(0, flying_at)).accepted, "the first goal moved to sim1"
    summary = await task
    assert summary.outcome is Outcome.SUCCESS and summary.goals_total == 2 and len(summary.steps_to_goal) == 2
    np.testing.assert_allclose(mission.goals_m, [flying_at, held_at])

    flight_log = read_flight_log(tmp_path / "flight.mcap")
    operator = [event for event in flight_log.events if event["kind"] == "operator"]
    assert [(event["command"], event["vehicle_id"], event["accepted"]) for event in operator] == [
        ("set_goal", None, False),
        ("resume", "sim1", False),
        ("pause_search", None, True),
        ("resume_search", None, True),
        ("hold", "sim2", True),
        ("land", "sim3", True),
        ("hold", "sim3", False),
        ("set_goal", None, True),
        ("set_goal", None, True),
    ]
    assert operator[0]["refusal"].startswith("z 0.10 m is below the floor margin") and operator[0]["goal_index"] == 0
    assert operator[1]["reason"] == "operator: resume sim1 refused: sim1 is not held"
    assert operator[5]["reason"] == "operator: land sim3" and operator[5]["source"] == "local"
    assert operator[7]["position_m"] == list(held_at)
