"""The simulator as just another driver: one vehicle of the shared SimWorld.

Every ``SimDriver`` of a mission flies one vehicle of the world found in
``context.resources["sim_world"]``. Telemetry and the setpoint watchdog run
from the world's own telemetry ticks (one shared frame per tick for all
drivers), so a thousand simulated vehicles need no task or timer each.
Waiting (takeoff) goes through ``context.clock``.

Commands map onto the world's modes; a command the vehicle's mode does not
allow raises :class:`~drivers.errors.NotReady`. ``set_velocity`` emits a
:class:`~drivers.events.CommandEvent` when velocity tracking starts, not on
every setpoint; every other command emits one each time.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from drivers.base import Driver, DriverContext, VehicleSpec
from drivers.errors import CommandRejected, CommandTimeout, DriverError, NotReady
from drivers.events import FailsafeTriggered
from drivers.options import parse_options, vector3
from drivers.state import FlightState, LinkState, VehicleState
from sim.errors import SimCommandError, SimError
from sim.modes import VehicleMode
from sim.telemetry import TelemetryFrame, TelemetrySubscription, VehicleSnapshot
from sim.validation import finite_vector3, positive
from sim.world import FailsafeRecord, SimWorld

log = logging.getLogger(__name__)

WORLD_RESOURCE = "sim_world"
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
SIM_FIRMWARE = "flysafe-sim"
"""What a simulated vehicle reports as its firmware."""


class SimDriverConfigError(DriverError, ValueError):
    """The driver's set-up is wrong: no shared world, or a bad initial position."""


@dataclass(frozen=True)
class SimOptions:
    """The options of a ``driver: sim`` vehicle (the mission sets ``initial_position_m``)."""

    initial_position_m: tuple[float, float, float] | None = None


class SimDriver(Driver):
    """A simulated multirotor. Options: ``initial_position_m`` (3 numbers, world ENU).

    A vehicle already in the world under the same id is taken over as it is
    (a new driver after ``close``), and then no initial position is needed.
    """

    kind = "sim"
    takeoff_tolerance_m: float = 0.1

    @classmethod
    def check_spec(cls, spec: VehicleSpec) -> None:
        """Only ``initial_position_m`` (3 numbers) is an option; any other key is refused."""
        parse_options(spec.vehicle_id, spec.options, SimOptions, {"initial_position_m": vector3}, SimDriverConfigError)

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        super().__init__(spec, context)
        self._world: SimWorld | None = None
        self._index: int | None = None
        self._subscription: TelemetrySubscription | None = None
        self._closed = False
        self._last_setpoint_s = -math.inf

    # ------------------------------------------------------------------ link

    @property
    def world(self) -> SimWorld:
        if self._world is None:
            raise NotReady(self.vehicle_id, "not connected")
        return self._world

    async def connect(self, timeout_s: float = 10.0) -> None:
        """Place the vehicle in the world (or take it over) and start its telemetry."""
        if self._closed:
            raise NotReady(self.vehicle_id, "connect after close: create a new driver")
        if self._index is not None:
            return
        world = self.context.resources.get(WORLD_RESOURCE)
        if not isinstance(world, SimWorld):
            raise SimDriverConfigError(self.vehicle_id, f"context.resources[{WORLD_RESOURCE!r}] must hold the shared SimWorld, found {type(world).__name__}")
        self._set_link(LinkState.CONNECTING)
        try:
            index = self._place(world)
        except BaseException:
            self._set_link(LinkState.DISCONNECTED)
            raise
        self._world, self._index = world, index
        world.ensure_running()
        self._subscription = world.add_telemetry_listener(self._on_frame)
        world.on_failsafe(self._on_world_failsafe)
        self._publish_snapshot(world.snapshot(index))

    def _place(self, world: SimWorld) -> int:
        if self.vehicle_id in world.vehicle_ids:
            return world.index_of(self.vehicle_id)
        position = self.spec.options.get("initial_position_m")
        if position is None:
            raise SimDriverConfigError(self.vehicle_id, "options.initial_position_m is required (3 numbers, world ENU metres)")
        try:
            return world.add_vehicle(self.vehicle_id, position, self.spec.radius_m)
        except SimError as error:
            raise SimDriverConfigError(self.vehicle_id, f"cannot place the vehicle: {error}") from error

    async def close(self) -> None:
        """Stop telemetry and release the vehicle; one tracking a velocity holds."""
        if self._closed:
            return
        self._closed = True
        world, index = self._world, self._index
        if world is None or index is None:
            return
        if self._subscription is not None:
            self._subscription.cancel()
            self._subscription = None
        world.remove_failsafe_listener(self._on_world_failsafe)
        if world.mode(index) is VehicleMode.VELOCITY:
            world.hold(index)
            self._emit(FailsafeTriggered(world.time_s, self.vehicle_id, "driver closed while tracking a velocity", action="hold"))
        self._publish_snapshot(world.snapshot(index), LinkState.DISCONNECTED)
        self._world = self._index = None

    def _connected(self, command: str) -> tuple[SimWorld, int]:
        if self._closed:
            raise NotReady(self.vehicle_id, f"{command}: the driver is closed")
        if self._world is None or self._index is None:
            raise NotReady(self.vehicle_id, f"{command}: not connected")
        return self._world, self._index

    # -------------------------------------------------------------- commands

    async def arm(self) -> None:
        world, index = self._connected("arm")
        mode = world.mode(index)
        if mode.armed:
            return
        if mode is not VehicleMode.IDLE:
            self._refuse("arm", "the vehicle is stopped (emergency stop or crash)", FLIGHT_STATES[mode])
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
        world, index = self._connected("takeoff")
        mode = world.mode(index)
        if mode is not VehicleMode.ARMED:
            self._refuse("takeoff", "already in the air" if mode.airborne else "arm the vehicle on the floor first", FLIGHT_STATES[mode])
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
        world, index = self._connected("set_velocity")
        mode = world.mode(index)
        if mode not in (VehicleMode.HOLD, VehicleMode.VELOCITY):
            self._refuse("set_velocity", "only in the air after takeoff", FLIGHT_STATES[mode])
        world.set_velocity(index, velocity)
        self._last_setpoint_s = world.time_s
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
        world = getattr(drivers[0], "_world", None) if drivers else None
        ready = np.array(
            [
                type(driver).set_velocity is SimDriver.set_velocity
                and driver._world is world
                and driver._index is not None
                and not driver._closed
                for driver in drivers
            ],
            dtype=bool,
        )
        errors: list[BaseException | None] = [None] * len(drivers)
        if world is not None and ready.any():
            indices = np.fromiter((driver._index if ok else 0 for driver, ok in zip(drivers, ready)), dtype=np.intp, count=len(drivers))
            modes = world.modes[indices]
            ready &= np.all(np.isfinite(velocities), axis=1) & ((modes == VehicleMode.VELOCITY) | (modes == VehicleMode.HOLD))
            world.set_velocities(indices[ready], velocities[ready])
            now_s = world.time_s
            for position in np.flatnonzero(ready):
                driver = drivers[position]
                driver._last_setpoint_s = now_s
                if modes[position] == VehicleMode.HOLD:
                    driver._command_event("set_velocity", "ok", "velocity tracking started")
        for position in np.flatnonzero(~ready):
            try:
                await drivers[position].set_velocity(velocities[position])
            except Exception as error:  # noqa: BLE001 - returned to the caller, per the contract
                errors[position] = error
        return errors

    async def hold(self) -> None:
        world, index = self._connected("hold")
        mode = world.mode(index)
        if not mode.controlled:
            self._refuse("hold", "only in the air with the motors on", FLIGHT_STATES[mode])
        world.hold(index)
        self._command_event("hold", "ok", "holding position")
        self._publish_snapshot(world.snapshot(index))

    async def land(self) -> None:
        world, index = self._connected("land")
        mode = world.mode(index)
        if mode in (VehicleMode.FALLING, VehicleMode.STOPPED):
            self._refuse("land", "the motors are off", FLIGHT_STATES[mode])
        world.land(index)
        self._command_event("land", "ok", "landing" if mode.airborne else "disarmed on the floor")
        self._publish_snapshot(world.snapshot(index))

    async def emergency_stop(self) -> None:
        world, index = self._connected("emergency_stop")
        world.emergency_stop(index)
        self._command_event("emergency_stop", "ok", "motors off")
        self._publish_snapshot(world.snapshot(index))

    # ------------------------------------------------------------ telemetry

    def _on_frame(self, frame: TelemetryFrame) -> None:
        world, index = self._world, self._index
        if world is None or index is None:
            return
        mode = _MODES[frame.modes[index]]
        if mode is VehicleMode.VELOCITY and frame.time_s - self._last_setpoint_s > self.setpoint_timeout_s:
            self._setpoint_timeout(world, index, frame.time_s)
            self._publish_snapshot(world.snapshot(index))
            return
        self._publish_snapshot(frame.vehicle(index))

    def _setpoint_timeout(self, world: SimWorld, index: int, time_s: float) -> None:
        """The watchdog: no setpoint for ``setpoint_timeout_s``; hold and say so."""
        silence_s = time_s - self._last_setpoint_s
        if world.mode(index) is not VehicleMode.VELOCITY:
            return
        world.hold(index)
        reason = f"no velocity setpoint for {silence_s:.2f} s (limit {self.setpoint_timeout_s:g} s)"
        log.warning("%s: %s; holding", self.vehicle_id, reason)
        self._emit(FailsafeTriggered(time_s, self.vehicle_id, reason, action="hold"))

    def _on_world_failsafe(self, record: FailsafeRecord) -> None:
        if record.vehicle_id == self.vehicle_id:
            log.warning("%s: vehicle failsafe: %s (%s)", self.vehicle_id, record.reason, record.action)
            self._emit(FailsafeTriggered(record.time_s, self.vehicle_id, record.reason, action=record.action))

    def _publish_snapshot(self, snapshot: VehicleSnapshot, link_state: LinkState = LinkState.CONNECTED) -> None:
        self._publish_state(
            VehicleState(
                vehicle_id=self.vehicle_id,
                time_s=snapshot.time_s,
                position_m=snapshot.position_m,
                velocity_mps=snapshot.velocity_mps,
                battery_v=snapshot.battery_voltage_v,
                battery_fraction=snapshot.battery_fraction,
                flight_state=FLIGHT_STATES[snapshot.mode],
                link_state=link_state,
                armed=snapshot.armed,
                mode=_MODE_NAMES[snapshot.mode],
                link_quality=1.0 if link_state is LinkState.CONNECTED else 0.0,
                packet_loss=0.0,
                firmware=SIM_FIRMWARE,
            )
        )

    # -------------------------------------------------------------- helpers

    def _event_time_s(self) -> float:
        return self._world.time_s if self._world is not None else self.context.clock.now_s()

    async def _wait_until(self, reached: Callable[[], bool], aborted: Callable[[], bool], timeout_s: float, command: str) -> None:
        """Poll ``reached`` on the clock at the stream rate; typed errors on abort or timeout."""
        clock = self.context.clock
        deadline_s = clock.now_s() + timeout_s
        poll_s = 1.0 / self.stream_rate_hz
        while True:
            if self._closed:
                raise NotReady(self.vehicle_id, f"{command}: the driver was closed")
            if reached():
                return
            world, index = self._connected(command)
            if aborted():
                mode = world.mode(index)
                raise CommandRejected(self.vehicle_id, command, mode.name.lower(), "interrupted")
            remaining_s = deadline_s - clock.now_s()
            if remaining_s <= 0:
                raise CommandTimeout(self.vehicle_id, command, timeout_s)
            await clock.sleep(min(poll_s, remaining_s))
