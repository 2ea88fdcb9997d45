"""A mission flown over CRTP/UDP: the GCS's mission loop, three Crazyflie drivers, three SITL Crazyflies."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.crazyflie.options import parse_options
from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.events import GoalFound
from gcs.mission import Mission
from gcs.outcome import Outcome
from sim.kernel.clock import SimClock
from sim.sitl.crazyflie import CrazyflieSitlFleet, SupervisorState
from tests.crazyflie.harness import close_while_ticking, make_world
from tests.crazyflie.test_conformance import CRAZYFLIE_PHYSICS

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "lab-crazyflie.yaml"
STARTS_M = np.array([[1.0, 0.9, 0.0], [1.95, 0.9, 0.0], [2.9, 0.9, 0.0]])
GOALS_M = [(1.4, 1.25, 1.0), (2.5, 0.55, 1.0)]
DETECTION_RADIUS_M = 0.35


def test_the_lab_example_is_addressed_to_crazyflies_the_driver_accepts() -> None:
    config = load_mission(EXAMPLE)
    for vehicle in config.vehicles:
        assert vehicle.driver == "crazyflie"
        parse_options(vehicle.id, vehicle.address, vehicle.options)


def mission_for(fleet: CrazyflieSitlFleet, cache_dir: Path):
    """The paper's lab mission (examples/lab-crazyflie.yaml) pointed at the SITL, on its own poses,
    with goals a short flight from where the Crazyflies stand."""
    config = load_mission(EXAMPLE)
    vehicles = [
        vehicle.model_copy(update={"address": fleet.uri(index), "options": {"toc_cache_dir": str(cache_dir)}, "mocap_body": None})
        for index, vehicle in enumerate(config.vehicles)
    ]
    return config.model_copy(
        update={
            "vehicles": vehicles,
            "pose_source": "telemetry",
            "goals": config.goals.model_copy(update={"positions_m": GOALS_M, "detection_radius_m": DETECTION_RADIUS_M}),
            "loop": config.loop.model_copy(update={"max_steps": 300}),
        }
    )


async def test_three_crazyflies_find_both_goals_over_crtp_without_a_collision(toc_cache_dir) -> None:
    clock = SimClock(realtime=True)
    world = make_world(clock, seed=3, params=CRAZYFLIE_PHYSICS, pose_noise_m=0.005)
    fleet = CrazyflieSitlFleet(world, STARTS_M, ports=[0, 0, 0])
    fleet.start()
    try:
        mission = Mission(mission_for(fleet, toc_cache_dir), clock=clock, log_path=False)
        found = []
        mission.bus.subscribe_events(lambda event: found.append(event) if isinstance(event, GoalFound) else None)
        summary = await mission.run()
    finally:
        await close_while_ticking(clock)
        fleet.close()
        world.close()
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert [event.goal_index for event in found] == [0, 1]
    assert fleet.collision_count == 0, f"{fleet.collision_count} collisions in the SITL world"
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert all(fleet.supervisor_state(index) is SupervisorState.PRE_FLIGHT and not fleet.armed(index) for index in range(3)), (
        "landed and disarmed, none locked"
    )
    stats = fleet.stats().vehicles
    # the stream's timing in real time is measured by bench/bench_crazyflie.py; here: every search tick's setpoint arrived
    assert all(vehicle.setpoints >= summary.steps for vehicle in stats), [vehicle.setpoints for vehicle in stats]
    assert all(vehicle.malformed == 0 and vehicle.handler_errors == 0 for vehicle in stats)
