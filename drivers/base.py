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
import contextlib
import logging
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar, NoReturn

import numpy as np

from drivers.errors import CommandRejected, CommandTimeout, NotReady
from drivers.events import CommandEvent, Event, FailsafeTriggered, LinkChanged
from drivers.preflight import CheckName, CheckResult
from drivers.state import FlightState, LinkState, Pose, VehicleState
from sim.kernel.clock import Clock
from sim.kernel.validation import positive
from sim.placement import NO_FOOTPRINTS, FloorFootprints

log = logging.getLogger(__name__)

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
    in-process simulated world; the keys are :class:`drivers.resources.Resource`.
    """

    clock: Clock
    on_state: StateSink = lambda state: None
    on_event: EventSink = lambda event: None
    resources: dict[str, Any] = field(default_factory=dict)


@dataclass
class FleetSetup:
    """What a driver kind may need to set up the resources its vehicles of one mission share.

    ``specs`` holds every vehicle of the mission, by id; a kind's
    :meth:`Driver.shared_resources` may replace its own vehicles' specs
    there (to add an option such as a start position). ``arena_min_m`` /
    ``arena_max_m`` bound the flying volume (world ENU); ``settings`` are the
    mission's settings by section (``"sim"``: the simulator's); ``placement_rng``
    and ``rng`` are the mission's seeded generators for start positions and for
    whatever else the kind draws (noise); ``floor_spacing_m`` / ``floor_margin_m`` are how far apart, and
    from the arena's walls, vehicles placed on the floor must stand;
    ``start_positions_m`` are the start positions the mission names, by vehicle id;
    ``floor_keep_out`` are the floor footprints (obstacles, grown) no random start may fall in.
    """

    clock: Clock
    arena_min_m: Sequence[float]
    arena_max_m: Sequence[float]
    placement_rng: np.random.Generator
    rng: np.random.Generator
    settings: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    floor_spacing_m: float = 0.5
    floor_margin_m: float = 0.2
    start_positions_m: Mapping[str, Sequence[float]] = field(default_factory=dict)
    floor_keep_out: FloorFootprints = NO_FOOTPRINTS
    specs: dict[str, VehicleSpec] = field(default_factory=dict)


class Driver(abc.ABC):
    """One vehicle behind one protocol. See the module docstring for the rules.

    The base owns the lifecycle every protocol shares (:meth:`connect` and its
    rollback, :meth:`close`, the link-state shadow, the ``_usable`` check, the
    keepalive and watchdog beat, ``_wait_until`` on the clock, publishing);
    a driver implements only its protocol's hooks: ``_open``, ``_release``,
    ``_compose_state`` and, where it has them, ``_before_close``,
    ``_keepalive``, ``_last_heard_s``, ``_tracking`` and ``_hold_here``.
    """

    kind: ClassVar[str]
    stream_rate_hz: float = 20.0
    setpoint_timeout_s: float = 1.0
    link_timeout_s: float = math.inf
    simulated_time: ClassVar[bool] = False
    """Whether this kind's vehicles can fly on a simulated clock (no real hardware, no real link)."""
    republish_period_s: float = math.inf
    """With no other reason to publish, the state goes out this often (link health stays current)."""

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        self.spec = spec
        self.context = context
        self._state = VehicleState(vehicle_id=spec.vehicle_id, time_s=context.clock.now_s())
        self._link_state = LinkState.DISCONNECTED
        self._connected = False
        self._closed = False
        self._beat_task: asyncio.Task[None] | None = None
        self._last_publish_s = -math.inf
        self._last_set_velocity_s = -math.inf

    @property
    def vehicle_id(self) -> str:
        return self.spec.vehicle_id

    @property
    def state(self) -> VehicleState:
        """The latest telemetry (also pushed through ``context.on_state``)."""
        return self._state

    @classmethod
    def shared_resources(cls, specs: Sequence[VehicleSpec], setup: FleetSetup) -> dict[str, Any]:
        """Objects this driver kind's vehicles of one mission share (a simulated world, say).

        Called once per mission with the kind's vehicles, before any driver is
        created; what it returns joins ``DriverContext.resources``. A kind may
        also rewrite its vehicles' specs here through ``setup.specs``. None by default.
        """
        return {}

    # ------------------------------------------------------------ lifecycle

    async def connect(self, timeout_s: float = 10.0) -> None:
        """Open the link and wait for the vehicle; raises CommandTimeout / LinkLost.

        On any failure the protocol's resources are released (``_release``)
        and the link is DISCONNECTED again before the error propagates.
        """
        positive(timeout_s, "timeout_s")
        if self._closed:
            raise NotReady(self.vehicle_id, "connect after close: create a new driver")
        if self._connected:
            return
        self._publish(LinkState.CONNECTING)
        try:
            await self._open(timeout_s)
        except BaseException:
            await self._stop_beat()
            await self._release()
            self._publish(LinkState.DISCONNECTED)
            raise
        self._connected = True
        self._publish(LinkState.CONNECTED)
        self._command_event("connect", "ok", self._connect_detail())

    async def close(self) -> None:
        """Stop streaming and release the link. Safe to call twice.

        A connected vehicle is first made safe by the protocol (``_before_close``,
        while the keepalive still runs); the last state says DISCONNECTED.
        """
        if self._closed:
            return
        self._closed = True
        was_connected = self._connected
        if was_connected:
            await self._before_close()
        await self._stop_beat()
        self._connected = False
        if was_connected or self._link_state is not LinkState.DISCONNECTED:
            self._publish(LinkState.DISCONNECTED)
        await self._release()

    @abc.abstractmethod
    async def _open(self, timeout_s: float) -> None:
        """The protocol's connect: open the link, wait for the vehicle, set it up."""

    @abc.abstractmethod
    async def _release(self) -> None:
        """Give back what ``_open`` took (also after a failed ``_open``); idempotent."""

    async def _before_close(self) -> None:  # noqa: B027 - an optional hook, a no-op unless a protocol needs it
        """Make a connected vehicle safe before the link goes (hold, land); none by default."""

    def _connect_detail(self) -> str:
        """What the ``connect`` CommandEvent says once connected."""
        return f"on {self.spec.address}" if self.spec.address else "connected"

    def _usable(self, command: str) -> None:
        """Refuse ``command`` on a closed or unconnected driver (NotReady)."""
        if self._closed:
            raise NotReady(self.vehicle_id, f"{command}: the driver is closed")
        if not self._connected:
            raise NotReady(self.vehicle_id, f"{command}: not connected")

    # ---------------------------------------------------------------- beat

    def _start_beat(self) -> None:
        """Start the keepalive and watchdog beat (:meth:`_beat`) in its own task."""
        if self._beat_task is None:
            self._beat_task = asyncio.get_running_loop().create_task(self._beat(), name=f"{self.kind}-stream {self.vehicle_id}")

    async def _stop_beat(self) -> None:
        task, self._beat_task = self._beat_task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    async def _beat(self) -> None:
        """The driver's own beat at ``stream_rate_hz``: both watchdogs, the republish, the keepalive."""
        clock = self.context.clock
        period_s = 1.0 / self.stream_rate_hz
        while not self._closed:
            now_s = clock.now_s()
            self._watch_link(now_s)
            self._watch_setpoints(now_s)
            if self._connected and now_s - self._last_publish_s >= self.republish_period_s:
                self._publish()
            next_s = self._keepalive(now_s)
            await clock.sleep_until(min(next_s, now_s + period_s))

    def _keepalive(self, now_s: float) -> float:
        """Send the protocol's keepalive (the setpoint stream) if due; returns when it is next due."""
        return math.inf

    def _last_heard_s(self) -> float | None:
        """When the vehicle was last heard (``None``: the link watchdog does not apply now)."""
        return None

    def _watch_link(self, now_s: float) -> None:
        """LOST after ``link_timeout_s`` of silence, CONNECTED again once heard."""
        heard_s = self._last_heard_s()
        if heard_s is None or not self._connected:
            return
        silence_s = now_s - heard_s
        if silence_s > self.link_timeout_s and self._link_state is LinkState.CONNECTED:
            log.warning("%s: nothing heard from the vehicle for %.2f s: link lost", self.vehicle_id, silence_s)
            self._publish(LinkState.LOST)
        elif silence_s <= self.link_timeout_s and self._link_state is LinkState.LOST:
            self._heard()

    def _heard(self) -> None:
        """The vehicle is heard: a LOST link of a connected driver is CONNECTED again."""
        if self._connected and self._link_state is LinkState.LOST:
            log.info("%s: the vehicle is heard again: link restored", self.vehicle_id)
            self._publish(LinkState.CONNECTED)

    def _tracking(self) -> bool:
        """Whether the vehicle is tracking a ``set_velocity`` setpoint (the watchdog applies)."""
        return False

    def _hold_here(self) -> None:  # noqa: B027 - an optional hook: only drivers that track setpoints hold
        """Hold the vehicle where it is (the setpoint watchdog's action)."""

    def _watch_setpoints(self, now_s: float) -> bool:
        """The setpoint watchdog: no ``set_velocity`` for ``setpoint_timeout_s`` while tracking:
        hold, say so (FailsafeTriggered) and publish. Returns whether it fired."""
        if not self._tracking():
            return False
        silence_s = now_s - self._last_set_velocity_s
        if silence_s <= self.setpoint_timeout_s:
            return False
        self._hold_here()
        reason = f"no velocity setpoint for {silence_s:.2f} s (limit {self.setpoint_timeout_s:g} s)"
        log.warning("%s: %s; holding", self.vehicle_id, reason)
        self._emit(FailsafeTriggered(now_s, self.vehicle_id, reason, action="hold"))
        self._publish()
        return True

    # -------------------------------------------------------------- waiting

    def _poll_period_s(self) -> float:
        return 1.0 / self.stream_rate_hz

    def _interrupted_state(self) -> str:
        """What a command interrupted by ``aborted`` names as the vehicle's state."""
        return self._state.flight_state.value

    async def _wait_until(self, reached: Callable[[], bool], aborted: Callable[[], bool], timeout_s: float, command: str) -> None:
        """Poll ``reached`` on the clock; NotReady once closed, CommandRejected on ``aborted``,
        CommandTimeout after ``timeout_s``."""
        clock = self.context.clock
        deadline_s = clock.now_s() + timeout_s
        poll_s = self._poll_period_s()
        while True:
            if self._closed:
                raise NotReady(self.vehicle_id, f"{command}: the driver was closed")
            self._usable(command)
            if reached():
                return
            if aborted():
                raise CommandRejected(self.vehicle_id, command, self._interrupted_state(), "interrupted")
            remaining_s = deadline_s - clock.now_s()
            if remaining_s <= 0:
                raise CommandTimeout(self.vehicle_id, command, timeout_s)
            await clock.sleep(min(poll_s, remaining_s))

    # ----------------------------------------------------------- publishing

    @abc.abstractmethod
    def _compose_state(self) -> VehicleState:
        """The vehicle's state now, from the protocol's telemetry, with ``self._link_state``.

        Its ``time_s`` is when the pose was measured, not the time of publishing."""

    def _publish(self, link_state: LinkState | None = None) -> None:
        """Publish the state now (optionally with a new link state)."""
        if link_state is not None:
            self._link_state = link_state
        self._publish_state(self._compose_state())

    def _publish_state(self, state: VehicleState) -> None:
        """The one way out for a state: keep it, hand it to ``on_state``, and emit LinkChanged
        (stamped at the present time) when its link state differs from the last one's."""
        old_link = self._state.link_state
        self._state = state
        self._link_state = state.link_state
        self._last_publish_s = self.context.clock.now_s()
        self.context.on_state(state)
        if state.link_state is not old_link:
            self._emit(
                LinkChanged(
                    self._event_time_s(), self.vehicle_id, f"link {old_link.value} -> {state.link_state.value}", old_link, state.link_state
                )
            )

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

    @classmethod  # noqa: B027 - accepting every spec is the default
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
    async def arm(self) -> None:
        """Arm the motors on the ground."""

    @abc.abstractmethod
    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """Climb to ``height_m`` above the floor in about ``duration_s``; returns when there."""

    @abc.abstractmethod
    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        """Track a world-frame ENU velocity; kept alive by the driver (module docstring)."""

    @classmethod
    async def set_velocities(cls, drivers: Sequence[Driver], v_world_mps: np.ndarray) -> list[BaseException | None]:
        """Send one setpoint (row of ``v_world_mps``, shape (K, 3)) to each of ``drivers``.

        Every driver is of this class. Returns, per driver, the error its
        :meth:`set_velocity` raised, or ``None``. The default calls them all
        concurrently; drivers that share a link or a world override it with
        one call for all.
        """
        results = await asyncio.gather(
            *(driver.set_velocity(velocity) for driver, velocity in zip(drivers, v_world_mps, strict=True)), return_exceptions=True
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

    async def send_external_pose(self, pose: Pose) -> None:  # noqa: B027 - a no-op for vehicles without use for it
        """Forward an external (motion-capture) pose to the vehicle's estimator.

        Drivers whose vehicle has no use for it keep this default (no-op).
        """
