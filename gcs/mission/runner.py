"""The centralised FFPSO server loop: one mission from connect to landing.

One tick (at ``loop.rate_hz``)::

    poses (telemetry) -> fitness and bests -> algorithm -> supervisor
        -> drivers (one call per vehicle, concurrently) -> flight log

In decentralised mode (``algorithm.mode``) the velocities come from one
agent process per vehicle instead (:mod:`gcs.agent.fleet`, started before
the connect phase, stopped when the search ends); everything else is the same.

Phases: connect -> preflight -> arm -> takeoff -> search (each goal in turn)
-> land. The loop ticks at the loop rate in every phase: each tick reads the
poses, runs the safety supervisor (:meth:`Supervisor.watch` while the
vehicles' own controllers take off and land, :meth:`Supervisor.filter` while
the search steers them), sends what it decides and logs the tick, so an
abort, a low battery or a lost link is acted on within one period in any
phase. Takeoff and landing go in waves that keep every vehicle out of
another's downdraft column (:func:`gcs.safety.plan_waves`); before each
landing wave, a vehicle whose spot below it is not clear (a vehicle on the
ground, an obstacle) flies sideways to one that is, its setpoints filtered
(:mod:`gcs.safety.landing_spots`, :mod:`gcs.safety.landing_moves`). The mission ends
with an :class:`~gcs.mission.outcome.Outcome` and always lands (or disarms)
what it armed.

Scripting use::

    from gcs.config.loader import load_mission
    from gcs.mission import Mission

    summary = asyncio.run(Mission(load_mission("examples/sim-search.yaml"), fast=True).run())
    print(summary.format())
"""

from __future__ import annotations

import asyncio
import functools
import logging
import time
from collections.abc import Awaitable, Callable, Coroutine, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drivers.base import Driver, FleetSetup, VehicleSpec
from drivers.errors import DriverError
from drivers.registry import create_fleet, runs_on_simulated_time
from drivers.resources import Resource
from drivers.sim import WORLD_RESOURCE
from drivers.state import FlightState, LinkState
from gcs.agent.fleet import AgentFleet, AgentStartError, FleetStats, Replies
from gcs.bus import TelemetryBus
from gcs.config.models import AlgorithmMode, MissionConfig
from gcs.config.obstacles import field_obstacles, obstacle_set
from gcs.config.seeds import mission_generators
from gcs.config.setup_checks import PLACEMENT_EDGE_M, PLACEMENT_SPACING
from gcs.config.start_keep_out import mission_keep_out
from gcs.console.commands import CommandKind, CommandResult, OperatorCommand
from gcs.events import AgentLost, Collision, DriverFault, GoalFound, LandingSpotMoved, MissionEnded, OperatorEvent, PhaseChanged
from gcs.log.errors import FlightLogError
from gcs.log.path import expand_log_path
from gcs.log.records import TickRecord
from gcs.log.writer import FlightLogWriter
from gcs.mission.mocap_poses import MocapPoses, MocapUnavailable
from gcs.mission.operator import CommandContext
from gcs.mission.operator import refusal as operator_refusal
from gcs.mission.outcome import Outcome, Phase
from gcs.mission.preflight import PreflightReport, run_preflight
from gcs.mission.progress import (
    MissionProgress,
    ProgressListener,
    interventions_by_rule,
)
from gcs.mission.schedule import TickSchedule
from gcs.mission.spares import FleetSignals, SpareRoster, launch_spare, search_velocity
from gcs.mission.summary import RunSummary
from gcs.mission.timing import TickTimer
from gcs.remote.server import ConsoleServer, ConsoleUnavailable
from gcs.safety import Command, OperatorMode, Supervisor, SwarmSnapshot, conflict_distance_m, landing_waves, takeoff_waves
from gcs.safety.landing_moves import filter_moves
from gcs.safety.landing_spots import LandingSpots, NoClearSpot, plan_landing_spots
from gcs.safety.supervisor import Decision
from gcs.swarm.fitness import NegativeDistance
from gcs.swarm.search import FitnessFactory, SwarmSearch
from sim.kernel.clock import Clock, SimClock, WallClock, wait_for
from sim.kernel.fanout import Fanout
from sim.world import SimWorld

log = logging.getLogger(__name__)

LANDING_SPEED_ESTIMATE_MPS = 0.25
"""The slowest descent the landing wait allows for (metres of height per second)."""
LANDING_GRACE_S = 10.0
"""Added to each landing wave's wait, for touchdown detection and disarming."""
TAKEOFF_GRACE_S = 10.0
"""Added to ``takeoff.duration_s`` before a takeoff wave counts as failed."""
COMMAND_TIMEOUT_S = 5.0
"""How long the landing waits for a land or disarm command to be acknowledged."""
LANDING_SPOT_TOLERANCE_M = 0.05
"""A vehicle this close (horizontally) to its landing spot is there; moved spots keep this much more than the clearance."""
LANDING_MOVE_GAIN_PER_S = 1.5
"""Speed toward a landing spot per metre still to go (capped at ``safety.return_speed_mps``)."""
LANDING_MOVE_GRACE_S = 5.0
"""Added to the longest move's time at ``return_speed_mps`` before the vehicles land where they are."""


class MissionSetupError(ValueError):
    """The mission cannot be set up as asked (before anything flies)."""


class _Abort(Exception):
    """Raised inside the loop when the operator aborts."""


class CheckAborted(Exception):
    """:meth:`Mission.check` was interrupted (Ctrl-C, SIGTERM, :meth:`Mission.request_abort`) before it finished.

    Nothing was armed; the vehicles connected so far were closed.
    """

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


class PhaseFailed(Exception):
    """A phase's call failed for some vehicles; ``failures`` has one line per vehicle."""

    def __init__(self, phase: Phase, failures: Sequence[str]) -> None:
        self.phase = phase
        self.failures = list(failures)
        super().__init__(f"{phase.value} failed: " + "; ".join(self.failures))


class LogUnwritable(MissionSetupError):
    """The flight log cannot be written where the mission or ``--log`` says."""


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
        log_path: str | Path | bool | None = None,
        fitness_factory: FitnessFactory = NegativeDistance,
        drivers: Sequence[Driver] | None = None,
    ) -> None:
        self.config = config
        all_simulated = runs_on_simulated_time(vehicle.driver for vehicle in config.vehicles)
        if fast and not all_simulated and clock is None:
            raise MissionSetupError("--fast needs every vehicle to be simulated (driver: sim)")
        if clock is None:
            clock = SimClock(realtime=not fast) if all_simulated else WallClock()
        if fast and config.pose_source == "mocap":
            raise MissionSetupError("poses over Zenoh arrive in real time: fly pose_source mocap without --fast")
        self.clock = clock
        self.bus = TelemetryBus(clock)
        placement_rng, self._algorithm_rng, self._world_rng = mission_generators(config.seed)
        self.vehicle_ids = tuple(vehicle.id for vehicle in config.vehicles)
        self.goals_m = np.array(config.goals.positions_m, dtype=float).reshape(-1, 3)
        """The goals, in the order searched; the operator can move or add one in flight."""
        self.phase = Phase.IDLE
        self._fitness_factory = fitness_factory
        self._log_path = self._resolve_log_path(log_path)
        self._abort_reason: str | None = None
        self._emergency = False
        self._stop_task: asyncio.Task | None = None
        self.world = None
        self.drivers: list[Driver] = list(drivers) if drivers is not None else self._build_drivers(placement_rng)
        if len(self.drivers) != len(self.vehicle_ids):
            raise MissionSetupError(f"{len(self.drivers)} drivers for {len(self.vehicle_ids)} vehicles")
        self.mocap = MocapPoses(config, clock, config.seed) if config.pose_source == "mocap" else None
        self.supervisor = Supervisor(
            config.safety,
            config.arena,
            config.period_s,
            config.separation_m,
            obstacles=obstacle_set(config.obstacles),
            vehicle_radii_m=[vehicle.radius_m for vehicle in config.vehicles],
        )
        self._supervisor_state = self.supervisor.initial_state(len(self.vehicle_ids))
        self._applied = np.full(len(self.vehicle_ids), int(Command.FLY))
        self._cells = np.array([vehicle.battery_cells or config.safety.battery.cells for vehicle in config.vehicles], dtype=float)
        self._faulted = np.zeros(len(self.vehicle_ids), dtype=bool)
        self._commands_in_flight: dict[int, asyncio.Task] = {}
        self._background_tasks: set[asyncio.Task] = set()
        self._unawaited_tasks: set[asyncio.Task] = set()
        self._timer = TickTimer(config.period_s)
        self._schedule = TickSchedule(0.0, config.period_s)
        self._manoeuvres: dict[int, asyncio.Task] = {}
        self._spares = SpareRoster(
            self.vehicle_ids, [vehicle.role for vehicle in config.vehicles], self.bus.publish_event, self._launch_spare, self._fail_safe,
            launch_radius_m=self._column_radius_m(),
        )  # fmt: skip
        self._writer: FlightLogWriter | None = None
        self._phase_ticks = 0
        self.preflight_report: PreflightReport | None = None
        self._search: SwarmSearch | None = None
        self._step = 0
        self._notes: list[str] = []
        self._progress: Fanout[MissionProgress] = Fanout("progress")
        self._ticks: Fanout[TickRecord] = Fanout("tick")
        self.console: ConsoleServer | None = None  # the remote consoles' session while the mission runs (console.publish)
        self.agents: AgentFleet | None = None  # decentralised mode: the vehicles' agent processes while the search runs
        self.agent_stats: FleetStats | None = None  # decentralised mode: what the agents reported, once they are stopped
        self._goal_moves = 0  # times the operator moved the goal being searched for (with the goal index: the agents' goal epoch)

    # -- set-up ---------------------------------------------------------------

    def _resolve_log_path(self, log_path: str | Path | bool | None) -> Path | None:
        if log_path is False or (log_path is None and not self.config.log.enabled):
            return None
        template = self.config.log.path if log_path in (None, True) else str(log_path)
        return Path(expand_log_path(template, self.config.name))

    def _build_drivers(self, placement_rng: np.random.Generator) -> list[Driver]:
        resources: dict[str, object] = {}
        if self._log_path is not None:
            resources[Resource.FLIGHT_LOG_PATH] = str(self._log_path)  # drivers write their own logs (MAVLink .tlog) beside it
        arena = self.config.arena
        setup = FleetSetup(
            clock=self.clock,
            arena_min_m=tuple(arena.min_m),
            arena_max_m=tuple(arena.max_m),
            placement_rng=placement_rng,
            rng=self._world_rng,
            settings={"sim": self.config.sim.model_dump()},
            floor_spacing_m=max(self.config.separation_m, self.config.safety.downdraft.radius_m) * PLACEMENT_SPACING,
            floor_margin_m=self.config.safety.geofence_margin_m + PLACEMENT_EDGE_M,
            start_positions_m={
                vehicle.id: tuple(vehicle.initial_position_m) for vehicle in self.config.vehicles if vehicle.initial_position_m is not None
            },
            floor_keep_out=mission_keep_out(self.config),
        )
        specs = [
            VehicleSpec(vehicle.id, vehicle.driver, vehicle.address, dict(vehicle.options), vehicle.radius_m)
            for vehicle in self.config.vehicles
        ]
        context = self.bus.driver_context(resources)
        drivers = create_fleet(specs, context, setup)
        self.world = context.resources.get(WORLD_RESOURCE)
        if isinstance(self.world, SimWorld):
            self.world.on_collision(self._on_collision)
        return drivers

    def _on_collision(self, record) -> None:
        self.bus.publish_event(
            Collision(
                record.time_s,
                record.vehicle_a,
                f"{record.vehicle_a} touched {record.vehicle_b}",
                record.vehicle_b,
                float(record.distance_m),
            )
        )

    def subscribe_progress(self, listener: ProgressListener):
        """Call ``listener(MissionProgress)`` at the end of every search tick; returns the unsubscribe."""
        return self._progress.subscribe(listener)

    def subscribe_ticks(self, listener: Callable[[TickRecord], None]) -> Callable[[], None]:
        """Call ``listener(TickRecord)`` with every tick the flight log gets (every phase); returns the unsubscribe."""
        return self._ticks.subscribe(listener)

    # -- operator -------------------------------------------------------------

    def request_abort(self, reason: str = "operator abort") -> None:
        """Land everything now, in any phase (the operator's 'land all'); acted on within one period.

        Vehicles climbing land from where they are; vehicles still on the
        ground disarm; a connect or preflight under way is given up.
        """
        if self._abort_reason is None:
            self._abort_reason = reason
        self._supervisor_state, events = self.supervisor.land_all(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
        self.bus.publish_events(events)

    def request_emergency_stop(self) -> None:
        """Cut every motor now. Vehicles fall."""
        if self._emergency:
            return
        self._emergency = True
        self._abort_reason = self._abort_reason or "emergency stop"
        self._supervisor_state, events = self.supervisor.emergency_stop(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
        self.bus.publish_events(events)
        for task in self._manoeuvres.values():
            task.cancel()
        self._stop_task = asyncio.get_running_loop().create_task(self._stop_all(), name="emergency_stop")

    async def _stop_all(self) -> None:
        results = await asyncio.gather(*(driver.emergency_stop() for driver in self.drivers), return_exceptions=True)
        self._applied[:] = int(Command.STOP)
        for driver, result in zip(self.drivers, results, strict=True):
            if isinstance(result, BaseException):
                self._fault_event(driver.vehicle_id, "emergency_stop", result)

    def operator(self, command: OperatorCommand, source: str = "local") -> CommandResult:
        """Carry out one operator command through the supervisor, or refuse it with a reason; the
        ``operator`` event (:class:`~gcs.events.OperatorEvent`) goes on the bus and into the flight log.

        Accepted commands act within one period: land, hold and resume of one
        vehicle, pause and resume of the search (the swarm holds, the bests
        are kept), a goal moved or added (inside the fence), land all,
        emergency stop. ``source`` names where the command came from.
        """
        now_s = self.clock.now_s()
        refusal = operator_refusal(command, self._command_context())
        if not refusal:
            self._apply(command, now_s)
        result = CommandResult(command, not refusal, refusal, now_s)
        self.bus.publish_event(
            OperatorEvent(
                now_s, command.vehicle_id, f"operator: {result.describe()}", command.kind.value, result.accepted, refusal,
                command.goal_index, command.position_m, source,
            )
        )  # fmt: skip
        return result

    def _command_context(self) -> CommandContext:
        state = self._supervisor_state
        telemetry = self.bus.arrays(self.vehicle_ids)
        return CommandContext(
            phase=self.phase,
            vehicle_ids=self.vehicle_ids,
            airborne=telemetry.airborne & ~self._faulted,
            latched_commands=state.latched_commands,
            operator_held=state.operator_held,
            search_paused=state.search_paused,
            operator_mode=state.operator_mode,
            goal_count=len(self.goals_m),
            goal_index=int(self._search.goal_index) if self._search is not None else 0,
            fence=self.supervisor.fence,
            obstacles=self._search.obstacles if self._search is not None else None,
        )

    def _apply(self, command: OperatorCommand, now_s: float) -> None:
        """An accepted command, through the supervisor (its events on the bus)."""
        kind, state, supervisor = command.kind, self._supervisor_state, self.supervisor
        index = self.vehicle_ids.index(command.vehicle_id) if command.vehicle_id is not None else -1
        vehicle_id = str(command.vehicle_id)
        if kind is CommandKind.LAND_ALL:
            self.request_abort("operator: land all")
            return
        if kind is CommandKind.EMERGENCY_STOP:
            self.request_emergency_stop()
            return
        if kind is CommandKind.SET_GOAL:
            self._set_goal(int(command.goal_index or 0), np.array(command.position_m, dtype=float))
            return
        if kind is CommandKind.LAND:
            state, events = supervisor.land_vehicle(state, now_s, index, vehicle_id)
            self._spares.operator_landed(index)
            manoeuvre = self._manoeuvres.get(index)
            if manoeuvre is not None and not manoeuvre.done():  # a takeoff under way gives way to the landing
                manoeuvre.cancel()
        elif kind in (CommandKind.HOLD, CommandKind.RESUME):
            state, events = supervisor.hold_vehicle(state, now_s, index, vehicle_id, held=kind is CommandKind.HOLD)
        else:
            state, events = supervisor.pause_search(state, now_s, self.vehicle_ids, paused=kind is CommandKind.PAUSE_SEARCH)
        self._supervisor_state = state
        self.bus.publish_events(events)

    def _set_goal(self, index: int, goal_m: np.ndarray) -> None:
        if self._search is not None and index == int(self._search.goal_index):
            self._goal_moves += 1  # the agents forget their bests of the moved goal (decentralised mode)
        if index == len(self.goals_m):
            self.goals_m = np.concatenate([self.goals_m, goal_m[None]])
        else:
            self.goals_m = self.goals_m.copy()
            self.goals_m[index] = goal_m
        if self._search is not None:
            self._search.set_goal(index, goal_m)

    @property
    def abort_requested(self) -> bool:
        return self._abort_reason is not None

    # -- phases ---------------------------------------------------------------

    def _enter(self, phase: Phase) -> None:
        self.phase = phase
        self._phase_ticks = 0
        self.bus.publish_event(PhaseChanged(self.clock.now_s(), None, f"phase {phase.value}", phase))
        log.info("phase %s", phase.value)

    def _check_abort(self) -> None:
        if self._abort_reason is not None:
            raise _Abort(self._abort_reason)

    def _open_log(self) -> FlightLogWriter | None:
        if self._log_path is None:
            return None
        try:
            return FlightLogWriter(self._log_path, self.config)
        except FlightLogError as error:
            raise LogUnwritable(str(error)) from error

    async def run(self) -> RunSummary:
        """Fly the mission and return its summary. Always lands what it armed.

        Raises :class:`LogUnwritable` (before anything starts) when the flight
        log cannot be created.
        """
        console = self.console = await self._open_console()
        try:
            writer = self._writer = self._open_log()
        except LogUnwritable:
            if console is not None:
                console.close()
            raise
        unsubscribe = self.bus.subscribe_events(writer.write_event) if writer else None
        outcome = Outcome.FAILED
        self._schedule = TickSchedule(self.clock.now_s(), self.config.period_s)
        try:
            outcome = await self._fly()
        except _Abort as abort:
            outcome = Outcome.ABORTED
            self._notes.append(f"aborted: {abort}")
        except PhaseFailed as error:
            outcome = Outcome.FAILED
            self._notes.extend(f"{error.phase.value} failed: {failure}" for failure in error.failures)
            log.error(
                "mission failed in %s (%d of %d vehicles; the summary lists them)",
                error.phase.value,
                len(error.failures),
                len(self.vehicle_ids),
            )
        except (TimeoutError, DriverError, MocapUnavailable) as error:
            outcome = Outcome.FAILED
            self._notes.append(f"failed: {error}")
            log.error("mission failed: %s", error)
        finally:
            await self._wind_down()
            self._enter(Phase.DONE)
            self.bus.publish_event(MissionEnded(self.clock.now_s(), None, f"mission {outcome.value}", outcome))
            summary = self._summary(outcome)
            if writer:
                writer.write_summary(summary.to_record(), self.clock.now_s())
                if unsubscribe:
                    unsubscribe()
                writer.close()
            if console is not None:
                console.close(summary)
        return summary

    async def _open_console(self) -> ConsoleServer | None:
        """The remote consoles' session when ``console.publish`` (:mod:`gcs.remote`); a failure stops the mission before it starts."""
        if not self.config.console.publish:
            return None
        try:
            return await ConsoleServer.open(self.config, self.bus, self.subscribe_progress, self.operator)
        except ConsoleUnavailable as error:
            raise MissionSetupError(f"console: {error}") from error

    async def _fly(self) -> Outcome:
        """Every phase up to the end of the search; the landing follows in :meth:`_wind_down`."""
        await self._start_agents()
        await self._connect()
        if self.config.preflight.enabled:
            report = await self.preflight()
            if not report.passed:
                self._notes.extend(f"preflight: {reason}" for reason in report.reasons())
                return Outcome.PREFLIGHT_FAILED
        self._enter(Phase.ARM)
        starters = self._spares.active_at_start  # spares stay disarmed on the ground until one is needed
        await self._manoeuvre(Phase.ARM, {index: driver.arm for index, driver in enumerate(self.drivers) if starters[index]})
        self._enter(Phase.TAKEOFF)
        await self._takeoff()
        self._enter(Phase.SEARCH)
        try:
            return await self._search_loop()
        finally:
            await self._stop_agents()

    async def _connect(self) -> None:
        """The connect phase: every driver's link, then the mocap link's first poses."""
        self._enter(Phase.CONNECT)
        await self._manoeuvre(Phase.CONNECT, {index: driver.connect for index, driver in enumerate(self.drivers)})
        if self.mocap is not None:
            await self._while_ticking(self.mocap.start(self.world, self.drivers))
        self._check_abort()

    async def preflight(self) -> PreflightReport:
        """Check every connected vehicle (:mod:`gcs.mission.preflight`); the report is kept and logged."""
        self._enter(Phase.PREFLIGHT)
        mocap_snapshot = self.mocap.snapshot if self.mocap is not None else None
        report = await run_preflight(
            self.config, self.drivers, self.clock, mocap_snapshot,
            keep_going=lambda: not self.abort_requested, on_poll=self._watch_tick,
        )  # fmt: skip
        self.preflight_report = report
        self._check_abort()
        for line in report.reasons():
            log.warning("preflight: %s", line)
        return report

    async def check(self) -> PreflightReport:
        """``flysafe preflight``: connect, check every vehicle, close; nothing arms or flies."""
        try:
            await self._connect()
            return await self.preflight()
        except _Abort as abort:
            raise CheckAborted(str(abort)) from None
        finally:
            await self._close_all()

    # -- manoeuvres: one call per vehicle, supervised tick by tick -------------

    async def _manoeuvre(
        self,
        phase: Phase,
        calls: Mapping[int, Callable[[], Coroutine[Any, Any, object]]],
        *,
        timeout_s: float | None = None,
    ) -> None:
        """Run one call per vehicle concurrently while the loop ticks (supervised, logged).

        An abort cancels what is under way and raises at the next tick; the
        supervisor's commands for a vehicle (land on a critical battery, hold
        on a stale pose) cancel that vehicle's call. When every call is done,
        the failures (one line per vehicle) raise :class:`PhaseFailed`.
        """
        loop = asyncio.get_running_loop()
        tasks: dict[int, asyncio.Task[object]] = {
            index: loop.create_task(call(), name=f"{self.vehicle_ids[index]}.{phase.value}") for index, call in calls.items()
        }
        self._manoeuvres = tasks
        deadline_s = None if timeout_s is None else self.clock.now_s() + timeout_s
        try:
            while not all(task.done() for task in tasks.values()):
                await self._watch_tick()
                if deadline_s is not None and self.clock.now_s() >= deadline_s:
                    late = [self.vehicle_ids[index] for index, task in tasks.items() if not task.done()]
                    raise PhaseFailed(phase, [f"{vehicle_id}: not done within {timeout_s:g} s" for vehicle_id in late])
                await self._next_tick()
        finally:
            self._manoeuvres = {}
            pending = [task for task in tasks.values() if not task.done()]
            for task in pending:
                task.cancel()
            await asyncio.gather(*pending, return_exceptions=True)
        failures = []
        for index, task in tasks.items():
            error = None if task.cancelled() else task.exception()
            if error is not None:
                vehicle_id = self.vehicle_ids[index]
                self._fault_event(vehicle_id, phase.value, error)
                text = str(error).splitlines()[0] if str(error) else type(error).__name__
                failures.append(text if text.startswith(f"{vehicle_id}:") else f"{vehicle_id}: {text}")
        self._check_abort()
        if failures:
            raise PhaseFailed(phase, failures)

    async def _while_ticking(self, awaitable: Awaitable[object]) -> None:
        """Await one set-up step (the mocap link's first poses) while the loop ticks; an abort cancels it."""
        task: asyncio.Future[object] = asyncio.ensure_future(awaitable)
        try:
            while not task.done():
                await self._watch_tick()
                await self._next_tick()
        finally:
            if not task.done():
                task.cancel()
                await asyncio.gather(task, return_exceptions=True)
        task.result()

    async def _takeoff(self) -> None:
        """Take off in waves that keep every vehicle out of another's downdraft column."""
        takeoff = self.config.takeoff
        positions_m = self.bus.arrays(self.vehicle_ids).positions_m
        for wave in self._waves(positions_m, descending=False):
            calls = {
                int(index): functools.partial(self.drivers[int(index)].takeoff, takeoff.height_m, takeoff.duration_s)
                for index in wave
                if not self._faulted[int(index)]
                and self._supervisor_state.latched_commands[int(index)] == Command.FLY
                and self._spares.active_at_start[int(index)]
            }
            await self._manoeuvre(Phase.TAKEOFF, calls, timeout_s=takeoff.duration_s * 2.0 + TAKEOFF_GRACE_S)

    def _waves(self, positions_m: np.ndarray, *, descending: bool, among: np.ndarray | None = None) -> list[np.ndarray]:
        """Waves of vehicle indices (of ``among``, default all) that may climb or descend together.

        A vehicle whose position is unknown goes alone, after the others.
        """
        separation_m = self.config.separation_m
        radius_m = self._column_radius_m()
        members = np.arange(len(self.vehicle_ids)) if among is None else np.flatnonzero(among)
        known = members[np.all(np.isfinite(positions_m[members]), axis=-1)]
        unknown = np.setdiff1d(members, known)
        planner = landing_waves if descending else takeoff_waves
        waves = [known[wave] for wave in planner(positions_m[known], radius_m, separation_m)] if known.size else []
        return waves + [np.array([index]) for index in unknown.tolist()]

    def _column_radius_m(self) -> float:
        """The radius the waves keep vehicles apart by: the downdraft column's, or the separation when the rule is off."""
        downdraft = self.config.safety.downdraft
        return downdraft.radius_m if downdraft.enabled else self.config.separation_m

    # -- one tick --------------------------------------------------------------

    def _snapshot(self, now_s: float, telemetry, positions_m: np.ndarray, pose_age_s: np.ndarray) -> SwarmSnapshot:
        known = np.all(np.isfinite(positions_m), axis=-1)
        return SwarmSnapshot(
            time_s=now_s,
            vehicle_ids=self.vehicle_ids,
            positions_m=positions_m,
            velocities_mps=telemetry.velocities_mps,
            pose_age_s=np.where(known, pose_age_s, np.inf),
            link_ok=telemetry.link_ok & ~self._faulted,
            airborne=telemetry.airborne & ~self._faulted,
            battery_v_per_cell=telemetry.battery_v / self._cells,
            battery_fraction=telemetry.battery_fraction,
            link_quality=telemetry.link_quality,
        )

    async def _watch_tick(self) -> None:
        """A tick while the vehicles' own controllers fly (or before they do): supervise, act, log."""
        self._check_abort()
        tick_start = time.perf_counter()
        now_s = self.clock.now_s()
        self._timer.record_lag(self._schedule.lag_s(now_s))
        telemetry = self.bus.arrays(self.vehicle_ids)
        positions_m, pose_age_s = self._poses(telemetry)
        zeros = np.zeros((len(self.vehicle_ids), 3))
        if self.phase is Phase.CONNECT:  # no link is up yet: nothing to supervise, only to record
            decision = Decision(zeros, self._supervisor_state.latched_commands, (), self._supervisor_state)
        else:
            snapshot = self._snapshot(now_s, telemetry, positions_m, pose_age_s)
            decision = self.supervisor.watch(snapshot, self._supervisor_state)
            self._supervisor_state = decision.state
            self.bus.publish_events(decision.events)
            self._act_on_commands(decision, snapshot.airborne)
        self._write_tick(
            now_s, self._phase_ticks, positions_m, telemetry.velocities_mps, zeros, decision, None, time.perf_counter() - tick_start
        )
        self._phase_ticks += 1

    def _act_on_commands(self, decision: Decision, airborne: np.ndarray) -> None:
        """Hold, land or stop the vehicles the supervisor says to, cancelling their manoeuvre first.

        In the landing phase the waves decide when each vehicle lands; only an
        emergency stop is sent from here then.
        """
        for index in np.flatnonzero((decision.commands != Command.FLY) & airborne).tolist():
            command = Command(int(decision.commands[index]))
            if self.phase is Phase.LAND and command is not Command.STOP:
                continue
            if self._faulted[index] or command == self._applied[index] or index in self._commands_in_flight:
                continue
            manoeuvre = self._manoeuvres.get(index)
            if manoeuvre is not None and not manoeuvre.done():
                manoeuvre.cancel()
            self._start_command(index, command)

    async def _next_tick(self) -> None:
        """Sleep until the next tick is due; after a stall, skip the ticks it overtook."""
        skipped = self._schedule.advance(self.clock.now_s())
        if skipped:
            self._timer.record_skipped(skipped)
            log.warning("the loop fell %d ticks behind; skipped them (no burst of stale setpoints)", skipped)
        await self.clock.sleep_until(self._schedule.due_s)

    def _write_tick(
        self,
        now_s: float,
        step: int,
        positions_m: np.ndarray,
        velocities_mps: np.ndarray,
        desired_mps: np.ndarray,
        decision: Decision,
        observation,
        tick_duration_s: float,
    ) -> None:
        if self._writer is None and not self._ticks:
            return
        count = len(self.vehicle_ids)
        nan_vector, nan_scalar = np.full((count, 3), np.nan), np.full(count, np.nan)
        bests = observation.bests if observation is not None else None
        self._log_tick(
            TickRecord(
                time_s=now_s,
                step=step,
                phase=self.phase.value,
                goal_index=int(observation.goal_index)
                if observation is not None
                else (int(self._search.goal_index) if self._search else 0),
                vehicle_ids=self.vehicle_ids,
                positions_m=positions_m,
                velocities_mps=velocities_mps,
                setpoints_desired_mps=desired_mps,
                setpoints_filtered_mps=decision.setpoints_mps,
                commands=np.asarray(decision.commands),
                fitness=observation.fitness if observation is not None else nan_scalar,
                personal_best_positions_m=bests.personal_position_m if bests is not None else nan_vector,
                personal_best_fitness=bests.personal_fitness if bests is not None else nan_scalar,
                global_best_position_m=bests.global_position_m if bests is not None else np.full(3, np.nan),
                global_best_fitness=float(bests.global_fitness) if bests is not None else np.nan,
                tick_duration_s=tick_duration_s,
            )
        )

    def _log_tick(self, record: TickRecord) -> None:
        """The tick to the flight log and to the tick listeners (a live view)."""
        if self._writer is not None:
            self._writer.write_tick(record)
        self._ticks.emit(record)

    # -- the search loop ------------------------------------------------------

    def _new_search(self) -> SwarmSearch:
        return SwarmSearch(
            self.config.algorithm.name,
            self.config.params,
            self.goals_m.copy(),
            self.config.goals.detection_radius_m,
            self._algorithm_rng,
            self._fitness_factory,
            obstacles=field_obstacles(
                self.config.obstacles, (vehicle.radius_m for vehicle in self.config.vehicles), self.config.safety.obstacle_margin_m
            ),
        )

    async def _search_loop(self) -> Outcome:
        self._search = search = self._new_search()
        count = len(self.vehicle_ids)
        last_position = self.bus.arrays(self.vehicle_ids).positions_m.copy()
        previous_velocity = np.zeros((count, 3))
        self._schedule.advance(self.clock.now_s())
        await self.clock.sleep_until(self._schedule.due_s)
        step = 0
        while step < self.config.loop.max_steps:
            self._check_abort()
            self._step = step
            tick_start = time.perf_counter()
            now_s = self.clock.now_s()
            self._timer.record_lag(self._schedule.lag_s(now_s))
            telemetry = self.bus.arrays(self.vehicle_ids)
            positions_m, pose_age_s = self._poses(telemetry)
            known = np.all(np.isfinite(positions_m), axis=-1)
            last_position = np.where(known[:, None], positions_m, last_position)
            joined = self._spares_tick(now_s, telemetry, last_position)
            search.restart_agents(joined, last_position)  # a newcomer's personal best starts from its first pose
            in_search = self._spares.in_search
            fresh = known & (pose_age_s <= self.config.safety.pose_timeout_s) & ~self._faulted & telemetry.link_ok & in_search
            observation = search.observe(step, last_position, fresh)
            if observation.found_goal_index is not None:
                self._goal_found_event(observation.found_goal_index, step, last_position, now_s)
            if search.finished:
                return Outcome.SUCCESS
            ended = self._search_over(telemetry, step)
            if ended is not None:
                return ended
            paused = self._supervisor_state.search_paused  # the swarm holds; the bests are kept, no step is spent
            if self.agents is not None:  # every agent is ticked, paused or not; only vehicles in the search follow theirs
                desired = await self._agent_velocities(step, now_s, last_position, previous_velocity, observation, fresh)
                desired = np.zeros((count, 3)) if paused else np.where(in_search[:, None], desired, 0.0)
            else:
                desired = np.zeros((count, 3)) if paused else search_velocity(search, last_position, previous_velocity, in_search)
            snapshot = self._snapshot(now_s, telemetry, last_position, pose_age_s)
            decision = self.supervisor.filter(snapshot, desired, self._supervisor_state, own_control=self._spares.launching)
            self._supervisor_state = decision.state
            self.bus.publish_events(decision.events)
            self._dispatch_in_background(decision.commands, snapshot.airborne)
            await self._send_setpoints(decision.commands, decision.setpoints_mps)
            flying = decision.commands == int(Command.FLY)
            previous_velocity = np.where(flying[:, None], decision.setpoints_mps, 0.0)
            tick_duration_s = time.perf_counter() - tick_start
            self._timer.record(tick_duration_s)
            self._progress.emit(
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
            self._write_tick(now_s, step, last_position, telemetry.velocities_mps, desired, decision, observation, tick_duration_s)
            step += 0 if paused else 1
            await self._next_tick()
            if paused and isinstance(self.clock, SimClock) and not self.clock.realtime:
                # Paused, a fast mission ticks in real time: nothing is searched, so nothing is gained by
                # hurrying, and simulated batteries should not drain at many times real speed while it waits.
                await asyncio.sleep(self.config.period_s)
        self._step = self.config.loop.max_steps
        return Outcome.TIMEOUT

    # -- decentralised mode: the agents' setpoints instead of the central algorithm's --

    async def _start_agents(self) -> None:
        """Decentralised mode: start one agent process per vehicle before anything connects (gcs.agent.fleet)."""
        if self.config.algorithm.mode is not AlgorithmMode.DECENTRALISED:
            return
        try:
            self.agents = await AgentFleet.start(self.config)
        except (AgentStartError, OSError, ValueError) as error:
            raise PhaseFailed(Phase.CONNECT, [f"agents: {error}"]) from error

    async def _stop_agents(self) -> None:
        agents, self.agents = self.agents, None
        if agents is not None:
            await agents.close()
            self.agent_stats = agents.stats
            self._notes.append(agents.stats.describe())

    async def _agent_velocities(
        self, step: int, now_s: float, positions_m: np.ndarray, velocities_mps: np.ndarray, observation, fresh
    ) -> np.ndarray:
        """The agents' setpoints for this tick; a lost agent's vehicle, or one whose agent asks, lands (latched).

        A vehicle whose agent has not answered this tick (but is not lost yet) is asked for zero velocity.
        """
        if self.agents is None:
            raise RuntimeError("the agents are not running")
        fitness = np.where(fresh, observation.fitness, -np.inf)
        epoch = int(observation.goal_index) + self._goal_moves
        replies: Replies = await self.agents.exchange(step, now_s, epoch, positions_m, velocities_mps, fitness)
        for lost in replies.lost:
            vehicle_id = self.vehicle_ids[lost.index]
            how = f"exit code {lost.exit_code}" if lost.exit_code is not None else f"{lost.missed_ticks} ticks without a setpoint"
            self.bus.publish_event(
                AgentLost(now_s, vehicle_id, f"agent of {vehicle_id} lost ({how}): landing", lost.missed_ticks, lost.exit_code)
            )
        landing = replies.land_requested | self.agents.lost  # every agent lost so far, this tick's included
        latched = self._supervisor_state.latched_commands
        latched = np.where(landing, np.maximum(latched, int(Command.LAND)), latched).astype(latched.dtype)
        self._supervisor_state = self._supervisor_state.with_changes(latched_commands=latched)
        return np.where(replies.replied[:, None], replies.setpoints_mps, 0.0)

    def _search_over(self, telemetry, step: int) -> Outcome | None:
        """The search cannot go on: no vehicle left that can be reached and steered.

        A vehicle is silent when its link is lost or nothing (no telemetry
        pose) has come from it for ``pose_loss_land_s``; when every vehicle
        still in the air is silent, the mission ends as ``link_lost``.
        """
        latched = self._supervisor_state.latched_commands
        silent = self._silent(telemetry)
        reachable = ~silent & ~self._faulted
        searching = telemetry.airborne & reachable & (latched < Command.LAND)
        if searching.any() or self._spares.replacement_coming:
            return None
        if silent.any() and not (telemetry.airborne & reachable).any():
            names = ", ".join(vehicle_id for vehicle_id, quiet in zip(self.vehicle_ids, silent, strict=True) if quiet)
            self._notes.append(f"link lost: {names} (step {step})")
            return Outcome.LINK_LOST
        self._notes.append(f"no vehicle left searching at step {step}")
        return Outcome.FAILED

    def _poses(self, telemetry) -> tuple[np.ndarray, np.ndarray]:
        """Positions and their ages from the mission's pose source."""
        if self.mocap is not None:
            return self.mocap.snapshot(self.vehicle_ids)
        return telemetry.positions_m, telemetry.age_s

    def _goal_found_event(self, goal_index: int, step: int, positions_m: np.ndarray, now_s: float) -> None:
        goal_m = self.goals_m[goal_index].copy()
        distance_m = np.where(self._spares.in_search, np.linalg.norm(positions_m - goal_m, axis=-1), np.inf)
        finder = int(np.argmin(distance_m))  # found by a vehicle in the search (not a spare on the ground)
        vehicle_id = self.vehicle_ids[finder]
        self.bus.publish_event(
            GoalFound(now_s, vehicle_id, f"{vehicle_id} found goal {goal_index + 1} at step {step}", goal_index, step, goal_m)
        )

    def _dispatch_in_background(self, commands: np.ndarray, airborne: np.ndarray) -> None:
        """Mode changes (hold, land, stop), once each and in the background, so a vehicle slow to
        acknowledge never holds up the loop (one command in flight per vehicle)."""
        for index in np.flatnonzero((commands != Command.FLY) & airborne & ~self._faulted).tolist():
            if commands[index] != self._applied[index] and index not in self._commands_in_flight:
                manoeuvre = self._manoeuvres.get(index)
                if manoeuvre is not None and not manoeuvre.done():  # a spare's climb gives way to the command
                    manoeuvre.cancel()
                self._start_command(index, Command(int(commands[index])))

    async def _send_setpoints(self, commands: np.ndarray, setpoints_mps: np.ndarray) -> None:
        """This tick's setpoints, one batch per driver class, awaited."""
        flying: dict[type[Driver], list[int]] = {}
        for index in np.flatnonzero((commands == Command.FLY) & ~self._faulted & ~self._spares.launching).tolist():
            flying.setdefault(type(self.drivers[index]), []).append(index)
            self._applied[index] = int(Command.FLY)
        batches = [
            driver_class.set_velocities([self.drivers[index] for index in members], setpoints_mps[members])
            for driver_class, members in flying.items()
        ]
        results = await asyncio.gather(*batches, return_exceptions=True)
        for members, errors in zip(flying.values(), results, strict=True):
            per_vehicle = errors if isinstance(errors, list) else [errors] * len(members)
            for index, error in zip(members, per_vehicle, strict=True):
                if error is not None:
                    self._fail_safe(index, "set_velocity", error)

    def _spares_tick(self, now_s: float, telemetry, positions_m: np.ndarray) -> np.ndarray:
        """The spares' part of a search tick (:mod:`gcs.mission.spares`); returns the vehicles that joined the search."""
        state = self._supervisor_state
        airborne = telemetry.airborne & ~self._faulted
        # The rule watches airborne batteries; a spare on the ground is judged by what its battery would raise up there.
        on_ground = self.supervisor.vehicle_rules.battery.ground_alarm(telemetry.battery_v / self._cells, telemetry.battery_fraction)
        signals = FleetSignals(
            airborne=airborne,
            silent=self._silent(telemetry),
            faulted=self._faulted,
            latched_commands=state.latched_commands,
            battery_alarm=np.where(airborne, state.battery_alarm, np.maximum(state.battery_alarm, on_ground)),
            positions_m=positions_m,
        )
        allowed = not state.search_paused and state.operator_mode is OperatorMode.NONE and self._abort_reason is None
        return self._spares.update(now_s, signals, launch_allowed=allowed)

    def _launch_spare(self, index: int) -> asyncio.Task:
        """A spare's arm and takeoff in the background, as a manoeuvre (a supervisor or operator command cancels it)."""
        driver, takeoff = self.drivers[index], self.config.takeoff
        timeout_s = takeoff.duration_s * 2.0 + TAKEOFF_GRACE_S
        launch = launch_spare(driver, self.clock, takeoff.height_m, takeoff.duration_s, timeout_s)
        task = asyncio.get_running_loop().create_task(launch, name=f"{driver.vehicle_id}.launch")
        self._manoeuvres[index] = task
        return task

    def _start_command(self, index: int, command: Command) -> None:
        driver = self.drivers[index]
        action = {Command.HOLD: driver.hold, Command.LAND: driver.land, Command.STOP: driver.emergency_stop}[command]
        self._applied[index] = int(command)
        task = asyncio.get_running_loop().create_task(action(), name=f"{driver.vehicle_id}.{action.__name__}")
        self._commands_in_flight[index] = task

        def finished(done: asyncio.Task) -> None:
            self._commands_in_flight.pop(index, None)
            error = None if done.cancelled() else done.exception()
            if error is not None:
                self._fail_safe(index, action.__name__, error)

        task.add_done_callback(finished)

    def _background(self, coroutine) -> None:
        task = asyncio.get_running_loop().create_task(coroutine)
        self._background_tasks.add(task)
        task.add_done_callback(self._background_tasks.discard)

    async def _settle_commands(self, timeout_s: float = COMMAND_TIMEOUT_S) -> None:
        """Wait (bounded) for the mode changes and failsafes still under way; cancel what outlives it."""
        deadline_s = self.clock.now_s() + timeout_s
        while (self._commands_in_flight or self._background_tasks) and self.clock.now_s() < deadline_s:
            await self.clock.sleep(min(self.config.period_s, max(deadline_s - self.clock.now_s(), 0.0)))
        for task in [*self._commands_in_flight.values(), *self._background_tasks]:
            task.cancel()
        await asyncio.gather(*self._commands_in_flight.values(), *self._background_tasks, return_exceptions=True)

    def _fault_event(self, vehicle_id: str, command: str, error: BaseException) -> None:
        self.bus.publish_event(DriverFault(self.clock.now_s(), vehicle_id, f"{command} failed: {error}", command, type(error).__name__))

    def _fail_safe(self, index: int, command: str, error: BaseException) -> None:
        """A vehicle whose driver failed is steered no more and landed, in the background."""
        driver = self.drivers[index]
        self._fault_event(driver.vehicle_id, command, error)
        if self._faulted[index]:
            return
        self._faulted[index] = True
        if command not in ("land", "emergency_stop"):
            self._background(self._land_faulted(driver))

    async def _land_faulted(self, driver: Driver) -> None:
        try:
            await driver.land()
        except Exception as land_error:  # noqa: BLE001 - reported, nothing more can be done from here
            self._fault_event(driver.vehicle_id, "land", land_error)

    # -- landing and the end ----------------------------------------------------

    async def _wind_down(self) -> None:
        """After the last phase, however it ended: land (or disarm) what was armed, then close."""
        await self._stop_agents()
        for task in self._manoeuvres.values():
            task.cancel()
        if self._stop_task is not None:
            await asyncio.gather(self._stop_task, return_exceptions=True)
        if not self._emergency:
            try:
                await self._land_everything()
            except _Abort:  # an emergency stop during the landing
                if self._stop_task is not None:
                    await asyncio.gather(self._stop_task, return_exceptions=True)
        await self._settle_commands()
        await self._close_all()

    async def _close_all(self) -> None:
        for task in self._unawaited_tasks:
            task.cancel()
        await asyncio.gather(*self._unawaited_tasks, return_exceptions=True)
        await asyncio.gather(*(driver.close() for driver in self.drivers), return_exceptions=True)
        if self.mocap is not None:
            self.mocap.close()

    async def _land_everything(self) -> None:
        """Disarm what is armed on the ground; land what flies, in waves, each wave watched until down.

        Vehicles whose link is lost cannot confirm a landing: they are sent
        the command if it can reach them, but not waited for, and reported.
        """
        self._enter(Phase.LAND)
        self._supervisor_state, events = self.supervisor.land_all(self._supervisor_state, self.clock.now_s(), self.vehicle_ids)
        self.bus.publish_events(events)
        self._emergency_check_during_landing()
        states = [driver.state for driver in self.drivers]
        grounded_armed = [index for index, state in enumerate(states) if state.flight_state is FlightState.ARMED]
        airborne = np.array([state.flight_state.airborne for state in states], dtype=bool)
        if grounded_armed:
            await self._commands(grounded_armed, Command.LAND)
        if not airborne.any():
            return
        telemetry = self.bus.arrays(self.vehicle_ids)
        silent = self._silent(telemetry)
        for index in np.flatnonzero(airborne & silent).tolist():  # their own failsafe lands them; try, but wait for nothing
            self._applied[index] = int(Command.LAND)
            self._unawaited(self._land_faulted(self.drivers[index]))
        arena_height_m = self.config.arena.max_m[2] - self.config.arena.min_m[2]
        unconfirmed: list[str] = []
        waves = self._waves(telemetry.positions_m, descending=True, among=airborne & ~silent)
        later = [int(index) for wave in waves[1:] for index in wave if self._applied[int(index)] == Command.FLY]
        if later:  # they wait their turn hovering, not on their last velocity until the driver's watchdog
            await self._commands(later, Command.HOLD)
        for number, wave in enumerate(waves):
            members = [int(index) for index in wave]
            await self._clear_landing_spots(members, [int(index) for later_wave in waves[number + 1 :] for index in later_wave])
            await self._commands(members, Command.LAND)
            deadline_s = self.clock.now_s() + arena_height_m / LANDING_SPEED_ESTIMATE_MPS + LANDING_GRACE_S
            while True:
                await self._watch_tick_in_landing()
                waiting = [index for index in members if self._awaiting_touchdown(index)]
                if not waiting:
                    break
                if self.clock.now_s() >= deadline_s:
                    unconfirmed.extend(self.vehicle_ids[index] for index in waiting)
                    break
                await self._next_tick()
        silent_now = self._silent(self.bus.arrays(self.vehicle_ids))
        lost = [driver.vehicle_id for index, driver in enumerate(self.drivers) if driver.state.flight_state.airborne and silent_now[index]]
        if unconfirmed:
            self._notes.append(f"not confirmed landed: {', '.join(unconfirmed)}")
        if lost:
            self._notes.append(f"landing not confirmed (link lost): {', '.join(lost)}")

    async def _clear_landing_spots(self, members: Sequence[int], later: Sequence[int]) -> None:
        """Before a wave lands: each member whose spot below it is taken (a vehicle on the ground, an
        obstacle, a lower member's spot) flies sideways to a clear one first (:mod:`gcs.safety.landing_spots`).

        The vehicles landed so far (earlier waves, spares never launched,
        vehicles down on their own) count as on the ground; the later waves'
        vehicles, still hovering, are kept clear of too. No move: nothing is
        sent (the wave lands as planned).
        """
        positions_m, _ = self._poses(self.bus.arrays(self.vehicle_ids))
        landing = [index for index in members if np.all(np.isfinite(positions_m[index])) and not self._faulted[index]]
        if not landing:
            return
        on_the_way = np.zeros(len(self.vehicle_ids), dtype=bool)
        on_the_way[list(members)] = True
        on_the_way[list(later)] = True
        exclusion = self.supervisor.obstacles
        try:
            plan = plan_landing_spots(
                positions_m[landing],
                [self.vehicle_ids[index] for index in landing],
                fence=self.supervisor.fence,
                clearance_m=conflict_distance_m(self._column_radius_m(), self.config.separation_m),
                grounded_m=positions_m[~on_the_way],
                hovering_m=positions_m[list(later)],
                obstacles=None if exclusion is None else exclusion.obstacles,
                obstacle_clearance_m=0.0 if exclusion is None else np.broadcast_to(exclusion.clearance_m, len(self.vehicle_ids))[landing],
                move_margin_m=LANDING_SPOT_TOLERANCE_M,
            )
        except NoClearSpot as error:
            self._notes.append(f"{error} (the wave lands where it is)")
            log.warning("%s: the wave lands where it is", error)
            return
        if plan.moved.any():
            staying = [index for index, moved in zip(landing, plan.moved.tolist(), strict=True) if not moved]
            flying_on = [index for index in staying if self._applied[index] == Command.FLY]
            if flying_on:  # they wait for the moves hovering, not on their last velocity until the driver's watchdog
                await self._commands(flying_on, Command.HOLD)
            await self._fly_to_spots(landing, plan, positions_m)

    async def _fly_to_spots(self, landing: Sequence[int], plan: LandingSpots, positions_m: np.ndarray) -> None:
        """Fly the vehicles of ``plan.moved`` sideways at their height to their spots, each tick through the
        supervisor (:func:`gcs.safety.landing_moves.filter_moves`), until all are there or the time is up.

        A mover a rule stops (stale pose, battery, link) or whose driver
        fails is landed where it is; on the time-out the ones not there land
        where they are (noted). An emergency stop ends it at the next tick.
        """
        count = len(self.vehicle_ids)
        indices = np.asarray(landing, dtype=np.int64)
        moving = np.zeros(count, dtype=bool)
        moving[indices[plan.moved]] = True
        targets_xy = np.full((count, 2), np.nan)
        targets_xy[indices] = plan.spots_xy_m
        heights_m = positions_m[:, 2].copy()
        now_s = self.clock.now_s()
        for index, spot, cause in zip(indices.tolist(), plan.spots_xy_m.tolist(), plan.reasons, strict=True):
            if not moving[index]:
                continue
            here = (float(positions_m[index, 0]), float(positions_m[index, 1]))
            to = (float(spot[0]), float(spot[1]))
            distance_m = float(np.hypot(to[0] - here[0], to[1] - here[1]))
            reason = f"landing spot not clear ({cause.value}): flying {distance_m:.2f} m to ({to[0]:.2f}, {to[1]:.2f}) m first"
            self.bus.publish_event(LandingSpotMoved(now_s, self.vehicle_ids[index], reason, here, to, cause))
        speed_mps = self.supervisor.return_speed_mps
        farthest_m = float(np.max(np.linalg.norm(targets_xy[moving] - positions_m[moving, :2], axis=-1)))
        deadline_s = now_s + farthest_m / speed_mps + LANDING_MOVE_GRACE_S
        while True:
            self._emergency_check_during_landing()
            tick_start = time.perf_counter()
            now_s = self.clock.now_s()
            self._timer.record_lag(self._schedule.lag_s(now_s))
            telemetry = self.bus.arrays(self.vehicle_ids)
            positions_m, pose_age_s = self._poses(telemetry)
            moving &= ~self._faulted
            offset_m = np.where(moving[:, None], targets_xy - positions_m[:, :2], 0.0)
            distance_m = np.linalg.norm(offset_m, axis=-1)
            there = moving & (distance_m <= LANDING_SPOT_TOLERANCE_M)
            if not (moving & ~there).any():
                break
            if now_s >= deadline_s:
                late = [self.vehicle_ids[index] for index in np.flatnonzero(moving & ~there).tolist()]
                self._notes.append(f"landing spot not reached in time, landed where they were: {', '.join(late)}")
                break
            desired_mps = self._spot_velocities(offset_m, distance_m, heights_m - positions_m[:, 2], moving, speed_mps)
            snapshot = self._snapshot(now_s, telemetry, positions_m, pose_age_s)
            decision = filter_moves(self.supervisor, snapshot, desired_mps, self._supervisor_state, moving)
            self._supervisor_state = decision.state
            self.bus.publish_events(decision.events)
            self._act_on_commands(decision, snapshot.airborne)  # an emergency stop; the waves decide the landing
            self._stop_moving(moving & (decision.commands != Command.FLY), decision.commands, snapshot.airborne)
            moving &= decision.commands == Command.FLY
            self._emergency_check_during_landing()
            await self._send_setpoints(np.where(moving, Command.FLY, Command.LAND).astype(np.int8), decision.setpoints_mps)
            self._write_tick(
                now_s,
                self._phase_ticks,
                positions_m,
                telemetry.velocities_mps,
                desired_mps,
                decision,
                None,
                time.perf_counter() - tick_start,
            )
            self._phase_ticks += 1
            await self._next_tick()

    @staticmethod
    def _spot_velocities(
        offset_m: np.ndarray, distance_m: np.ndarray, height_error_m: np.ndarray, moving: np.ndarray, speed_mps: float
    ) -> np.ndarray:
        """Toward each spot at ``LANDING_MOVE_GAIN_PER_S`` per metre to go, at most ``speed_mps``; the height held."""
        speed = np.minimum(LANDING_MOVE_GAIN_PER_S * distance_m, speed_mps)
        with np.errstate(divide="ignore", invalid="ignore"):
            horizontal = np.where(distance_m[:, None] > 0.0, offset_m / distance_m[:, None], 0.0) * speed[:, None]
        vertical = np.clip(LANDING_MOVE_GAIN_PER_S * height_error_m, -speed_mps, speed_mps)
        desired = np.concatenate([horizontal, vertical[:, None]], axis=1)
        return np.where(moving[:, None] & np.isfinite(desired), desired, 0.0)

    def _stop_moving(self, stopped: np.ndarray, commands: np.ndarray, airborne: np.ndarray) -> None:
        """Movers a rule stopped: held (a stale pose, a degraded link) or landed (a battery alarm) where they are."""
        for index in np.flatnonzero(stopped).tolist():
            command = Command(int(commands[index]))
            self._notes.append(f"{self.vehicle_ids[index]}: move to its landing spot stopped ({command.name.lower()}), landed where it was")
            sendable = airborne[index] and not self._faulted[index] and index not in self._commands_in_flight
            if command in (Command.HOLD, Command.LAND) and sendable:
                self._start_command(index, command)

    def _awaiting_touchdown(self, index: int) -> bool:
        state = self.drivers[index].state
        quiet = state.link_state is not LinkState.CONNECTED or state.age_s(self.clock.now_s()) > self.config.safety.pose_loss_land_s
        return state.flight_state.airborne and not quiet

    def _silent(self, telemetry) -> np.ndarray:
        """Vehicles nothing can be heard from: link lost, or no telemetry pose for ``pose_loss_land_s``."""
        return ~telemetry.link_ok | (telemetry.age_s > self.config.safety.pose_loss_land_s)

    def _unawaited(self, coroutine) -> None:
        """A command to a silent vehicle: sent, never waited for; cancelled when the drivers close."""
        task = asyncio.get_running_loop().create_task(coroutine)
        self._unawaited_tasks.add(task)
        task.add_done_callback(self._unawaited_tasks.discard)

    def _emergency_check_during_landing(self) -> None:
        if self._emergency:
            raise _Abort("emergency stop")

    async def _watch_tick_in_landing(self) -> None:
        """A watched tick in the landing phase: an operator abort no longer applies (we are landing)."""
        self._emergency_check_during_landing()
        reason, self._abort_reason = self._abort_reason, None
        try:
            await self._watch_tick()
        finally:
            self._abort_reason = reason
        self._emergency_check_during_landing()

    async def _commands(self, indices: Sequence[int], command: Command) -> None:
        """Send ``command`` (hold or land) to some vehicles at once; bounded, failures reported."""

        async def one(index: int) -> None:
            driver = self.drivers[index]
            call = driver.hold if command is Command.HOLD else driver.land
            try:
                await wait_for(self.clock, call(), COMMAND_TIMEOUT_S)
            except Exception as error:  # noqa: BLE001 - reported; the landing goes on with the others
                self._fault_event(driver.vehicle_id, call.__name__, error)

        for index in indices:
            self._applied[index] = int(command)
        await asyncio.gather(*(one(index) for index in indices))

    def _summary(self, outcome: Outcome) -> RunSummary:
        state = self._supervisor_state
        found_steps = self._search.found_steps() if self._search else []
        world = self.world
        steps = found_steps[-1] if outcome is Outcome.SUCCESS and found_steps else self._step
        return RunSummary(
            mission=self.config.name,
            algorithm=self.config.algorithm.name.value,
            vehicles=len(self.vehicle_ids),
            outcome=outcome,
            steps=int(steps),
            mission_time_s=float(self.clock.now_s()),
            goals_total=len(self.goals_m),
            steps_to_goal=found_steps,
            crashes=None if world is None else int(world.collision_count),
            min_separation_m=float(state.min_separation_m),
            interventions_by_rule=dict(state.intervention_counts),
            events_by_kind=dict(self.bus.event_counts),
            tick=self._timer.stats(),
            log_path=str(self._log_path) if self._log_path else None,
            notes=list(self._notes),
            mocap=self.mocap.stats_record() if self.mocap is not None else None,
            link_counters=self._link_counters(),
            preflight=self.preflight_report.to_record() if self.preflight_report is not None else None,
            hand_overs=[hand_over.to_record() for hand_over in self._spares.hand_overs],
        )

    def _link_counters(self) -> dict[str, dict[str, int]]:
        """Each vehicle's link error counts at the end (only the vehicles with any)."""
        return {
            driver.vehicle_id: {counter.value: int(count) for counter, count in driver.state.link_counters.items()}
            for driver in self.drivers
            if any(driver.state.link_counters.values())
        }
