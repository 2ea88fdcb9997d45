"""The centralised FFPSO server loop: one mission from connect to landing.

One tick (at ``loop.rate_hz``)::

    poses (telemetry) -> fitness and bests -> algorithm -> supervisor
        -> drivers (one call per vehicle, concurrently) -> flight log

Phases: connect -> arm -> takeoff -> search (each goal in turn) -> land. The
mission ends on success (every goal found), timeout (``loop.max_steps``),
operator abort or a failure, and it always lands what is still flying.

Scripting use::

    from gcs.config.loader import load_mission
    from gcs.mission import Mission

    summary = asyncio.run(Mission(load_mission("examples/sim-search.yaml"), fast=True).run())
    print(summary.format())
"""

from __future__ import annotations

import asyncio
import enum
import logging
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drivers.base import Driver, VehicleSpec
from drivers.errors import DriverError
from drivers.registry import create_driver
from drivers.state import FlightState
from gcs.bus import Fanout, TelemetryBus
from gcs.config.models import MissionConfig
from gcs.events import Collision, DriverFault, GoalFound, MissionEnded, PhaseChanged
from gcs.log.path import expand_log_path
from gcs.log.records import TickRecord
from gcs.log.writer import FlightLogWriter
from gcs.mission.mocap_poses import MocapPoses, MocapUnavailable
from gcs.mission.progress import (
    MissionProgress,
    ProgressListener,
    interventions_by_rule,
)
from gcs.mission.summary import RunSummary
from gcs.mission.timing import TickTimer
from gcs.safety import Command, Supervisor, SwarmSnapshot
from gcs.swarm.fitness import NegativeDistance
from gcs.swarm.search import FitnessFactory, SwarmSearch
from sim.clock import Clock, SimClock, WallClock
from sim.placement import random_floor_positions

log = logging.getLogger(__name__)

SIM_DRIVER_KIND = "sim"
LANDING_SPEED_ESTIMATE_MPS = 0.25
LANDING_GRACE_S = 10.0
POLL_PERIOD_S = 0.1


class Phase(str, enum.Enum):
    IDLE = "idle"
    CONNECT = "connect"
    ARM = "arm"
    TAKEOFF = "takeoff"
    SEARCH = "search"
    LAND = "land"
    DONE = "done"


class MissionSetupError(ValueError):
    """The mission cannot be set up as asked (before anything flies)."""


class _Abort(Exception):
    """Raised inside the loop when the operator aborts."""


class Mission:
    """One mission, flown by :meth:`run`.

    Args:
        config: the validated mission.
        fast: run simulated vehicles as fast as the machine allows (every
            vehicle must be simulated); otherwise in real time.
        clock: override the clock (tests); by default a :class:`SimClock` for
            all-simulated missions, else the wall clock.
        log_path: where to write the flight log; ``None`` follows the mission
            file (``log.path`` / ``log.enabled``), ``False`` writes none.
        fitness_factory: the fitness field of a goal (equation 8 by default).
        drivers: ready-made drivers (tests, scripts); by default built from
            the mission's vehicles through the driver registry.
    """

    def __init__(
        self,
        config: MissionConfig,
        *,
        fast: bool = False,
        clock: Clock | None = None,
        log_path: str | Path | None | bool = None,
        fitness_factory: FitnessFactory = NegativeDistance,
        drivers: Sequence[Driver] | None = None,
    ) -> None:
        self.config = config
        all_simulated = all(vehicle.driver == SIM_DRIVER_KIND for vehicle in config.vehicles)
        if fast and not all_simulated and clock is None:
            raise MissionSetupError("--fast needs every vehicle to be simulated (driver: sim)")
        if clock is None:
            clock = SimClock(realtime=not fast) if all_simulated else WallClock()
        if fast and config.pose_source == "mocap":
            raise MissionSetupError("poses over Zenoh arrive in real time: fly pose_source mocap without --fast")
        self.clock = clock
        self.bus = TelemetryBus(clock)
        placement_rng, self._algorithm_rng, self._world_rng = np.random.default_rng(config.seed).spawn(3)
        self.vehicle_ids = tuple(vehicle.id for vehicle in config.vehicles)
        self.phase = Phase.IDLE
        self._fitness_factory = fitness_factory
        self._log_path = self._resolve_log_path(log_path)
        self._abort_reason: str | None = None
        self._emergency = False
        self.world = None
        self.drivers: list[Driver] = list(drivers) if drivers is not None else self._build_drivers(placement_rng)
        if len(self.drivers) != len(self.vehicle_ids):
            raise MissionSetupError(f"{len(self.drivers)} drivers for {len(self.vehicle_ids)} vehicles")
        self.mocap = MocapPoses(config, clock, config.seed) if config.pose_source == "mocap" else None
        self.supervisor = Supervisor(config.safety, config.arena, config.period_s, config.separation_m)
        self._supervisor_state = self.supervisor.initial_state(len(self.vehicle_ids))
        self._applied = np.full(len(self.vehicle_ids), int(Command.FLY))
        self._faulted = np.zeros(len(self.vehicle_ids), dtype=bool)
        self._commands_in_flight: dict[int, asyncio.Task] = {}
        self._background_tasks: set[asyncio.Task] = set()
        self._timer = TickTimer(config.period_s)
        self._search: SwarmSearch | None = None
        self._step = 0
        self._notes: list[str] = []
        self._progress: Fanout[MissionProgress] = Fanout("progress")

    # -- set-up ---------------------------------------------------------------

    def _resolve_log_path(self, log_path: str | Path | None | bool) -> Path | None:
        if log_path is False or (log_path is None and not self.config.log.enabled):
            return None
        template = self.config.log.path if log_path in (None, True) else str(log_path)
        return Path(expand_log_path(template, self.config.name))

    def _build_drivers(self, placement_rng: np.random.Generator) -> list[Driver]:
        resources: dict[str, object] = {}
        if self._log_path is not None:
            resources["flight_log_path"] = str(self._log_path)  # drivers write their own logs (MAVLink .tlog) beside it
        sim_vehicles = [vehicle for vehicle in self.config.vehicles if vehicle.driver == SIM_DRIVER_KIND]
        if sim_vehicles:
            resources["sim_world"] = self.world = self._build_world()
        unplaced = [vehicle for vehicle in sim_vehicles if vehicle.initial_position_m is None]
        arena = self.config.arena
        spacing_m = max(self.config.separation_m, self.config.safety.downdraft.radius_m) * 1.5
        placed = random_floor_positions(
            len(unplaced), np.array(arena.min_m), np.array(arena.max_m), spacing_m, self.config.safety.geofence_margin_m + 0.2, placement_rng
        )
        positions = {vehicle.id: position for vehicle, position in zip(unplaced, placed)}
        context = self.bus.driver_context(resources)
        drivers = []
        for vehicle in self.config.vehicles:
            options = dict(vehicle.options)
            if vehicle.driver == SIM_DRIVER_KIND:
                options["initial_position_m"] = tuple(vehicle.initial_position_m or positions[vehicle.id])
            spec = VehicleSpec(vehicle.id, vehicle.driver, vehicle.address, options, vehicle.radius_m)
            drivers.append(create_driver(spec, context))
        return drivers

    def _build_world(self):
        from sim.vehicle_model import MultirotorParams
        from sim.world import SimWorld

        if not isinstance(self.clock, SimClock):
            raise MissionSetupError("simulated vehicles need a SimClock")
        sim = self.config.sim
        world = SimWorld(
            self.clock,
            np.array(self.config.arena.min_m),
            np.array(self.config.arena.max_m),
            physics_rate_hz=sim.physics_rate_hz,
            params=MultirotorParams(max_speed_mps=sim.max_speed_mps, max_accel_mps2=sim.max_accel_mps2),
            rng=self._world_rng,
            pose_noise_m=sim.pose_noise_m,
            battery_capacity_s=sim.battery_capacity_s,
            telemetry_rate_hz=sim.telemetry_rate_hz,
        )
        world.on_collision(self._on_collision)
        return world

    def _on_collision(self, record) -> None:
        self.bus.publish_event(
            Collision(record.time_s, record.vehicle_a, f"{record.vehicle_a} touched {record.vehicle_b}", record.vehicle_b, float(record.distance_m))
        )

    def subscribe_progress(self, listener: ProgressListener):
        """Call ``listener(MissionProgress)`` at the end of every search tick; returns the unsubscribe."""
        return self._progress.subscribe(listener)

    # -- operator -------------------------------------------------------------

    def request_abort(self, reason: str = "operator abort") -> None:
        """End the search and land everything (the operator's 'land all')."""
        if self._abort_reason is None:
            self._abort_reason = reason
            self._supervisor_state, events = self.supervisor.land_all(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
            self.bus.publish_events(events)

    def request_emergency_stop(self) -> None:
        """Cut every motor now. Vehicles fall."""
        self._emergency = True
        self._abort_reason = self._abort_reason or "emergency stop"
        self._supervisor_state, events = self.supervisor.emergency_stop(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
        self.bus.publish_events(events)
        asyncio.get_running_loop().create_task(self._stop_all())

    async def _stop_all(self) -> None:
        results = await asyncio.gather(*(driver.emergency_stop() for driver in self.drivers), return_exceptions=True)
        self._applied[:] = int(Command.STOP)
        for driver, result in zip(self.drivers, results):
            if isinstance(result, BaseException):
                self._fault_event(driver.vehicle_id, "emergency_stop", result)

    # -- phases ---------------------------------------------------------------

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self.bus.publish_event(PhaseChanged(self.clock.now_s(), None, f"phase {phase.value}", phase.value))
        log.info("phase %s", phase.value)

    def _check_abort(self) -> None:
        if self._abort_reason is not None:
            raise _Abort(self._abort_reason)

    async def _all(self, name: str, calls: Sequence) -> None:
        """Run one call per vehicle concurrently; the first failure fails the phase."""
        results = await asyncio.gather(*calls, return_exceptions=True)
        failures = [(driver, result) for driver, result in zip(self.drivers, results) if isinstance(result, BaseException)]
        for driver, error in failures:
            self._fault_event(driver.vehicle_id, name, error)
        if failures:
            raise failures[0][1]

    async def run(self) -> RunSummary:
        """Fly the mission and return its summary. Always lands."""
        writer = FlightLogWriter(self._log_path, self.config) if self._log_path else None
        unsubscribe = self.bus.subscribe_events(writer.write_event) if writer else None
        outcome = "failed"
        try:
            self._enter(Phase.CONNECT)
            await self._all("connect", [driver.connect() for driver in self.drivers])
            if self.mocap is not None:
                await self.mocap.start(self.world, self.drivers)
            self._check_abort()
            self._enter(Phase.ARM)
            await self._all("arm", [driver.arm() for driver in self.drivers])
            self._check_abort()
            self._enter(Phase.TAKEOFF)
            takeoff = self.config.takeoff
            await self._all("takeoff", [driver.takeoff(takeoff.height_m, takeoff.duration_s) for driver in self.drivers])
            self._check_abort()
            self._enter(Phase.SEARCH)
            outcome = await self._search_loop(writer)
        except _Abort as abort:
            outcome = "aborted"
            self._notes.append(f"aborted: {abort}")
        except (TimeoutError, DriverError, MocapUnavailable) as error:
            outcome = "failed"
            self._notes.append(f"failed: {error}")
            log.error("mission failed: %s", error)
        finally:
            await self._settle_commands()
            if not self._emergency:
                self._enter(Phase.LAND)
                await self._land_everything()
            await asyncio.gather(*(driver.close() for driver in self.drivers), return_exceptions=True)
            if self.mocap is not None:
                self.mocap.close()
            self._enter(Phase.DONE)
            self.bus.publish_event(MissionEnded(self.clock.now_s(), None, f"mission {outcome}", outcome))
            summary = self._summary(outcome)
            if writer:
                writer.write_summary(summary.to_record(), self.clock.now_s())
                if unsubscribe:
                    unsubscribe()
                writer.close()
        return summary

    # -- the search loop ------------------------------------------------------

    def _new_search(self) -> SwarmSearch:
        goals = self.config.goals
        return SwarmSearch(
            self.config.algorithm.name,
            self.config.params,
            np.array(goals.positions_m),
            goals.detection_radius_m,
            self._algorithm_rng,
            self._fitness_factory,
        )

    async def _search_loop(self, writer: FlightLogWriter | None) -> str:
        self._search = search = self._new_search()
        period_s = self.config.period_s
        count = len(self.vehicle_ids)
        last_position = self.bus.arrays(self.vehicle_ids).positions_m.copy()
        previous_velocity = np.zeros((count, 3))
        start_s = self.clock.now_s()
        wall_start = time.perf_counter()
        paced = self._paced_by_wall_clock
        for step in range(self.config.loop.max_steps):
            self._check_abort()
            self._step = step
            tick_start = time.perf_counter()
            now_s = self.clock.now_s()
            if paced:
                self._timer.record_lag((tick_start - wall_start) - (now_s - start_s))
            telemetry = self.bus.arrays(self.vehicle_ids)
            positions_m, pose_age_s = self._poses(telemetry)
            known = np.all(np.isfinite(positions_m), axis=-1)
            last_position = np.where(known[:, None], positions_m, last_position)
            fresh = known & (pose_age_s <= self.config.safety.pose_timeout_s) & ~self._faulted
            observation = search.observe(step, last_position, fresh)
            if observation.found_goal_index is not None:
                self._goal_found_event(observation.found_goal_index, step, last_position, now_s)
            if search.finished:
                return "success"
            if not telemetry.airborne.any():
                self._notes.append(f"no vehicle left in the air at step {step}")
                return "failed"
            desired = search.desired_velocity(last_position, previous_velocity)
            snapshot = SwarmSnapshot(
                time_s=now_s,
                vehicle_ids=self.vehicle_ids,
                positions_m=last_position,
                velocities_mps=telemetry.velocities_mps,
                pose_age_s=np.where(known, pose_age_s, np.inf),
                link_ok=telemetry.link_ok & ~self._faulted,
                airborne=telemetry.airborne & ~self._faulted,
            )
            decision = self.supervisor.filter(snapshot, desired, self._supervisor_state)
            self._supervisor_state = decision.state
            self.bus.publish_events(decision.events)
            await self._dispatch(decision.commands, decision.setpoints_mps)
            flying = decision.commands == int(Command.FLY)
            previous_velocity = np.where(flying[:, None], decision.setpoints_mps, 0.0)
            tick_duration_s = time.perf_counter() - tick_start
            self._timer.record(tick_duration_s)
            self._progress.publish(
                MissionProgress(
                    time_s=now_s,
                    step=step,
                    max_steps=self.config.loop.max_steps,
                    goal_index=int(observation.goal_index),
                    goals_total=search.goal_count,
                    global_best_fitness=float(observation.bests.global_fitness),
                    min_separation_m=float(decision.state.min_separation_m),
                    tick_duration_s=tick_duration_s,
                    interventions=interventions_by_rule(decision.events),
                )
            )
            if writer:
                writer.write_tick(
                    TickRecord(
                        time_s=now_s,
                        step=step,
                        phase=self.phase.value,
                        goal_index=observation.goal_index,
                        vehicle_ids=self.vehicle_ids,
                        positions_m=last_position,
                        velocities_mps=telemetry.velocities_mps,
                        setpoints_desired_mps=desired,
                        setpoints_filtered_mps=decision.setpoints_mps,
                        commands=np.asarray(decision.commands),
                        fitness=observation.fitness,
                        personal_best_positions_m=observation.bests.personal_position_m,
                        personal_best_fitness=observation.bests.personal_fitness,
                        global_best_position_m=observation.bests.global_position_m,
                        global_best_fitness=float(observation.bests.global_fitness),
                        tick_duration_s=tick_duration_s,
                    )
                )
            await self.clock.sleep_until(start_s + (step + 1) * period_s)
        self._step = self.config.loop.max_steps
        return "timeout"

    def _poses(self, telemetry) -> tuple[np.ndarray, np.ndarray]:
        """Positions and their ages from the mission's pose source."""
        if self.mocap is not None:
            return self.mocap.snapshot(self.vehicle_ids)
        return telemetry.positions_m, telemetry.age_s

    @property
    def _paced_by_wall_clock(self) -> bool:
        return not isinstance(self.clock, SimClock) or self.clock.realtime

    def _goal_found_event(self, goal_index: int, step: int, positions_m: np.ndarray, now_s: float) -> None:
        goal_m = np.array(self.config.goals.positions_m[goal_index])
        finder = int(np.argmin(np.linalg.norm(positions_m - goal_m, axis=-1)))
        vehicle_id = self.vehicle_ids[finder]
        self.bus.publish_event(GoalFound(now_s, vehicle_id, f"{vehicle_id} found goal {goal_index + 1} at step {step}", goal_index, step, goal_m))

    async def _dispatch(self, commands: np.ndarray, setpoints_mps: np.ndarray) -> None:
        """Driver calls for one tick: setpoints every tick (one batch per driver class,
        awaited), mode changes once each, in the background so a vehicle slow to
        acknowledge never holds up the loop (one command in flight per vehicle)."""
        flying: dict[type[Driver], list[int]] = {}
        for index, driver in enumerate(self.drivers):
            command = int(commands[index])
            if self._faulted[index]:
                continue
            if command == Command.FLY:
                flying.setdefault(type(driver), []).append(index)
                self._applied[index] = command
            elif command != self._applied[index] and index not in self._commands_in_flight:
                self._start_command(index, Command(command))
        batches = [
            driver_class.set_velocities([self.drivers[index] for index in members], setpoints_mps[members])
            for driver_class, members in flying.items()
        ]
        results = await asyncio.gather(*batches, return_exceptions=True)
        for members, errors in zip(flying.values(), results):
            per_vehicle = errors if isinstance(errors, list) else [errors] * len(members)
            for index, error in zip(members, per_vehicle):
                if error is not None:
                    await self._fail_safe(index, "set_velocity", error)

    def _start_command(self, index: int, command: Command) -> None:
        driver = self.drivers[index]
        action = {Command.HOLD: driver.hold, Command.LAND: driver.land, Command.STOP: driver.emergency_stop}[command]
        self._applied[index] = int(command)
        task = asyncio.get_running_loop().create_task(action(), name=f"{driver.vehicle_id}.{action.__name__}")
        self._commands_in_flight[index] = task

        def finished(done: asyncio.Task) -> None:
            del self._commands_in_flight[index]
            if not done.cancelled() and done.exception() is not None:
                self._background(self._fail_safe(index, action.__name__, done.exception()))

        task.add_done_callback(finished)

    def _background(self, coroutine) -> None:
        task = asyncio.get_running_loop().create_task(coroutine)
        self._background_tasks.add(task)
        task.add_done_callback(self._background_tasks.discard)

    async def _settle_commands(self) -> None:
        """Wait for the mode changes and failsafes still under way."""
        while self._commands_in_flight or self._background_tasks:
            await asyncio.gather(*self._commands_in_flight.values(), *self._background_tasks, return_exceptions=True)

    def _fault_event(self, vehicle_id: str, command: str, error: BaseException) -> None:
        self.bus.publish_event(DriverFault(self.clock.now_s(), vehicle_id, f"{command} failed: {error}", command, type(error).__name__))

    async def _fail_safe(self, index: int, command: str, error: BaseException) -> None:
        """A vehicle whose driver failed is landed and steered no more."""
        driver = self.drivers[index]
        self._fault_event(driver.vehicle_id, command, error)
        self._faulted[index] = True
        if command not in ("land", "emergency_stop"):
            try:
                await driver.land()
            except Exception as land_error:  # noqa: BLE001 - reported, nothing more can be done from here
                self._fault_event(driver.vehicle_id, "land", land_error)

    # -- landing and the end ----------------------------------------------------

    async def _land_everything(self) -> None:
        """Land every vehicle that is still airborne and wait until it is down."""
        self._supervisor_state, events = self.supervisor.land_all(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
        self.bus.publish_events(events)
        airborne = [
            driver
            for driver in self.drivers
            if driver.state.flight_state.airborne or driver.state.flight_state is FlightState.ARMED
        ]
        results = await asyncio.gather(*(driver.land() for driver in airborne), return_exceptions=True)
        for driver, result in zip(airborne, results):
            if isinstance(result, BaseException):
                self._fault_event(driver.vehicle_id, "land", result)
        ceiling_m = self.config.arena.max_m[2] - self.config.arena.min_m[2]
        deadline_s = self.clock.now_s() + ceiling_m / LANDING_SPEED_ESTIMATE_MPS + LANDING_GRACE_S
        while self.clock.now_s() < deadline_s:
            if not any(driver.state.flight_state.airborne for driver in airborne):
                return
            await self.clock.sleep(POLL_PERIOD_S)
        still_up = [driver.vehicle_id for driver in airborne if driver.state.flight_state.airborne]
        if still_up:
            self._notes.append(f"not confirmed landed: {', '.join(still_up)}")

    def _summary(self, outcome: str) -> RunSummary:
        state = self._supervisor_state
        found_steps = self._search.found_steps() if self._search else []
        world = self.world
        steps = found_steps[-1] if outcome == "success" and found_steps else self._step
        return RunSummary(
            mission=self.config.name,
            algorithm=self.config.algorithm.name.value,
            vehicles=len(self.vehicle_ids),
            outcome=outcome,
            steps=int(steps),
            mission_time_s=float(self.clock.now_s()),
            goals_total=len(self.config.goals.positions_m),
            steps_to_goal=found_steps,
            crashes=None if world is None else int(world.collision_count),
            min_separation_m=float(state.min_separation_m),
            interventions_by_rule=dict(state.intervention_counts),
            events_by_kind=dict(self.bus.event_counts),
            tick=self._timer.stats(),
            log_path=str(self._log_path) if self._log_path else None,
            notes=list(self._notes),
            mocap=self.mocap.stats_record() if self.mocap is not None else None,
        )
