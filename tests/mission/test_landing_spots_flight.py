"""Closed loop, simulated clock: the final landing puts every vehicle down on a clear spot.

Each mission pauses the search (the swarm holds), lets the simulator carry one
vehicle to where the landing has to deal with it (a pilot's hand: the
world's own position hold, which the GCS sees only in the poses), then lands
everything (the operator's land-all).
"""

import asyncio
from pathlib import Path

import numpy as np

from drivers.sim import SimDriver
from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.config.obstacles import ObstacleConfig, obstacle_set
from gcs.console.commands import OperatorCommand
from gcs.events import LandingSpotMoved, PhaseChanged
from gcs.mission import Mission, Outcome, Phase
from gcs.mission.runner import LANDING_GRACE_S, LANDING_MOVE_GRACE_S, LANDING_SPEED_ESTIMATE_MPS
from gcs.safety import conflict_distance_m
from gcs.safety.landing_spots import SpotReason

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"
PLACED_S = 6.0
"""Mission time from the search's start to the land-all (the carried vehicle is there by then)."""


def _config(starts, obstacles=()):
    """Two or three vehicles in a 4 m x 4 m x 3 m arena, far from the goal (the search does not end by itself)."""
    config = load_mission(EXAMPLE)
    vehicles = [
        config.vehicles[0].model_copy(update={"id": f"sim{index + 1}", "initial_position_m": tuple(position)})
        for index, position in enumerate(starts)
    ]
    return config.model_copy(
        update={
            "arena": config.arena.model_copy(update={"min_m": (0.0, 0.0, 0.0), "max_m": (4.0, 4.0, 3.0)}),
            "goals": config.goals.model_copy(update={"positions_m": [(3.5, 3.5, 2.5)]}),
            "vehicles": vehicles,
            "obstacles": [ObstacleConfig.model_validate(item) for item in obstacles],
            "loop": config.loop.model_copy(update={"max_steps": 400}),
        }
    )


def _carry_then_land_all(mission: Mission, index: int, target_m) -> None:
    """At the search's start: pause it and carry vehicle ``index`` to ``target_m``; ``PLACED_S`` later, land all."""

    async def script():
        mission.operator(OperatorCommand.pause_search())
        await mission.clock.sleep(0.3)  # the pause's hold reached the vehicles
        mission.world.hold(index, target_m)
        await mission.clock.sleep(PLACED_S)
        mission.operator(OperatorCommand.land_all())

    def on_event(event):
        if isinstance(event, PhaseChanged) and event.phase == Phase.SEARCH.value:
            asyncio.get_running_loop().create_task(script())

    mission.bus.subscribe_events(on_event)


def _true_positions(mission: Mission) -> list[np.ndarray]:
    truth: list[np.ndarray] = []
    mission.subscribe_ticks(lambda record: truth.append(np.array(mission.world.positions_m)) if record.phase == "land" else None)
    return truth


async def test_a_vehicle_stacked_above_another_lands_beside_it_not_on_it():
    config = _config([(1.0, 1.0, 0.0), (2.6, 1.0, 0.0)])
    mission = Mission(config, fast=True, log_path=False)
    _carry_then_land_all(mission, 1, (1.0, 1.05, 2.3))  # 1.3 m above sim1, in its column: the downdraft rule allows it
    moved: list[LandingSpotMoved] = []
    mission.bus.subscribe_events(lambda event: moved.append(event) if isinstance(event, LandingSpotMoved) else None)
    summary = await mission.run()

    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert summary.crashes == 0
    ground_m = np.array(mission.world.positions_m)
    clearance_m = conflict_distance_m(config.safety.downdraft.radius_m, config.separation_m)
    assert np.linalg.norm(ground_m[0, :2] - ground_m[1, :2]) >= clearance_m
    assert np.allclose(ground_m[0, :2], (1.0, 1.0), atol=0.05), "the lower one lands where it was"
    assert [(event.vehicle_id, event.cause) for event in moved] == [("sim2", SpotReason.GROUNDED_VEHICLE)]


async def test_a_vehicle_above_a_low_box_lands_beside_it_and_never_inside_it():
    crate = {"name": "crate", "box": {"min_m": [1.6, 1.6, 0.0], "max_m": [2.4, 2.4, 0.5]}}
    config = _config([(1.0, 3.0, 0.0), (3.0, 3.0, 0.0)], obstacles=[crate])
    mission = Mission(config, fast=True, log_path=False)
    _carry_then_land_all(mission, 0, (2.0, 2.0, 1.2))  # above the crate, over its zone (the crate grown by 0.05 + 0.15 m)
    truth = _true_positions(mission)
    moved: list[LandingSpotMoved] = []
    mission.bus.subscribe_events(lambda event: moved.append(event) if isinstance(event, LandingSpotMoved) else None)
    summary = await mission.run()

    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert [(event.vehicle_id, event.cause) for event in moved] == [("sim1", SpotReason.OBSTACLE)]
    positions_m = np.stack(truth)  # (ticks, N, 3), every tick of the landing
    radii_m = np.array([vehicle.radius_m for vehicle in config.vehicles])
    body_gap_m = obstacle_set(config.obstacles).signed_distance_m(positions_m)[..., 0] - radii_m
    assert body_gap_m.min() > 0.0, "no body ever touched the crate"
    ground_xy = np.array(mission.world.positions_m)[0, :2]
    zone_m = 0.5 * 0.8 + radii_m[0] + config.safety.obstacle_margin_m
    assert np.max(np.abs(ground_xy - 2.0)) > zone_m - 0.01, "down outside the crate's grown footprint"


async def test_an_emergency_stop_during_the_move_cuts_every_motor_at_once():
    mission = Mission(_config([(1.0, 1.0, 0.0), (2.6, 1.0, 0.0)]), fast=True, log_path=False)
    _carry_then_land_all(mission, 1, (1.0, 1.05, 2.3))
    stopped_at: dict[str, float] = {}

    async def stop_soon():
        await mission.clock.sleep(0.5)
        stopped_at["time_s"] = mission.clock.now_s()
        mission.operator(OperatorCommand.emergency_stop())

    def on_event(event):
        if isinstance(event, LandingSpotMoved):
            asyncio.get_running_loop().create_task(stop_soon())

    mission.bus.subscribe_events(on_event)
    land_ticks: list[tuple[float, float]] = []  # (time, largest setpoint) of every landing tick
    mission.subscribe_ticks(
        lambda record: (
            land_ticks.append((record.time_s, float(np.abs(record.setpoints_filtered_mps).max()))) if record.phase == "land" else None
        )
    )
    summary = await mission.run()

    assert summary.outcome is Outcome.ABORTED and "time_s" in stopped_at
    assert all(driver.state.flight_state is FlightState.STOPPED for driver in mission.drivers)
    steering = [time_s for time_s, setpoint in land_ticks if setpoint > 0.0]
    assert steering and min(steering) < stopped_at["time_s"], "it was moving when the stop came"
    assert max(time_s for time_s, _ in land_ticks) <= stopped_at["time_s"] + mission.config.period_s, "no tick of the move after it"
    assert abs(mission.world.positions_m[1][0] - 1.0) < 0.4, "stopped on its way, not at its spot"


async def test_with_no_vehicle_over_another_or_an_obstacle_the_landing_sends_nothing_but_the_landings():
    mission = Mission(_config([(1.0, 1.0, 0.0), (3.0, 1.0, 0.0), (1.0, 3.0, 0.0)]), fast=True, log_path=False)
    _carry_then_land_all(mission, 2, (2.0, 3.0, 1.5))
    land_setpoints: list[float] = []
    mission.subscribe_ticks(
        lambda record: land_setpoints.append(float(np.abs(record.setpoints_filtered_mps).max())) if record.phase == "land" else None
    )
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED and summary.crashes == 0
    assert summary.events_by_kind.get("landing_spot_moved", 0) == 0
    assert land_setpoints and not any(land_setpoints), "no velocity setpoint in the landing: one wave, straight down"


class _Pinned(SimDriver):
    """A simulated vehicle that accepts velocity setpoints and does not follow them (held by the wind, say)."""

    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        return None


async def test_a_move_that_cannot_finish_lands_the_vehicle_where_it_is_in_bounded_time():
    mission = Mission(_config([(1.0, 1.0, 0.0), (2.6, 1.0, 0.0)]), fast=True, log_path=False)
    mission.drivers[1] = _Pinned(mission.drivers[1].spec, mission.drivers[1].context)
    _carry_then_land_all(mission, 1, (1.35, 1.0, 2.3))  # within the clearance of sim1, outside its column
    landing_began: dict[str, float] = {}
    mission.bus.subscribe_events(
        lambda event: (
            landing_began.setdefault("time_s", event.time_s) if isinstance(event, PhaseChanged) and event.phase == "land" else None
        )
    )
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED and summary.crashes == 0
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert "landing spot not reached in time, landed where they were: sim2" in summary.notes
    wave_s = 3.0 / LANDING_SPEED_ESTIMATE_MPS + LANDING_GRACE_S  # the longest a wave's landing is waited for (3 m arena)
    move_s = 0.45 / mission.supervisor.return_speed_mps + LANDING_MOVE_GRACE_S  # its way at the return speed, plus the grace
    assert summary.mission_time_s - landing_began["time_s"] < 2 * wave_s + move_s + 1.0, "two waves and the move's time-out, no more"
