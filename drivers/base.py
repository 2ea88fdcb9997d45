"""The Driver contract every vehicle integration implements.

A driver owns one vehicle. All methods are coroutines that run on the GCS's
asyncio loop; threads a protocol library owns hand data to the loop with
``loop.call_soon_threadsafe``. Units are in the names; vectors are world
frame ENU (x east, y north, z up), metres and metres per second.

Telemetry is pushed, never polled: whenever a driver learns something new of
its vehicle it publishes a fresh :class:`VehicleState` through
``DriverContext.on_state``, and every link change, vehicle message or
failsafe through ``DriverContext.on_event``. The GCS's bus fans both out to
the mission loop, the flight log and the UI.

Setpoint keepalive: ``set_velocity`` sets the target the driver keeps
streaming to the vehicle at its own rate (``stream_rate_hz``), whatever rate
the mission loop calls it at; protocols whose firmware levels out or fails
safe without a steady stream (Crazyflie: 0.5 s, PX4 offboard: 0.5 s) are fed
by the driver. If the GCS stops calling ``set_velocity`` for longer than
``setpoint_timeout_s`` the driver holds the vehicle by itself and says so with
a :class:`~drivers.events.FailsafeTriggered` event.

Errors are typed (:mod:`drivers.errors`) and raised, never swallowed.
"""

from __future__ import annotations

import abc
import asyncio
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping, NoReturn, Sequence

import numpy as np

from drivers.errors import NotReady
from drivers.events import CommandEvent, Event, LinkChanged
from drivers.preflight import CheckName, CheckResult
from drivers.state import FlightState, LinkState, Pose, VehicleState
from sim.clock import Clock

StateSink = Callable[[VehicleState], None]
EventSink = Callable[[Event], None]


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle of a mission: its name, driver kind, address and options."""

    vehicle_id: str
    kind: str
    address: str = ""
    options: Mapping[str, Any] = field(default_factory=dict)
    radius_m: float = 0.05


@dataclass
class DriverContext:
    """What the GCS hands every driver: a clock, the sinks, shared resources.

    ``resources`` carries objects several drivers share, such as the
    in-process simulated world (key ``"sim_world"``).
    """

    clock: Clock
    on_state: StateSink = lambda state: None
    on_event: EventSink = lambda event: None
    resources: dict[str, Any] = field(default_factory=dict)


class Driver(abc.ABC):
    """One vehicle behind one protocol. See the module docstring for the rules."""

    kind: ClassVar[str]
    stream_rate_hz: float = 20.0
    setpoint_timeout_s: float = 1.0

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        self.spec = spec
        self.context = context
        self._state = VehicleState(vehicle_id=spec.vehicle_id, time_s=context.clock.now_s())

    @property
    def vehicle_id(self) -> str:
        return self.spec.vehicle_id

    @property
    def state(self) -> VehicleState:
        """The latest telemetry (also pushed through ``context.on_state``)."""
        return self._state

    def _publish_state(self, state: VehicleState) -> None:
        old_link = self._state.link_state
        self._state = state
        self.context.on_state(state)
        if state.link_state is not old_link:
            self._emit(LinkChanged(state.time_s, self.vehicle_id, f"link {old_link.value} -> {state.link_state.value}", old_link, state.link_state))

    def _emit(self, event: Event) -> None:
        self.context.on_event(event)

    def _event_time_s(self) -> float:
        """The time stamped on the driver's own events (the GCS clock)."""
        return self.context.clock.now_s()

    def _command_event(self, command: str, outcome: str, reason: str) -> None:
        """Say what became of a command (``ok``, ``accepted``, ``not_ready``, an error's name, ...)."""
        self._emit(CommandEvent(self._event_time_s(), self.vehicle_id, reason, command=command, outcome=outcome))

    def _refuse(self, command: str, why: str, flight_state: FlightState | None = None) -> NoReturn:
        """Refuse ``command`` as misuse in the present (or the given) flight state: an event, then NotReady."""
        state = (flight_state or self._state.flight_state).value
        self._command_event(command, "not_ready", f"{state}: {why}")
        raise NotReady(self.vehicle_id, f"{command} refused while {state}: {why}")

    def _set_link(self, link_state: LinkState) -> None:
        self._publish_state(self._state.updated(link_state=link_state, time_s=self.context.clock.now_s()))

    @classmethod
    def check_spec(cls, spec: VehicleSpec) -> None:
        """Refuse a vehicle this driver could not fly (a bad address or option) with a typed
        error naming the key, opening nothing; ``flysafe validate`` calls it. Accepts all by default."""

    @classmethod
    def check_fleet(cls, specs: Sequence[tuple[int, VehicleSpec]]) -> list[str]:
        """Clashes between this driver's vehicles of one mission (two on one radio address, say),
        opening nothing; ``specs`` are (index in the mission's vehicles, spec). One line per
        problem, each starting with its key path ``vehicles[i].<key>: ``. None by default."""
        return []

    async def preflight(self) -> list[CheckResult]:
        """The checks only this protocol can make of a connected vehicle, before arming.

        The default reports the firmware the state names (unknown fails) and
        whether the vehicle has a position estimate; drivers override it to
        check that the firmware is one they support and that the estimator
        has converged.
        """
        state = self._state
        return [
            CheckResult(CheckName.FIRMWARE, bool(state.firmware), state.firmware or "unknown firmware"),
            CheckResult(CheckName.ESTIMATE, state.has_position, "position known" if state.has_position else "no position estimate"),
        ]

    @abc.abstractmethod
    async def connect(self, timeout_s: float = 10.0) -> None:
        """Open the link and wait for the vehicle; raises CommandTimeout / LinkLost."""

    @abc.abstractmethod
    async def arm(self) -> None:
        """Arm the motors on the ground."""

    @abc.abstractmethod
    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """Climb to ``height_m`` above the floor in about ``duration_s``; returns when there."""

    @abc.abstractmethod
    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        """Track a world-frame ENU velocity; kept alive by the driver (module docstring)."""

    @classmethod
    async def set_velocities(cls, drivers: Sequence["Driver"], v_world_mps: np.ndarray) -> list[BaseException | None]:
        """Send one setpoint (row of ``v_world_mps``, shape (K, 3)) to each of ``drivers``.

        Every driver is of this class. Returns, per driver, the error its
        :meth:`set_velocity` raised, or ``None``. The default calls them all
        concurrently; drivers that share a link or a world override it with
        one call for all.
        """
        results = await asyncio.gather(
            *(driver.set_velocity(velocity) for driver, velocity in zip(drivers, v_world_mps)), return_exceptions=True
        )
        return [result if isinstance(result, BaseException) else None for result in results]

    @abc.abstractmethod
    async def hold(self) -> None:
        """Stop and hover where the vehicle is."""

    @abc.abstractmethod
    async def land(self) -> None:
        """Descend and land where the vehicle is; returns when the command is accepted."""

    @abc.abstractmethod
    async def emergency_stop(self) -> None:
        """Cut the motors at once. The vehicle falls."""

    async def send_external_pose(self, pose: Pose) -> None:
        """Forward an external (motion-capture) pose to the vehicle's estimator.

        Drivers whose vehicle has no use for it keep this default (no-op).
        """

    @abc.abstractmethod
    async def close(self) -> None:
        """Stop streaming and release the link. Safe to call twice."""
