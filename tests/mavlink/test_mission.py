"""Missions flown over MAVLink: the GCS's mission loop against SITL vehicles on 127.0.0.1."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from drivers.events import LinkChanged
from drivers.state import FlightState, LinkState
from gcs.config.loader import load_mission
from gcs.events import GoalFound, PhaseChanged
from gcs.log import read_flight_log
from gcs.mission import Mission
from gcs.outcome import Outcome, Phase
from gcs.safety.events import LinkLostEvent
from sim.kernel.clock import SimClock, WallClock
from sim.placement import random_floor_positions
from sim.sitl.mavlink import Autopilot, SitlFleet
from tests.mavlink.harness import make_world

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-mavlink.yaml"
POSE_NOISE_M = 0.01


def mission_for(fleet: SitlFleet, **changes):
    """The example mission, its vehicles pointed at the in-process fleet."""
    config = load_mission(EXAMPLE)
    vehicles = [vehicle.model_copy(update={"address": fleet.gcs_address(index)}) for index, vehicle in enumerate(config.vehicles)]
    sections = {key: getattr(config, key).model_copy(update=value) for key, value in changes.items()}
    return config.model_copy(update={"vehicles": vehicles, **sections})


def fleet_of_three(clock, autopilot: Autopilot = Autopilot.PX4, seed: int = 2) -> SitlFleet:
    world = make_world(clock, seed=seed, pose_noise_m=POSE_NOISE_M)
    positions = random_floor_positions(3, world.arena_min_m, world.arena_max_m, 1.5, 0.5, np.random.default_rng(seed))
    fleet = SitlFleet(world, autopilot, positions)
    fleet.start()
    return fleet


async def test_the_two_goal_search_over_mavlink_finds_both_goals_without_a_crash(tmp_path) -> None:
    clock = SimClock()
    fleet = fleet_of_three(clock)
    try:
        log_path = tmp_path / "flight.mcap"
        mission = Mission(mission_for(fleet), clock=clock, log_path=log_path)
        found = []
        mission.bus.subscribe_events(lambda event: found.append(event) if isinstance(event, GoalFound) else None)
        summary = await mission.run()
    finally:
        fleet.close()
        fleet.world.close()
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert len(found) == 2 and summary.goals_found == 2
    assert summary.crashes is None, "the GCS has no ground truth for MAVLink vehicles"
    assert fleet.collision_count == 0, f"{fleet.collision_count} collisions in the SITL world"
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert not any(fleet.armed(index) for index in range(3))
    flight_log = read_flight_log(log_path)
    search_ticks = [tick for tick in flight_log.ticks if tick.phase == "search"]
    assert flight_log.complete and len(search_ticks) == summary.steps
    assert np.all(np.isfinite(search_ticks[-1].positions_m))
    assert all(vehicle.setpoint_max_gap_s <= 0.1 + 1e-9 and vehicle.messages_lost == 0 for vehicle in fleet.stats().vehicles)


async def test_a_vehicle_that_stops_answering_is_detected_and_handled_by_the_supervisor() -> None:
    clock = SimClock()
    fleet = fleet_of_three(clock, seed=3)
    try:
        # goals too small to find: the search runs to max_steps, so the outcome says the link loss did not end it
        config = mission_for(fleet, loop={"rate_hz": 10.0, "max_steps": 150}, goals={"detection_radius_m": 1e-6})
        mission = Mission(config, clock=clock, log_path=False)
        events = []
        mission.bus.subscribe_events(events.append)
        cut = {}

        async def cut_link_mid_flight() -> None:
            while not any(isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH for event in events):
                await clock.sleep(0.1)
            await clock.sleep(5.0)
            cut["at_s"] = clock.now_s()
            fleet.pause_link(1)
            await clock.sleep(4.5)
            fleet.resume_link(1)

        cutter = asyncio.ensure_future(cut_link_mid_flight())
        summary = await mission.run()
        await cutter
    finally:
        fleet.close()
        fleet.world.close()
    lost = [event for event in events if isinstance(event, LinkChanged) and event.new is LinkState.LOST]
    assert [event.vehicle_id for event in lost] == ["mav2"]
    timeout_s = mission.drivers[1].link_timeout_s
    assert timeout_s - 1.0 <= lost[0].time_s - cut["at_s"] <= timeout_s + 0.1, "no heartbeat for the link timeout"
    supervisor_lost = [event for event in events if isinstance(event, LinkLostEvent)]
    assert [event.vehicle_id for event in supervisor_lost] == ["mav2"]
    driver = mission.drivers[1]
    command_wait_s = driver.options.ack_timeout_s * (driver.options.command_retries + 1)
    # the supervisor sees it on its next tick; the loop may first sit out the landing command it
    # sent the silent vehicle when its pose went stale (the runner awaits commands in the tick)
    assert lost[0].time_s <= supervisor_lost[0].time_s <= lost[0].time_s + command_wait_s + 0.2
    assert any(isinstance(event, LinkChanged) and event.old is LinkState.LOST and event.new is LinkState.CONNECTED for event in events)
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == 150, summary.format()
    assert fleet.collision_count == 0
    assert not any(fleet.armed(index) for index in range(3)), "everything landed in the end"


async def test_when_every_vehicle_falls_silent_the_mission_ends_within_the_link_timeout_saying_so() -> None:
    clock = SimClock()
    fleet = fleet_of_three(clock, seed=5)
    try:
        mission = Mission(mission_for(fleet), clock=clock, log_path=False)
        events = []
        mission.bus.subscribe_events(events.append)
        cut = {}

        async def silence_everything_mid_search() -> None:
            while not any(isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH for event in events):
                await clock.sleep(0.1)
            await clock.sleep(5.0)
            cut["at_s"] = clock.now_s()
            for index in range(3):
                fleet.pause_link(index)

        cutter = asyncio.ensure_future(silence_everything_mid_search())
        summary = await mission.run()
        await cutter
    finally:
        fleet.close()
        fleet.world.close()
    link_timeout_s = mission.drivers[0].link_timeout_s
    assert summary.outcome is Outcome.LINK_LOST, summary.format()
    assert any(note.startswith("link lost: mav1, mav2, mav3") for note in summary.notes), summary.notes
    ended = next(event for event in events if event.kind == "mission_ended")
    assert ended.time_s - cut["at_s"] <= link_timeout_s + 2.0, "ended within the link timeout, not after max_steps"
    assert any("landing not confirmed (link lost): mav1, mav2, mav3" in note for note in summary.notes)


async def test_a_short_mission_in_real_time_on_the_wall_clock() -> None:
    clock = WallClock()
    world = make_world(clock, seed=4, pose_noise_m=POSE_NOISE_M)
    positions = np.array([[3.0, 3.0, 0.0], [5.0, 3.0, 0.0], [7.0, 3.0, 0.0]])
    fleet = SitlFleet(world, Autopilot.ARDUPILOT, positions)
    fleet.start()
    try:
        config = mission_for(
            fleet,
            goals={"positions_m": [(5.0, 3.6, 1.0), (5.0, 2.4, 1.0)], "detection_radius_m": 0.4},
            loop={"rate_hz": 10.0, "max_steps": 150},
        )
        mission = Mission(config, log_path=False)
        assert isinstance(mission.clock, WallClock)
        summary = await mission.run()
    finally:
        fleet.close()
        world.close()
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert fleet.collision_count == 0
    assert not any(fleet.armed(index) for index in range(3))
    # the setpoint stream's timing on the wall clock is measured by bench/bench_mavlink.py; here: every tick's setpoint arrived
    assert all(vehicle.setpoints >= summary.steps and vehicle.messages_lost == 0 for vehicle in fleet.stats().vehicles)
