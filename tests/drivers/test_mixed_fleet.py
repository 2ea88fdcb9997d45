"""Simulated vehicles are vehicles like any other: one mission flies a sim, a MAVLink SITL and a
Crazyflie SITL vehicle side by side, on one clock, through the same driver registry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.crazyflie.driver import CrazyflieDriver
from drivers.mavlink.driver import MavlinkDriver
from drivers.sim import WORLD_RESOURCE, SimDriver
from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.config.models import VehicleConfig
from gcs.events import GoalFound
from gcs.mission import Mission
from sim.kernel.clock import SimClock, WallClock
from sim.sitl.crazyflie import CrazyflieSitlFleet
from sim.sitl.mavlink import Autopilot, SitlFleet
from sim.world import SimWorld
from tests.crazyflie.harness import close_while_ticking
from tests.crazyflie.harness import make_world as make_crazyflie_world
from tests.crazyflie.test_conformance import CRAZYFLIE_PHYSICS
from tests.mavlink.harness import make_world as make_mavlink_world

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

LAB = Path(__file__).resolve().parents[2] / "examples" / "lab-crazyflie.yaml"
CF_START_M = (1.0, 0.9, 0.0)
MAV_START_M = (1.95, 0.9, 0.0)
SIM_START_M = (2.9, 0.9, 0.0)
GOALS_M = [(1.4, 1.25, 1.0), (2.5, 0.55, 1.0)]


def mixed_mission(crazyflie_uri: str, mavlink_address: str, cache_dir: Path):
    """The lab mission with one vehicle of each kind, on telemetry poses."""
    config = load_mission(LAB)
    crazyflie = config.vehicles[0].model_copy(
        update={"address": crazyflie_uri, "options": {"toc_cache_dir": str(cache_dir)}, "mocap_body": None}
    )
    vehicles = [
        crazyflie,
        VehicleConfig(id="mav1", driver="mavlink", address=mavlink_address, options={"system_id": 1}),
        VehicleConfig(id="sim1", driver="sim", initial_position_m=SIM_START_M, battery_cells=1),
    ]
    return config.model_copy(
        update={
            "vehicles": vehicles,
            "pose_source": "telemetry",
            "goals": config.goals.model_copy(update={"positions_m": GOALS_M, "detection_radius_m": 0.35}),
            "loop": config.loop.model_copy(update={"max_steps": 300}),
        }
    )


def test_a_mixed_fleet_on_the_wall_clock_gets_its_world_from_the_sim_driver(tmp_path) -> None:
    config = mixed_mission("udp://127.0.0.1:19850", "udpin:127.0.0.1:14540", tmp_path)
    mission = Mission(config, log_path=False)
    assert isinstance(mission.clock, WallClock)
    assert [type(driver) for driver in mission.drivers] == [CrazyflieDriver, MavlinkDriver, SimDriver]
    world = mission.drivers[2].context.resources[WORLD_RESOURCE]
    assert isinstance(world, SimWorld) and world.clock is mission.clock and mission.world is world
    assert mission.drivers[2].spec.options["initial_position_m"] == SIM_START_M
    assert "initial_position_m" not in mission.drivers[1].spec.options


async def test_one_sim_one_mavlink_and_one_crazyflie_vehicle_find_both_goals_in_one_mission(tmp_path) -> None:
    clock = SimClock(realtime=True)  # cflib's threads run in real time: the clock is paced
    crazyflie_world = make_crazyflie_world(clock, seed=3, params=CRAZYFLIE_PHYSICS, pose_noise_m=0.005)
    crazyflies = CrazyflieSitlFleet(crazyflie_world, np.array([CF_START_M]), ports=[0])
    mavlink_world = make_mavlink_world(clock, seed=4, pose_noise_m=0.005)
    mavlinks = SitlFleet(mavlink_world, Autopilot.PX4, np.array([MAV_START_M]), ports=[(0, None)])
    crazyflies.start()
    mavlinks.start()
    try:
        mission = Mission(mixed_mission(crazyflies.uri(0), mavlinks.gcs_address(0), tmp_path), clock=clock, log_path=False)
        found: list[GoalFound] = []
        mission.bus.subscribe_events(lambda event: found.append(event) if isinstance(event, GoalFound) else None)
        summary = await mission.run()
    finally:
        await close_while_ticking(clock)
        crazyflies.close()
        mavlinks.close()
        crazyflie_world.close()
        mavlink_world.close()
    assert summary.outcome == "success", summary.format()
    assert [event.goal_index for event in found] == [0, 1] and summary.goals_found == 2
    assert summary.crashes == 0, "the sim vehicle's world saw no collision"
    assert crazyflies.collision_count == 0 and mavlinks.collision_count == 0
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers), [
        d.state.flight_state for d in mission.drivers
    ]
    assert not crazyflies.armed(0) and not mavlinks.armed(0)
