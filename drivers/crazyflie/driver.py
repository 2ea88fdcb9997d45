"""The Crazyflie driver: one Bitcraze Crazyflie over CRTP, through cflib.

Addresses are cflib URIs: ``radio://0/80/2M/E7E7E7E701`` for a vehicle on a
Crazyradio, ``udp://127.0.0.1:19850`` for a SITL Crazyflie
(:mod:`sim.sitl.crazyflie`), ``usb://0`` on a cable.

Connection: :meth:`CrazyflieDriver.connect` runs cflib's whole connection
sequence (protocol version, log TOC, memories, parameter TOC and values;
TOCs come from cflib's cache, keyed by their CRC, when it has them), asks
the platform service for the firmware's release (``firmware`` reads
``crazyflie 2026.08 (protocol 12)``), sets the parameters the mission file
asks for (``estimator``, ``controller``, ``parameters``,
``reset_estimator``), starts its log blocks (position and velocity at
``telemetry_rate_hz``; attitude, ``supervisor.info`` and the battery at
``status_rate_hz``; the Kalman filter's position variances
``kalman.varPX/Y/Z`` at ``status_rate_hz`` when the firmware has them) and
returns once the first sample is in. A connection that fails is one typed
line naming the vehicle and what to check (:mod:`drivers.crazyflie.failures`).

Telemetry: every sample is a new :class:`~drivers.state.VehicleState`,
whose ``time_s`` is when the last position sample arrived: a state
published for any other reason (status, link change, a command) keeps it, so
the pose's age grows while the link is silent. The flight state comes from
``supervisor.info`` (armed, flying, locked) and what the driver is doing;
console lines become :class:`~drivers.events.VehicleMessage`. Link health
(:mod:`drivers.crazyflie.link_health`): packet loss from the gaps in the log
blocks' firmware timestamps, link quality from cflib's radio statistics (or
one less the loss without a radio), counters of lost, truncated, unknown and
malformed (non-finite) packets.

Preflight (:meth:`CrazyflieDriver.preflight`): the firmware is known and
speaks CRTP protocol 12 or later (what cflib's supervisor API needs), the
estimate has converged (Kalman position variance below
:data:`ESTIMATE_VARIANCE_MAX_M2`), and the supervisor can arm (or has: an
auto-arming build) and is neither locked nor tumbled.

Flying: ``arm`` is the supervisor's arming request (firmware 2024 and later
run no motor unarmed); ``takeoff`` is the high-level commander's take-off to
the height above where the vehicle stands, and returns at that height, the
high-level commander hovering it; ``set_velocity`` streams world-frame
velocity setpoints at ``stream_rate_hz`` whatever rate the mission calls it
at (the firmware levels out after 0.5 s without a setpoint and stops the
motors after 2 s); ``hold`` streams hover setpoints (zero velocity at the
height held); ``land`` stops the stream, hands over with ``notify setpoint
stop`` and has the high-level commander land (the Crazyflie disarms when it
is down); ``emergency_stop`` stops the motors at once (the supervisor locks
until a reboot). No ``set_velocity`` for ``setpoint_timeout_s`` while
tracking: the driver holds the vehicle and emits FailsafeTriggered.

Link: no packet from the vehicle for ``link_timeout_s`` (log data, console,
ping echoes) is a LOST link until packets return; cflib's ``connection_lost``
(the radio gave up, the UDP port went away) is LOST too, and with
``reconnect`` the driver opens the link again every ``reconnect_interval_s``
and sets it all up anew. Meanwhile the vehicle is on its own: its commander
watchdog levels it out and, after 2 s, stops its motors.

Closing while airborne hands the vehicle to its high-level commander to land
(cflib's own close would send a zero-thrust setpoint: motors off).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import Awaitable, Sequence
from typing import TypeVar

import numpy as np

from drivers.base import Driver, DriverContext, VehicleSpec
from drivers.crazyflie.errors import ParameterRejected
from drivers.crazyflie.failures import connect_failure, first_line, unreachable
from drivers.crazyflie.flight_state import (
    AUTO_ARMED,
    CAN_BE_ARMED,
    IN_THE_AIR,
    IS_ARMED,
    IS_FLYING,
    IS_LOCKED,
    IS_TUMBLED,
    STREAMED,
    Intent,
    flight_state,
)
from drivers.crazyflie.link import CflibLink, LinkEvents, LogStream
from drivers.crazyflie.link_health import LinkHealth
from drivers.crazyflie.options import CrazyflieOptions, fleet_problems, parse_options
from drivers.errors import (
    CommandRejected,
    CommandTimeout,
    DriverError,
    LinkLost,
    NotReady,
)
from drivers.events import FailsafeTriggered, Severity, VehicleMessage
from drivers.preflight import CheckName, CheckResult
from drivers.state import LinkCounter, LinkState, Pose, VehicleState
from sim.kernel.clock import ClockTimeout, wait_for
from sim.kernel.validation import finite_vector3, positive

log = logging.getLogger(__name__)

T = TypeVar("T")

__all__ = ["CrazyflieDriver", "Intent", "log_period_ms"]

STATE_VARIABLES = ("stateEstimate.x", "stateEstimate.y", "stateEstimate.z", "stateEstimate.vx", "stateEstimate.vy", "stateEstimate.vz")
STATUS_VARIABLES = (
    "stateEstimate.qx",
    "stateEstimate.qy",
    "stateEstimate.qz",
    "stateEstimate.qw",
    "supervisor.info",
    "pm.vbat",
    "pm.batteryLevel",
    "pm.state",
)
ESTIMATOR_VARIABLES = ("kalman.varPX", "kalman.varPY", "kalman.varPZ")

SUPERVISOR_PROTOCOL = 12
"""cflib's ``Supervisor`` (arming, emergency stop, state bitfield) needs CRTP protocol 12 (firmware 2026.04+)."""
ESTIMATE_VARIANCE_MAX_M2 = 1e-3
"""Converged: every Kalman position variance below this (Bitcraze's examples wait for 0.001)."""

LOG_PERIOD_UNIT_MS = 10
LOG_PERIOD_MAX_MS = 2540
STATUS_WAIT_S = 1.0


def log_period_ms(rate_hz: float) -> int:
    """A log block period for ``rate_hz``: whole 10 ms units, as the firmware counts them."""
    units = max(1, round(1000.0 / rate_hz / LOG_PERIOD_UNIT_MS))
    return min(units * LOG_PERIOD_UNIT_MS, LOG_PERIOD_MAX_MS)


class CrazyflieDriver(Driver):
    """A Crazyflie over cflib (see the module docstring)."""

    kind = "crazyflie"

    @classmethod
    def check_spec(cls, spec: VehicleSpec) -> None:
        parse_options(spec.vehicle_id, spec.address, spec.options)

    @classmethod
    def check_fleet(cls, specs: Sequence[tuple[int, VehicleSpec]]) -> list[str]:
        return fleet_problems([(index, spec.vehicle_id, spec.address) for index, spec in specs])

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        super().__init__(spec, context)
        self.options: CrazyflieOptions = parse_options(spec.vehicle_id, spec.address, spec.options)
        self.stream_rate_hz = self.options.stream_rate_hz
        self.setpoint_timeout_s = self.options.setpoint_timeout_s
        self.link_timeout_s = self.options.link_timeout_s
        self._link: CflibLink | None = None
        self._ready: asyncio.Future[None] | None = None
        self._first_sample: asyncio.Future[None] | None = None
        self._streams: list[LogStream] = []
        self._reconnect_task: asyncio.Task[None] | None = None
        self._stop_motors_on_release = True
        self._cflib_lost = False
        self._intent = Intent.IDLE
        self._velocity_mps = np.zeros(3)
        self._sent_velocity_mps: np.ndarray | None = None
        self._hold_z_m = math.nan
        self._ground_z_m = math.nan
        self._low_level = False
        self._last_sent_s = -math.inf
        self._last_pose_s = -math.inf
        self._bits: int | None = None
        self._position_m = np.full(3, math.nan)
        self._velocity_estimate_mps = np.zeros(3)
        self._orientation_wxyz = (1.0, 0.0, 0.0, 0.0)
        self._battery_v = math.nan
        self._battery_fraction = math.nan
        self._console = ""
        self._last_supervisor_text = ""
        self._pose_time_s = self._state.time_s
        self._variance_m2 = np.full(3, math.nan)
        self._estimator_logged = False
        self._health = LinkHealth()
        self._earlier_links = {LinkCounter.UNKNOWN: 0, LinkCounter.TRUNCATED: 0}  # seen by links since dropped
        self.firmware = ""
        self.protocol_version: int | None = None
        self.setpoints_sent = 0
        self.external_poses_sent = 0
        self.external_poses_dropped = 0

    # ------------------------------------------------------------ queries

    @property
    def intent(self) -> Intent:
        return self._intent

    @property
    def link(self) -> CflibLink | None:
        return self._link

    @property
    def supervisor_info(self) -> int | None:
        """The latest ``supervisor.info`` bitfield (``None`` before the first sample)."""
        return self._bits

    def _has(self, bit: int) -> bool:
        return self._bits is not None and bool(self._bits & bit)

    # --------------------------------------------------------------- link

    async def _open(self, timeout_s: float) -> None:
        """Open the link, wait until cflib is fully connected and telemetry flows; start the beat."""
        self._health = LinkHealth()
        self._earlier_links = {LinkCounter.UNKNOWN: 0, LinkCounter.TRUNCATED: 0}
        self._stop_motors_on_release = True
        await self._establish(timeout_s)
        self._start_beat()

    def _connect_detail(self) -> str:
        return f"CRTP protocol {self.protocol_version} on {self.spec.address}"

    async def _establish(self, timeout_s: float) -> None:
        """Open cflib's link, configure the vehicle and start its telemetry."""
        clock = self.context.clock
        deadline_s = clock.now_s() + timeout_s
        loop = asyncio.get_running_loop()
        self._ready = loop.create_future()
        self._first_sample = loop.create_future()
        events = LinkEvents(self._on_fully_connected, self._on_failed, self._on_lost, self._on_console, self._health.radio)
        try:
            self._link = link = CflibLink(self.spec.address, clock, events, self.options.toc_cache_dir)
            await link.open()
        except (OSError, ValueError, RuntimeError) as error:
            raise connect_failure(self.vehicle_id, self.spec.address, str(error)) from None
        try:
            await self._within(self._ready, deadline_s, timeout_s, f"connect to {self.spec.address} (cflib's connection sequence)")
        except CommandTimeout as error:
            if isinstance(error, LinkLost):  # cflib's own reason (a VehicleUnreachable) came first
                raise
            raise unreachable(self.vehicle_id, self.spec.address, timeout_s) from None
        self.protocol_version = link.protocol_version
        release = await link.firmware_release(min(self.options.command_timeout_s, max(deadline_s - clock.now_s(), 0.05)))
        self.firmware = f"crazyflie {release or 'unknown release'} (protocol {self.protocol_version})"
        await self._configure(link)
        self._start_logs(link)
        await self._within(asyncio.gather(*(stream.started for stream in self._streams)), deadline_s, timeout_s, "start the log blocks")
        await self._within(self._first_sample, deadline_s, timeout_s, "the first telemetry sample")

    async def _within(self, awaitable: Awaitable[T], deadline_s: float, timeout_s: float, what: str) -> T:
        remaining_s = max(deadline_s - self.context.clock.now_s(), 0.01)
        try:
            return await wait_for(
                self.context.clock, asyncio.shield(awaitable) if isinstance(awaitable, asyncio.Future) else awaitable, remaining_s
            )
        except ClockTimeout:
            raise CommandTimeout(self.vehicle_id, what, timeout_s) from None
        except RuntimeError as error:  # a log block the firmware refused
            raise CommandRejected(self.vehicle_id, what, "refused", str(error)) from error

    def _wanted_parameters(self) -> list[tuple[str, float]]:
        options = self.options
        wanted: list[tuple[str, float]] = []
        if options.estimator is not None:
            wanted.append(("stabilizer.estimator", float(options.estimator)))
        if options.controller is not None:
            wanted.append(("stabilizer.controller", float(options.controller)))
        wanted.extend(options.parameters.items())
        if options.reset_estimator:
            wanted += [("kalman.resetEstimation", 1.0), ("kalman.resetEstimation", 0.0)]
        return wanted

    async def _configure(self, link: CflibLink) -> None:
        for name, value in self._wanted_parameters():
            if not link.has_parameter(name):
                raise ParameterRejected(self.vehicle_id, name, "not in the Crazyflie's parameter TOC")
            if link.parameter_read_only(name):
                raise ParameterRejected(self.vehicle_id, name, "read-only")
            try:
                stored = await link.set_parameter(name, value, self.options.command_timeout_s)
            except TimeoutError:
                raise CommandTimeout(self.vehicle_id, f"set parameter {name}", self.options.command_timeout_s) from None
            if not math.isclose(stored, value, rel_tol=1e-6, abs_tol=1e-6):
                raise ParameterRejected(self.vehicle_id, name, f"wanted {value:g}, the Crazyflie kept {stored:g}")
            self._command_event("set_parameter", "ok", f"{name} = {stored:g}")

    def _start_logs(self, link: CflibLink) -> None:
        blocks = [
            ("flysafe-state", STATE_VARIABLES, log_period_ms(self.options.telemetry_rate_hz), self._on_state_sample),
            ("flysafe-status", STATUS_VARIABLES, log_period_ms(self.options.status_rate_hz), self._on_status_sample),
        ]
        self._estimator_logged = all(link.has_log_variable(name) for name in ESTIMATOR_VARIABLES)
        if self._estimator_logged:
            blocks.append(("flysafe-estimator", ESTIMATOR_VARIABLES, log_period_ms(self.options.status_rate_hz), self._on_estimator_sample))
        try:
            self._streams = [link.start_log(name, variables, period_ms, callback) for name, variables, period_ms, callback in blocks]
        except (KeyError, AttributeError) as error:
            raise CommandRejected(self.vehicle_id, "start the log blocks", "refused", str(error)) from error
        for name, _, period_ms, _ in blocks:
            self._health.add_block(name, period_ms)

    async def _drop_link(self, *, stop_motors: bool) -> None:
        link, self._link = self._link, None
        self._streams = []
        if link is not None:
            self._earlier_links[LinkCounter.UNKNOWN] += link.unknown_packets
            self._earlier_links[LinkCounter.TRUNCATED] += link.truncated_packets
        if link is not None:
            await link.close(stop_motors=stop_motors)

    async def _before_close(self) -> None:
        """Stop reconnecting; a vehicle still in the air is handed to its high-level commander to
        land (FailsafeTriggered says so), and the link then closes without cflib's zero-thrust setpoint."""
        task, self._reconnect_task = self._reconnect_task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        link = self._link
        if link is not None and link.is_open and self._intent in IN_THE_AIR:
            self._hand_over_to_land(link)
            self._stop_motors_on_release = False
            self._emit(
                FailsafeTriggered(
                    self.context.clock.now_s(),
                    self.vehicle_id,
                    "driver closed while airborne: the Crazyflie lands on its high-level commander",
                    action="land",
                )
            )

    async def _release(self) -> None:
        await self._drop_link(stop_motors=self._stop_motors_on_release)

    def _link_for(self, command: str) -> CflibLink:
        """The open link, or NotReady (closed, not connected)."""
        self._usable(command)
        if self._link is None:
            raise NotReady(self.vehicle_id, f"{command}: not connected")
        return self._link

    # -------------------------------------------------------------- commands

    async def arm(self) -> None:
        """The supervisor's arming request; returns once ``supervisor.info`` says armed."""
        link = self._link_for("arm")
        await self._await_status("arm")
        if self._has(IS_LOCKED) or self._intent is Intent.STOPPED:
            self._command_event("arm", "rejected", "the supervisor is locked")
            raise CommandRejected(
                self.vehicle_id, "arm", "locked", "the supervisor is locked (emergency stop or watchdog): reboot the Crazyflie"
            )
        if self._has(IS_ARMED):
            self._command_event("arm", "ok", "already armed" if not self._has(AUTO_ARMED) else "armed by the firmware (auto-arming)")
            return
        if self._state.flight_state.airborne:
            self._refuse("arm", "the vehicle is in the air")
        if not self._has(CAN_BE_ARMED):
            self._command_event("arm", "rejected", "the supervisor cannot arm now")
            raise CommandRejected(self.vehicle_id, "arm", "not ready", f"supervisor.info 0x{self._bits:04x}: pre-flight checks not passed")
        link.request_arming(True)
        try:
            await self._wait_until(
                lambda: self._has(IS_ARMED),
                lambda: self._has(IS_LOCKED),
                self.options.command_timeout_s + 1.0 / self.options.status_rate_hz,
                "arm",
            )
        except DriverError as error:
            self._command_event("arm", type(error).__name__, error.reason)
            raise
        self._command_event("arm", "ok", "armed")
        self._publish()

    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """The high-level commander's take-off to ``height_m`` above where the vehicle stands."""
        positive(height_m, "height_m")
        positive(duration_s, "duration_s")
        link = self._link_for("takeoff")
        if self._has(IS_LOCKED) or self._intent is Intent.STOPPED:
            self._refuse("takeoff", "the motors are off (the supervisor is locked): reboot the Crazyflie")
        if self._state.flight_state.airborne or self._intent in IN_THE_AIR:
            self._refuse("takeoff", "already in the air")
        if not self._has(IS_ARMED):
            self._refuse("takeoff", "arm the vehicle on the floor first")
        ground_z_m = float(self._position_m[2])
        if not math.isfinite(ground_z_m):
            self._refuse("takeoff", "no position estimate")
        self._ground_z_m = ground_z_m
        target_z_m = ground_z_m + height_m
        link.send_notify_setpoint_stop(self.options.handover_ms)  # priority to the high-level commander, whoever streamed last
        self._low_level = False
        link.takeoff(target_z_m, duration_s)
        self._intent = Intent.TAKEOFF
        self._command_event("takeoff", "accepted", f"to {target_z_m:.2f} m in {duration_s:g} s")
        self._publish()
        timeout_s = max(2.0 * duration_s, duration_s + 5.0)
        try:
            await self._wait_until(
                lambda: abs(float(self._position_m[2]) - target_z_m) <= self.options.takeoff_tolerance_m,
                lambda: self._intent is not Intent.TAKEOFF or self._has(IS_LOCKED),
                timeout_s,
                "takeoff",
            )
        except DriverError as error:
            self._command_event("takeoff", type(error).__name__, error.reason)
            raise
        self._intent = Intent.HOVER
        self._command_event("takeoff", "reached", f"at {self._position_m[2]:.2f} m")
        self._publish()

    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        """Track a world ENU velocity; streamed by the driver until changed or timed out."""
        velocity = finite_vector3(v_world_mps, "v_world_mps")
        self._usable("set_velocity")
        if self._link_state is LinkState.LOST:
            raise LinkLost(self.vehicle_id, f"set_velocity: no packet from the Crazyflie for over {self.link_timeout_s:g} s")
        if self._intent not in (Intent.HOVER, Intent.HOLD, Intent.TRACK) or not self._state.flight_state.airborne:
            self._refuse("set_velocity", "only in the air after takeoff")
        started = self._intent is not Intent.TRACK
        now_s = self.context.clock.now_s()
        self._velocity_mps = velocity
        self._last_set_velocity_s = now_s
        self._intent = Intent.TRACK
        if started or self._sent_velocity_mps is None or not np.array_equal(velocity, self._sent_velocity_mps):
            self._send_setpoint(now_s)
        if started:
            self._command_event("set_velocity", "ok", "velocity tracking started")
            self._publish()

    async def hold(self) -> None:
        """Hover where the vehicle is: zero velocity at the height it is at."""
        self._usable("hold")
        if self._has(IS_LOCKED) or self._intent is Intent.STOPPED:
            self._refuse("hold", "the motors are off")
        if not self._state.flight_state.airborne and self._intent not in IN_THE_AIR:
            self._refuse("hold", "only in the air")
        if self._intent is Intent.HOVER:
            self._command_event("hold", "ok", "holding position (the high-level commander hovers)")
            return
        self._hold_here()
        self._command_event(
            "hold", "ok" if self._link_state is not LinkState.LOST else "sent, link lost", f"holding at {self._hold_z_m:.2f} m"
        )
        self._publish()

    def _hold_here(self) -> None:
        z_m = float(self._position_m[2])
        self._hold_z_m = z_m if math.isfinite(z_m) else self._hold_z_m
        self._intent = Intent.HOLD
        self._send_setpoint(self.context.clock.now_s())

    async def land(self) -> None:
        """Land where the vehicle is (on the floor armed: disarm); returns once sent."""
        link = self._link_for("land")
        if self._has(IS_LOCKED) or self._intent is Intent.STOPPED:
            self._refuse("land", "the motors are off")
        if not self._state.flight_state.airborne and self._intent not in IN_THE_AIR:
            if self._has(IS_ARMED) and not self._has(AUTO_ARMED):
                link.request_arming(False)
                self._command_event("land", "ok", "disarmed on the floor")
            else:
                self._command_event("land", "ok", "already on the floor")
            self._intent = Intent.IDLE
            self._publish()
            return
        self._hand_over_to_land(link)
        self._command_event("land", "ok" if self._link_state is not LinkState.LOST else "sent, link lost", "landing")
        self._publish()

    def _hand_over_to_land(self, link: CflibLink) -> None:
        """Stop the stream and have the high-level commander land (notify setpoint stop first)."""
        ground_z_m = self._ground_z_m if math.isfinite(self._ground_z_m) else 0.0
        height_m = float(self._position_m[2]) - ground_z_m
        duration_s = max(height_m / self.options.landing_speed_mps if math.isfinite(height_m) else 0.0, 1.0)
        self._intent = Intent.LAND
        link.send_notify_setpoint_stop(self.options.handover_ms)
        self._low_level = False
        link.land(ground_z_m, duration_s)

    async def emergency_stop(self) -> None:
        """Stop the motors now (the supervisor's emergency stop); the vehicle falls and locks."""
        link = self._link_for("emergency_stop")
        link.emergency_stop()
        self._intent = Intent.STOPPED
        self._command_event("emergency_stop", "ok" if self._link_state is not LinkState.LOST else "sent, link lost", "motors off")
        self._publish()

    async def send_external_pose(self, pose: Pose) -> None:
        """Forward a motion-capture pose to the estimator, thinned to ``external_pose_rate_hz``."""
        if self.options.external_pose == "off" or not self._connected or self._link is None:
            return
        now_s = self.context.clock.now_s()
        if now_s - self._last_pose_s < 1.0 / self.options.external_pose_rate_hz:
            self.external_poses_dropped += 1
            return
        self._last_pose_s = now_s
        position = [float(value) for value in pose.position_m]
        if self.options.external_pose == "pose":
            w, x, y, z = pose.orientation_wxyz
            self._link.send_external_pose(position, (x, y, z, w))
        else:
            self._link.send_external_position(position)
        self.external_poses_sent += 1

    # ------------------------------------------------------------ streaming

    def _send_setpoint(self, now_s: float) -> None:
        link = self._link
        if link is None or not link.is_open:
            return
        if self._intent is Intent.TRACK:
            velocity = self._velocity_mps
            link.send_velocity_world(float(velocity[0]), float(velocity[1]), float(velocity[2]))
            self._sent_velocity_mps = velocity
        elif self._intent is Intent.HOLD:
            link.send_hover(0.0, 0.0, self._hold_z_m)
        else:
            return
        self._low_level = True
        self._last_sent_s = now_s
        self.setpoints_sent += 1

    def _keepalive(self, now_s: float) -> float:
        """The setpoint stream while streaming (at least half a period after the last send)."""
        period_s = 1.0 / self.stream_rate_hz
        if self._intent in STREAMED and now_s - self._last_sent_s >= 0.5 * period_s:
            self._send_setpoint(now_s)
        return now_s + period_s

    def _tracking(self) -> bool:
        return self._intent is Intent.TRACK

    def _last_heard_s(self) -> float | None:
        """The last packet (log data, console, ping echo), unless cflib itself lost the link."""
        link = self._link
        if link is None or self._cflib_lost:
            return None
        return link.last_packet_s

    # ----------------------------------------------------- cflib callbacks

    def _on_fully_connected(self) -> None:
        if self._ready is not None and not self._ready.done():
            self._ready.set_result(None)

    def _on_failed(self, message: str) -> None:
        if self._ready is not None and not self._ready.done():
            self._ready.set_exception(connect_failure(self.vehicle_id, self.spec.address, message))

    def _on_lost(self, message: str) -> None:
        if self._ready is not None and not self._ready.done():
            self._on_failed(message)
            return
        if self._closed or not self._connected:
            return
        log.warning("%s: cflib lost the link: %s", self.vehicle_id, first_line(message))
        self._cflib_lost = True
        self._publish(LinkState.LOST)
        if self.options.reconnect and (self._reconnect_task is None or self._reconnect_task.done()):
            self._reconnect_task = asyncio.get_running_loop().create_task(self._reconnect(), name=f"crazyflie-reconnect {self.vehicle_id}")

    async def _reconnect(self) -> None:
        """Open the link anew until it works or the driver closes."""
        clock = self.context.clock
        interval_s = self.options.reconnect_interval_s
        while not self._closed and self._cflib_lost:
            await clock.sleep(interval_s)
            await self._drop_link(stop_motors=False)
            try:
                await self._establish(max(5.0, 3.0 * interval_s))
            except (DriverError, OSError) as error:
                log.info("%s: reconnect failed: %s", self.vehicle_id, error)
                continue
            self._cflib_lost = False
            self._low_level = False
            self._publish(LinkState.CONNECTED)
            self._command_event("reconnect", "ok", f"link to {self.spec.address} open again")

    def _on_console(self, text: str) -> None:
        self._console += text
        *lines, self._console = self._console.split("\n")
        for line in lines:
            line = line.strip()
            if not line:
                continue
            severity = Severity.INFO
            if "Locked" in line or "Crashed" in line:
                severity = Severity.CRITICAL
            elif "watchdog" in line.lower() or "Emergency" in line or "Disarmed in flight" in line:
                severity = Severity.WARNING
            if line.startswith("SUP:") and severity is not Severity.INFO and "Locked" not in line:
                self._last_supervisor_text = line
            self._emit(VehicleMessage(self.context.clock.now_s(), self.vehicle_id, line, severity=severity))

    def _on_state_sample(self, timestamp_ms: int, data: dict[str, float]) -> None:
        self._health.sample("flysafe-state", timestamp_ms)
        position = np.array([data["stateEstimate.x"], data["stateEstimate.y"], data["stateEstimate.z"]], dtype=float)
        velocity = np.array([data["stateEstimate.vx"], data["stateEstimate.vy"], data["stateEstimate.vz"]], dtype=float)
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))):
            self._health.count(LinkCounter.MALFORMED)
            log.debug("%s: dropped a state sample with non-finite values", self.vehicle_id)
            return
        self._position_m = position
        self._velocity_estimate_mps = velocity
        self._pose_time_s = self.context.clock.now_s()
        if self._first_sample is not None and not self._first_sample.done() and self._bits is not None:
            self._first_sample.set_result(None)
        self._publish()

    def _on_estimator_sample(self, timestamp_ms: int, data: dict[str, float]) -> None:
        self._health.sample("flysafe-estimator", timestamp_ms)
        self._variance_m2 = np.array([data[name] for name in ESTIMATOR_VARIABLES], dtype=float)

    def _on_status_sample(self, timestamp_ms: int, data: dict[str, float]) -> None:
        self._health.sample("flysafe-status", timestamp_ms)
        was_locked = self._has(IS_LOCKED)
        self._bits = int(data["supervisor.info"])
        self._orientation_wxyz = (
            float(data["stateEstimate.qw"]),
            float(data["stateEstimate.qx"]),
            float(data["stateEstimate.qy"]),
            float(data["stateEstimate.qz"]),
        )
        self._battery_v = float(data["pm.vbat"])
        self._battery_fraction = float(data["pm.batteryLevel"]) / 100.0
        now_s = self.context.clock.now_s()
        if self._has(IS_LOCKED) and not was_locked and self._intent is not Intent.STOPPED:
            reason = self._last_supervisor_text or "the Crazyflie's supervisor locked"
            self._intent = Intent.STOPPED
            self._emit(FailsafeTriggered(now_s, self.vehicle_id, f"{reason} (motors off, reboot required)", action="motors off"))
        elif (
            not self._has(IS_FLYING)
            and not self._has(IS_ARMED)
            and self._intent in (Intent.LAND, *IN_THE_AIR)
            and self._intent is not Intent.TAKEOFF
        ):
            if self._intent is Intent.LAND:
                self._command_event("land", "landed", f"down at {self._position_m[2]:.2f} m, disarmed")
            self._intent = Intent.IDLE
        if self._first_sample is not None and not self._first_sample.done() and np.all(np.isfinite(self._position_m)):
            self._first_sample.set_result(None)
        self._publish()

    # ------------------------------------------------------------ telemetry

    def _compose_state(self) -> VehicleState:
        lost = self._link_state is LinkState.LOST
        return VehicleState(
            vehicle_id=self.vehicle_id,
            time_s=self._pose_time_s,
            position_m=self._position_m,
            velocity_mps=self._velocity_estimate_mps,
            orientation_wxyz=self._orientation_wxyz,
            battery_v=self._battery_v,
            battery_fraction=self._battery_fraction,
            flight_state=flight_state(self._bits, self._intent),
            link_state=self._link_state,
            armed=self._has(IS_ARMED),
            mode=self._intent.value,
            link_quality=0.0 if lost else self._health.link_quality,
            packet_loss=self._health.packet_loss,
            link_counters=self._link_counters(self._link),
            firmware=self.firmware,
        )

    def _link_counters(self, link: CflibLink | None) -> dict[LinkCounter, int]:
        """The totals since connect: the driver's own counts and what its links saw."""
        counters = dict(self._health.counters)
        counters[LinkCounter.UNKNOWN] += self._earlier_links[LinkCounter.UNKNOWN] + (link.unknown_packets if link is not None else 0)
        counters[LinkCounter.TRUNCATED] += self._earlier_links[LinkCounter.TRUNCATED] + (link.truncated_packets if link is not None else 0)
        return counters

    # ------------------------------------------------------------ preflight

    async def preflight(self) -> list[CheckResult]:
        """Firmware supported, estimate converged, supervisor ready (see the module docstring)."""
        if self._estimator_logged and not np.all(np.isfinite(self._variance_m2)) and self._connected:
            with contextlib.suppress(DriverError):  # the variances come at the status rate: wait for the first
                await self._wait_until(
                    lambda: bool(np.all(np.isfinite(self._variance_m2))), lambda: False, 3.0 / self.options.status_rate_hz, "preflight"
                )
        return [self._firmware_check(), self._estimate_check(), self._supervisor_check()]

    def _firmware_check(self) -> CheckResult:
        if not self.firmware or self.protocol_version is None:
            return CheckResult(CheckName.FIRMWARE, False, "unknown firmware (not connected)")
        if self.protocol_version < SUPERVISOR_PROTOCOL:
            return CheckResult(
                CheckName.FIRMWARE,
                False,
                f"{self.firmware}: CRTP protocol {self.protocol_version} < {SUPERVISOR_PROTOCOL}, which cflib's supervisor "
                "(arming, emergency stop) needs: flash firmware 2026.04 or later",
            )
        return CheckResult(CheckName.FIRMWARE, True, self.firmware)

    def _estimate_check(self) -> CheckResult:
        if not np.all(np.isfinite(self._position_m)):
            return CheckResult(CheckName.ESTIMATE, False, "no position estimate")
        variance = self._variance_m2
        if not self._estimator_logged:
            return CheckResult(CheckName.ESTIMATE, True, "position known (the firmware logs no Kalman variances)")
        if not np.all(np.isfinite(variance)):
            return CheckResult(CheckName.ESTIMATE, False, "no finite Kalman variance (kalman.varPX/Y/Z) received")
        worst_m2 = float(np.max(variance))
        detail = f"Kalman position variance {worst_m2:.2g} m^2 (limit {ESTIMATE_VARIANCE_MAX_M2:g})"
        if worst_m2 >= ESTIMATE_VARIANCE_MAX_M2:
            return CheckResult(CheckName.ESTIMATE, False, f"not converged: {detail}; are mocap poses forwarded?")
        return CheckResult(CheckName.ESTIMATE, True, f"converged: {detail}")

    def _supervisor_check(self) -> CheckResult:
        bits = self._bits
        if bits is None:
            return CheckResult(CheckName.SUPERVISOR, False, "no supervisor.info yet")
        if bits & IS_LOCKED:
            return CheckResult(CheckName.SUPERVISOR, False, f"supervisor locked (0x{bits:04x}): reboot the Crazyflie")
        if bits & IS_TUMBLED:
            return CheckResult(CheckName.SUPERVISOR, False, f"tumbled (0x{bits:04x}): set it upright")
        if bits & IS_ARMED:
            return CheckResult(CheckName.SUPERVISOR, True, "armed by the firmware (auto-arming)" if bits & AUTO_ARMED else "armed")
        if not bits & CAN_BE_ARMED:
            return CheckResult(CheckName.SUPERVISOR, False, f"cannot be armed (0x{bits:04x}): its pre-flight checks did not pass")
        return CheckResult(CheckName.SUPERVISOR, True, "can be armed")

    # -------------------------------------------------------------- helpers

    async def _await_status(self, command: str) -> None:
        if self._bits is None:
            await self._wait_until(lambda: self._bits is not None, lambda: False, STATUS_WAIT_S, f"{command} (no supervisor status yet)")

    def _poll_period_s(self) -> float:
        return min(0.02, 1.0 / self.stream_rate_hz)
