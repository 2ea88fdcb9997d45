"""Spares over MAVLink: SITL vehicles on 127.0.0.1 with draining batteries, and two hand-overs in one mission."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drivers.mavlink.options import parse_options
from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.config.models import VehicleRole
from gcs.events import HandOver, SpareLaunched
from gcs.log import read_flight_log
from gcs.mission import Mission
from gcs.outcome import Outcome
from gcs.safety.events import BatteryLow
from sim.kernel.clock import SimClock
from sim.placement import random_floor_positions
from sim.sitl.mavlink import Autopilot, SitlFleet, px4_ports
from tests.mavlink.harness import make_world

pytestmark = pytest.mark.wall_clock  # real sockets: tests/conftest.py starts these files first

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-mavlink.yaml"
SPARES_EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-mavlink-spares.yaml"
ROLES = (VehicleRole.ACTIVE, VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.SPARE)
CHARGES = (0.53, 0.56, 1.0, 1.0)  # the two searchers start just above takeoff_fraction, the spares full


def spares_mission(fleet: SitlFleet):
    """The MAVLink example with two searchers and two spares, batteries judged by their charge, a goal too small to find."""
    config = load_mission(EXAMPLE)
    template = config.vehicles[0]
    vehicles = [
        template.model_copy(
            update={
                "id": fleet.vehicle_ids[index],
                "address": fleet.gcs_address(index),
                "role": role,
                "options": {"system_id": int(fleet.system_ids[index])},
            }
        )
        for index, role in enumerate(ROLES)
    ]
    battery = config.safety.battery.model_copy(
        update={
            "takeoff_v_per_cell": None, "takeoff_fraction": 0.5, "low_v_per_cell": None, "low_fraction": 0.48,
            "low_for_s": 1.0, "critical_v_per_cell": None, "critical_fraction": 0.2,
        }
    )  # fmt: skip
    return config.model_copy(
        update={
            "vehicles": vehicles,
            "safety": config.safety.model_copy(update={"battery": battery}),
            "goals": config.goals.model_copy(update={"detection_radius_m": 1e-6}),
            "loop": config.loop.model_copy(update={"max_steps": 200}),
        }
    )


async def test_two_sitl_vehicles_running_low_hand_over_to_two_spares_and_the_flight_log_has_both(tmp_path) -> None:
    clock = SimClock()
    world = make_world(clock, seed=4, battery_capacity_s=60.0)
    positions = random_floor_positions(len(ROLES), world.arena_min_m, world.arena_max_m, 1.5, 0.5, np.random.default_rng(4))
    fleet = SitlFleet(world, Autopilot.PX4, positions, battery_fraction=list(CHARGES))
    fleet.start()
    try:
        log_path = tmp_path / "flight.mcap"
        mission = Mission(spares_mission(fleet), clock=clock, log_path=log_path)
        events: list = []
        mission.bus.subscribe_events(events.append)
        summary = await mission.run()
    finally:
        fleet.close()
        world.close()
    ids = fleet.vehicle_ids
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == 200, summary.format()
    assert [event.vehicle_id for event in events if isinstance(event, BatteryLow)] == [ids[0], ids[1]]
    assert [event.vehicle_id for event in events if isinstance(event, SpareLaunched)] == [ids[2], ids[3]]
    hand_overs = [(event.from_vehicle, event.to_vehicle, event.cause.value) for event in events if isinstance(event, HandOver)]
    assert hand_overs == [(ids[0], ids[2], "battery"), (ids[1], ids[3], "battery")], summary.format()
    assert fleet.collision_count == 0
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert not any(fleet.armed(index) for index in range(len(ROLES)))
    flight_log = read_flight_log(log_path)
    logged = [(event["from_vehicle"], event["to_vehicle"], event["cause"]) for event in flight_log.events if event["kind"] == "hand_over"]
    assert logged == hand_overs and len(flight_log.summary["hand_overs"]) == 2
    joined_s = [event["time_s"] for event in flight_log.events if event["kind"] == "hand_over"]
    search_ticks = [tick for tick in flight_log.ticks if tick.phase == "search"]
    after = next(tick for tick in search_ticks if tick.time_s > joined_s[-1])
    assert np.all(after.positions_m[[2, 3], 2] > 0.8), "both spares at height in the search"


def test_the_mavlink_spares_example_meets_five_sitl_vehicles_the_last_two_spares() -> None:
    mission = load_mission(SPARES_EXAMPLE)
    assert [vehicle.role for vehicle in mission.vehicles] == [VehicleRole.ACTIVE] * 3 + [VehicleRole.SPARE] * 2
    for index, (vehicle, (_, gcs_port)) in enumerate(zip(mission.vehicles, px4_ports(5), strict=True)):
        assert vehicle.address == f"udpin:127.0.0.1:{gcs_port}"
        assert parse_options(vehicle.id, vehicle.address, vehicle.options).system_id == index + 1
    assert "flysafe sim mavlink --count 5 --battery 0.52,0.56,1,1,1 --battery-capacity-s 150" in SPARES_EXAMPLE.read_text()
    battery = mission.safety.battery
    assert battery.takeoff_fraction is not None and battery.low_fraction is not None
    assert battery.low_fraction < 0.52 and battery.takeoff_fraction <= 0.52, "the part-used batteries arm, then run low"
