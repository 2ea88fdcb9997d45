"""The simulator as just another driver: one vehicle of the shared SimWorld.

Every ``SimDriver`` of a mission flies one vehicle of the world found in
``context.resources["sim_world"]``, which the kind creates for itself once
per mission (:meth:`SimDriver.shared_resources`, called by
:func:`drivers.registry.create_fleet`) on the mission's clock: a
:class:`~sim.kernel.clock.SimClock` steps it, on the wall clock (beside real
vehicles) it steps itself. Telemetry and the setpoint watchdog run
from the world's own telemetry ticks (one shared frame per tick for all
drivers), so a thousand simulated vehicles need no task or timer each.
Waiting (takeoff) goes through ``context.clock``.

Commands map onto the world's modes; a command the vehicle's mode does not
allow raises :class:`~drivers.errors.NotReady`. ``set_velocity`` emits a
:class:`~drivers.events.CommandEvent` when velocity tracking starts, not on
every setpoint; every other command emits one each time.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.base import Driver, DriverContext, FleetSetup, VehicleSpec
from drivers.errors import CommandRejected, DriverError, NotReady
from drivers.events import FailsafeTriggered
from drivers.options import number, parse_options, vector3
from drivers.resources import Resource
from drivers.state import FlightState, LinkState, VehicleState
from sim.errors import SimCommandError, SimError
from sim.kernel.validation import finite_vector3, positive
from sim.modes import VehicleMode
from sim.placement import random_floor_positions
from sim.telemetry import TelemetryFrame, TelemetrySubscription, VehicleSnapshot
from sim.vehicle_model import MultirotorParams
from sim.world import FailsafeRecord, SimWorld

log = logging.getLogger(__name__)

WORLD_RESOURCE = Resource.SIM_WORLD
"""The key of the shared :class:`SimWorld` in ``DriverContext.resources``."""

FLIGHT_STATES: dict[VehicleMode, FlightState] = {
    VehicleMode.IDLE: FlightState.LANDED,
    VehicleMode.ARMED: FlightState.ARMED,
    VehicleMode.TAKING_OFF: FlightState.TAKING_OFF,
    VehicleMode.VELOCITY: FlightState.FLYING,
    VehicleMode.HOLD: FlightState.HOLDING,
    VehicleMode.LANDING: FlightState.LANDING,
    VehicleMode.FALLING: FlightState.STOPPED,
    VehicleMode.STOPPED: FlightState.STOPPED,
}

_MODES = tuple(VehicleMode)
_MODE_NAMES = {mode: mode.name.lower() for mode in VehicleMode}
_TAKEOFF_MODES = (VehicleMode.TAKING_OFF, VehicleMode.HOLD)
_WORLD_SETTINGS = frozenset({"physics_rate_hz", "telemetry_rate_hz", "pose_noise_m", "battery_capacity_s"})
_PARAM_SETTINGS = frozenset({"max_speed_mps", "max_accel_mps2"})
SIM_FIRMWARE = "flysafe-sim"
"""What a simulated vehicle reports as its firmware."""


class SimDriverConfigError(DriverError, ValueError):
    """The driver's set-up is wrong: no shared world, or a bad initial position."""


@dataclass(frozen=True)
class SimOptions:
    """The options of a ``driver: sim`` vehicle (the mission sets ``initial_position_m``)."""

    initial_position_m: tuple[float, float, float] | None = None
    battery_fraction: float | None = None  # the battery's charge at the start (0..1); default full


def flight_state(mode: VehicleMode) -> FlightState:
    """The flight state of a simulated vehicle in ``mode`` (a pure table: :data:`FLIGHT_STATES`)."""
    return FLIGHT_STATES[mode]


def build_world(setup: FleetSetup) -> SimWorld:
    """The mission's shared world: its arena, the ``sim`` settings, on the mission's clock.

    On a :class:`~sim.kernel.clock.SimClock` the clock steps it; on any other (the
    wall clock, beside real vehicles) it steps itself once a driver connects.
    """
    settings = dict(setup.settings.get("sim", {}))
    defaults = MultirotorParams()
    params = dataclasses.replace(
        defaults,
        max_speed_mps=float(settings.pop("max_speed_mps", defaults.max_speed_mps)),
        max_accel_mps2=float(settings.pop("max_accel_mps2", defaults.max_accel_mps2)),
    )
    unknown = sorted(set(settings) - _WORLD_SETTINGS)
    if unknown:
        raise SimDriverConfigError(
            "sim", f"unknown sim settings: {', '.join(unknown)}; known: {', '.join(sorted(_WORLD_SETTINGS | _PARAM_SETTINGS))}"
        )
    return SimWorld(setup.clock, np.array(setup.arena_min_m), np.array(setup.arena_max_m), params=params, rng=setup.rng, **settings)


class SimDriver(Driver):
    """A simulated multirotor. Options: ``initial_position_m`` (3 numbers, world ENU), ``battery_fraction`` (the charge at the start, 0..1).

    A vehicle already in the world under the same id is taken over as it is
    (a new driver after ``close``), and then no initial position is needed.
    """

    kind = "sim"
    simulated_time = True
    takeoff_tolerance_m: float = 0.1

    @classmethod
    def check_spec(cls, spec: VehicleSpec) -> None:
        """``initial_position_m`` (3 numbers) and ``battery_fraction`` (0..1) are the options; any other key is refused."""
        checkers = {"initial_position_m": vector3, "battery_fraction": lambda value: number(value, 0.0, 1.0)}
        parse_options(spec.vehicle_id, spec.options, SimOptions, checkers, SimDriverConfigError)

    @classmethod
    def shared_resources(cls, specs: Sequence[VehicleSpec], setup: FleetSetup) -> dict[str, Any]:
        """The shared :class:`SimWorld` (key :data:`WORLD_RESOURCE`), and every vehicle's start
        (``initial_position_m``): the one its spec or the mission names, else a spot on the floor
        drawn from ``setup.placement_rng`` outside ``setup.floor_keep_out``."""
        for spec in specs:
            named = setup.start_positions_m.get(spec.vehicle_id)
            if named is not None and spec.options.get("initial_position_m") is None:
                setup.specs[spec.vehicle_id] = dataclasses.replace(spec, options={**spec.options, "initial_position_m": tuple(named)})
        specs = [setup.specs.get(spec.vehicle_id, spec) for spec in specs]
        unplaced = [spec for spec in specs if spec.options.get("initial_position_m") is None]
        placed = random_floor_positions(
            len(unplaced),
            np.array(setup.arena_min_m),
            np.array(setup.arena_max_m),
            setup.floor_spacing_m,
            setup.floor_margin_m,
            setup.placement_rng,
            setup.floor_keep_out,
        )
        for spec, position_m in zip(unplaced, placed, strict=True):
            options = {**spec.options, "initial_position_m": tuple(float(value) for value in position_m)}
            setup.specs[spec.vehicle_id] = dataclasses.replace(spec, options=options)
        return {WORLD_RESOURCE: build_world(setup)} if specs else {}

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        super().__init__(spec, context)
        self._world: SimWorld | None = None
        self._index: int | None = None
        self._subscription: TelemetrySubscription | None = None
        self._frame_mode = VehicleMode.IDLE

    # ------------------------------------------------------------------ link

    @property
    def world(self) -> SimWorld:
        if self._world is None:
            raise NotReady(self.vehicle_id, "not connected")
        return self._world

    async def _open(self, timeout_s: float) -> None:
        """Place the vehicle in the world (or take it over) and start its telemetry."""
        world = self.context.resources.get(WORLD_RESOURCE)
        if not isinstance(world, SimWorld):
            raise SimDriverConfigError(
                self.vehicle_id, f"context.resources[{WORLD_RESOURCE!r}] must hold the shared SimWorld, found {type(world).__name__}"
            )
        index = self._place(world)
        self._world, self._index = world, index
        world.ensure_running()
        self._subscription = world.add_telemetry_listener(self._on_frame)
        world.on_failsafe(self._on_world_failsafe)

    def _place(self, world: SimWorld) -> int:
        if self.vehicle_id in world.vehicle_ids:
            return world.index_of(self.vehicle_id)
        position = self.spec.options.get("initial_position_m")
        if position is None:
            raise SimDriverConfigError(self.vehicle_id, "options.initial_position_m is required (3 numbers, world ENU metres)")
        try:
            index = world.add_vehicle(self.vehicle_id, position, self.spec.radius_m)
        except SimError as error:
            raise SimDriverConfigError(self.vehicle_id, f"cannot place the vehicle: {error}") from error
        charge = self.spec.options.get("battery_fraction")
        if charge is not None:
            world.set_battery_fraction(index, float(charge))
        return index

    async def _before_close(self) -> None:
        """A vehicle tracking a velocity holds (and says so)."""
        world, index = self._world, self._index
        if world is not None and index is not None and world.mode(index) is VehicleMode.VELOCITY:
            world.hold(index)
            self._emit(FailsafeTriggered(world.time_s, self.vehicle_id, "driver closed while tracking a velocity", action="hold"))

    async def _release(self) -> None:
        """Stop telemetry and release the vehicle (it stays in the world)."""
        if self._subscription is not None:
            self._subscription.cancel()
            self._subscription = None
        if self._world is not None:
            self._world.remove_failsafe_listener(self._on_world_failsafe)
        self._world = self._index = None

    def _connected_to(self, command: str) -> tuple[SimWorld, int]:
        self._usable(command)
        if self._world is None or self._index is None:
            raise NotReady(self.vehicle_id, f"{command}: not connected")
        return self._world, self._index

    # -------------------------------------------------------------- commands

    async def arm(self) -> None:
        world, index = self._connected_to("arm")
        mode = world.mode(index)
        if mode.armed:
            return
        if mode is not VehicleMode.IDLE:
            self._refuse("arm", "the vehicle is stopped (emergency stop or crash)", flight_state(mode))
        try:
            world.arm(index)
        except SimCommandError as error:
            self._command_event("arm", "rejected", str(error))
            raise CommandRejected(self.vehicle_id, "arm", mode.name.lower(), str(error)) from error
        self._command_event("arm", "ok", "armed")
        self._publish_snapshot(world.snapshot(index))

    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """Climb to ``height_m`` above the floor; returns within ``takeoff_tolerance_m`` of it."""
        positive(height_m, "height_m")
        positive(duration_s, "duration_s")
        world, index = self._connected_to("takeoff")
        mode = world.mode(index)
        if mode is not VehicleMode.ARMED:
            self._refuse("takeoff", "already in the air" if mode.airborne else "arm the vehicle on the floor first", flight_state(mode))
        try:
            world.takeoff(index, height_m, duration_s)
        except SimError as error:
            self._command_event("takeoff", "rejected", str(error))
            raise CommandRejected(self.vehicle_id, "takeoff", "invalid", str(error)) from error
        self._command_event("takeoff", "accepted", f"to {height_m:g} m in {duration_s:g} s")
        self._publish_snapshot(world.snapshot(index))
        target_z_m = world.floor_z_m + height_m
        timeout_s = max(2.0 * duration_s, duration_s + 5.0)
        try:
            await self._wait_until(
                lambda: abs(world.position_m(index)[2] - target_z_m) <= self.takeoff_tolerance_m,
                lambda: world.mode(index) not in _TAKEOFF_MODES,
                timeout_s,
                "takeoff",
            )
        except DriverError as error:
            self._command_event("takeoff", type(error).__name__, error.reason)
            raise
        if world.mode(index) is VehicleMode.TAKING_OFF:
            position_m = world.position_m(index)
            world.hold(index, (position_m[0], position_m[1], target_z_m))
        self._command_event("takeoff", "reached", f"at {world.position_m(index)[2]:.2f} m")
        self._publish_snapshot(world.snapshot(index))

    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        velocity = finite_vector3(v_world_mps, "v_world_mps")
        world, index = self._connected_to("set_velocity")
        mode = world.mode(index)
        if mode not in (VehicleMode.HOLD, VehicleMode.VELOCITY):
            self._refuse("set_velocity", "only in the air after takeoff", flight_state(mode))
        world.set_velocity(index, velocity)
        self._last_set_velocity_s = world.time_s
        if mode is VehicleMode.HOLD:
            self._command_event("set_velocity", "ok", "velocity tracking started")

    @classmethod
    async def set_velocities(cls, drivers: Sequence[Driver], v_world_mps: np.ndarray) -> list[BaseException | None]:
        """One world call for every driver that can take its setpoint now.

        Drivers of another world, closed or not connected ones, non-finite
        setpoints, vehicles not in the air and subclasses with their own
        ``set_velocity`` go through ``set_velocity`` one by one, so they
        behave exactly as it does.
        """
        velocities = np.asarray(v_world_mps, dtype=float).reshape(len(drivers), 3)
        sims = [driver if isinstance(driver, SimDriver) else None for driver in drivers]
        world = sims[0]._world if sims and sims[0] is not None else None
        batched = [
            sim is not None
            and type(sim).set_velocity is SimDriver.set_velocity
            and sim._world is world
            and sim._index is not None
            and not sim._closed
            for sim in sims
        ]
        ready = np.array(batched, dtype=np.bool_)
        errors: list[BaseException | None] = [None] * len(drivers)
        if world is not None and ready.any():
            indices = np.array(
                [sim._index if ok and sim is not None and sim._index is not None else 0 for sim, ok in zip(sims, batched, strict=True)],
                dtype=np.intp,
            )
            modes = world.modes[indices]
            ready &= np.all(np.isfinite(velocities), axis=1) & ((modes == VehicleMode.VELOCITY) | (modes == VehicleMode.HOLD))
            world.set_velocities(indices[ready], velocities[ready])
            now_s = world.time_s
            for position in np.flatnonzero(ready).tolist():
                sim = sims[position]
                assert sim is not None  # ready only for SimDrivers
                sim._last_set_velocity_s = now_s
                if modes[position] == VehicleMode.HOLD:
                    sim._command_event("set_velocity", "ok", "velocity tracking started")
        for position in np.flatnonzero(~ready).tolist():
            try:
                await drivers[position].set_velocity(velocities[position])
            except Exception as error:  # noqa: BLE001 - returned to the caller, per the contract
                errors[position] = error
        return errors

    async def hold(self) -> None:
        world, index = self._connected_to("hold")
        mode = world.mode(index)
        if not mode.controlled:
            self._refuse("hold", "only in the air with the motors on", flight_state(mode))
        world.hold(index)
        self._command_event("hold", "ok", "holding position")
        self._publish_snapshot(world.snapshot(index))

    async def land(self) -> None:
        world, index = self._connected_to("land")
        mode = world.mode(index)
        if mode in (VehicleMode.FALLING, VehicleMode.STOPPED):
            self._refuse("land", "the motors are off", flight_state(mode))
        world.land(index)
        self._command_event("land", "ok", "landing" if mode.airborne else "disarmed on the floor")
        self._publish_snapshot(world.snapshot(index))

    async def emergency_stop(self) -> None:
        world, index = self._connected_to("emergency_stop")
        world.emergency_stop(index)
        self._command_event("emergency_stop", "ok", "motors off")
        self._publish_snapshot(world.snapshot(index))

    # ------------------------------------------------------------ telemetry

    def _on_frame(self, frame: TelemetryFrame) -> None:
        world, index = self._world, self._index
        if world is None or index is None:
            return
        self._frame_mode = _MODES[frame.modes[index]]
        if self._watch_setpoints(frame.time_s):
            return
        self._publish_state(self._state_of(frame.vehicle(index)))

    def _tracking(self) -> bool:
        world, index = self._world, self._index
        return (
            self._frame_mode is VehicleMode.VELOCITY
            and world is not None
            and index is not None
            and world.mode(index) is VehicleMode.VELOCITY
        )

    def _hold_here(self) -> None:
        if self._world is not None and self._index is not None:
            self._world.hold(self._index)

    def _on_world_failsafe(self, record: FailsafeRecord) -> None:
        if record.vehicle_id == self.vehicle_id:
            log.warning("%s: vehicle failsafe: %s (%s)", self.vehicle_id, record.reason, record.action)
            self._emit(FailsafeTriggered(record.time_s, self.vehicle_id, record.reason, action=record.action))

    def _publish_snapshot(self, snapshot: VehicleSnapshot) -> None:
        self._publish_state(self._state_of(snapshot))

    def _compose_state(self) -> VehicleState:
        if self._world is None or self._index is None:
            return self._state.updated(link_state=self._link_state, link_quality=1.0 if self._link_state is LinkState.CONNECTED else 0.0)
        return self._state_of(self._world.snapshot(self._index))

    def _state_of(self, snapshot: VehicleSnapshot) -> VehicleState:
        link_state = self._link_state
        return VehicleState(
            vehicle_id=self.vehicle_id,
            time_s=snapshot.time_s,
            position_m=snapshot.position_m,
            velocity_mps=snapshot.velocity_mps,
            battery_v=snapshot.battery_voltage_v,
            battery_fraction=snapshot.battery_fraction,
            flight_state=flight_state(snapshot.mode),
            link_state=link_state,
            armed=snapshot.armed,
            mode=_MODE_NAMES[snapshot.mode],
            link_quality=1.0 if link_state is LinkState.CONNECTED else 0.0,
            packet_loss=0.0,
            firmware=SIM_FIRMWARE,
        )

    # -------------------------------------------------------------- helpers

    def _event_time_s(self) -> float:
        return self._world.time_s if self._world is not None else self.context.clock.now_s()

    def _interrupted_state(self) -> str:
        if self._world is None or self._index is None:
            return super()._interrupted_state()
        return self._world.mode(self._index).name.lower()
