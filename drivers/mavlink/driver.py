"""The MAVLink driver: one PX4 or ArduPilot multirotor behind a pymavlink connection.

Connection: the link (:mod:`drivers.mavlink.link`) sends the GCS heartbeat at
1 Hz; :meth:`MavlinkDriver.connect` waits for the vehicle's heartbeat, reads
the autopilot flavour from it, asks for AUTOPILOT_VERSION, sets the
telemetry rates it needs (MAV_CMD_SET_MESSAGE_INTERVAL) and applies the
mission file's ``parameters``. Every message is filtered on its source
system and component (the vehicle's autopilot) and on its target (this GCS).

Flying: the driver streams SET_POSITION_TARGET_LOCAL_NED at
``stream_rate_hz`` (>= 10 Hz, 20 by default) from its own task, whatever rate
the mission calls :meth:`~MavlinkDriver.set_velocity` at: a velocity-only
type mask while tracking, a position (current position, zero velocity) while
holding. On PX4 the stream starts at arming, runs for ``offboard_warmup_s``
before the switch to OFFBOARD (PX4 needs over a second of setpoints) and
never stops while in the air; takeoff is a climbing position ramp in
OFFBOARD. On ArduPilot the vehicle arms in GUIDED and takes off with
MAV_CMD_NAV_TAKEOFF. Landing is MAV_CMD_NAV_LAND (PX4) or the LAND mode
(ArduPilot); the emergency stop is a forced disarm (param2 = 21196).

Every command waits for its COMMAND_ACK with retries (:mod:`~drivers.mavlink.commands`);
a refusal raises :class:`~drivers.errors.CommandRejected` with the
:class:`~drivers.mavlink.dialect.MavResult` and the vehicle's STATUSTEXT.

Watchdogs (in the stream task): no ``set_velocity`` for ``setpoint_timeout_s``
while tracking: the driver holds the vehicle and emits FailsafeTriggered;
nothing from the vehicle's autopilot for ``link_timeout_s`` (its heartbeat
or any other message: on a lossy radio three heartbeats in a row go missing
long before thirty position messages a second all do): the link is LOST
(state and LinkChanged event) until the vehicle is heard again. A mode
change the driver did not ask for while flying is the vehicle's own
failsafe: FailsafeTriggered, and flight state FAILSAFE until the driver is
back in control.

Frames: world ENU in, local NED on the wire, through :mod:`drivers.mavlink.frames`
only; ``options.local_origin_m`` places the vehicle's NED origin in the world.

Link health and readiness: every published state carries the link's
quality, packet loss and counters (:mod:`drivers.mavlink.health`: sequence
gaps over the last 2 s, RADIO_STATUS) and the firmware from
AUTOPILOT_VERSION; :meth:`MavlinkDriver.preflight` checks the firmware and
the position estimate (:mod:`drivers.mavlink.readiness`). One owner per
vehicle: a second GCS on our listening address fails to connect
(:class:`~drivers.mavlink.errors.AddressInUse`); another GCS heard with our
system id makes connect and arm refuse (:class:`~drivers.mavlink.errors.AnotherGcs`).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import enum
import logging
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drivers.base import Driver, DriverContext, VehicleSpec
from drivers.errors import (
    CommandRejected,
    CommandTimeout,
    DriverError,
    LinkLost,
    NotReady,
)
from drivers.events import (
    FailsafeTriggered,
    LinkChanged,
    Severity,
    VehicleMessage,
)
from drivers.mavlink.commands import CommandClient, CommandTarget
from drivers.mavlink.dialect import (
    FORCE_DISARM_MAGIC,
    GCS_TYPE,
    mavlink,
)
from drivers.mavlink.errors import AddressInUse, AnotherGcs, MavlinkConfigError, NoHeartbeat
from drivers.mavlink.flavours import Flavour, ModeKind, flavour_of
from drivers.mavlink.frames import (
    attitude_enu_to_ned,
    enu_to_ned,
    quaternion_to_euler,
    world_to_local_ned,
)
from drivers.mavlink.link import POOL_RESOURCE, LinkPool, LinkSettings, MavlinkLink
from drivers.mavlink.options import MavlinkOptions, fleet_problems, parse_options
from drivers.mavlink.params import ParamClient
from drivers.mavlink.readiness import EstimatorView, Firmware, estimate_check, firmware_check
from drivers.mavlink.telemetry import (
    LANDED_LANDING,
    LANDED_ON_GROUND,
    LANDED_TAKEOFF,
    LANDED_UNDEFINED,
    Telemetry,
)
from drivers.mavlink.tlog import tlog_path_next_to
from drivers.preflight import CheckName, CheckResult
from drivers.state import FlightState, LinkCounter, LinkState, Pose, VehicleState
from sim.clock import ClockTimeout, wait_for
from sim.validation import finite_vector3, positive

log = logging.getLogger(__name__)

FLIGHT_LOG_RESOURCE = "flight_log_path"
"""Key in ``DriverContext.resources`` of the mission's flight log path (the tlog goes beside it)."""

POSITION_MASK = 0b1101_1111_1000  # use x, y, z only
VELOCITY_MASK = 0b1101_1100_0111  # use vx, vy, vz only
POSITION_VELOCITY_MASK = 0b1101_1100_0000  # x, y, z with vx, vy, vz feed-forward
STATUSTEXT_CHUNK = 50
RECENT_TEXTS = 32
CLOSE_HOLD_TIMEOUT_S = 0.5
REPUBLISH_PERIOD_S = 1.0
"""With no other reason to publish (no positions arriving), the state goes out this often, so its
link health stays current."""

_INTERVAL_COMMAND = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


class Intent(enum.Enum):
    """What the driver is making the vehicle do."""

    IDLE = "idle"
    TAKEOFF = "takeoff"
    TRACK = "track"
    HOLD = "hold"
    LAND = "land"
    STOPPED = "stopped"


@dataclass
class _Setpoint:
    """What the stream sends: a velocity, or a position (optionally a ramp between two)."""

    velocity_ned_mps: np.ndarray | None = None
    position_ned_m: np.ndarray | None = None
    ramp_from_ned_m: np.ndarray | None = None
    ramp_start_s: float = 0.0
    ramp_duration_s: float = 0.0

    def message_fields(self, now_s: float) -> tuple[int, np.ndarray, np.ndarray]:
        if self.velocity_ned_mps is not None:
            return VELOCITY_MASK, np.zeros(3), self.velocity_ned_mps
        target = self.position_ned_m
        if self.ramp_from_ned_m is not None and self.ramp_duration_s > 0:
            fraction = min(max((now_s - self.ramp_start_s) / self.ramp_duration_s, 0.0), 1.0)
            if fraction < 1.0:
                rate = (target - self.ramp_from_ned_m) / self.ramp_duration_s
                return POSITION_VELOCITY_MASK, self.ramp_from_ned_m + fraction * (target - self.ramp_from_ned_m), rate
        return POSITION_VELOCITY_MASK, target, np.zeros(3)


class _TextAssembler:
    """Joins the chunks of a long STATUSTEXT (MAVLink 2 ``id`` / ``chunk_seq``)."""

    def __init__(self) -> None:
        self._parts: dict[int, list[str]] = {}

    def add(self, message) -> str | None:
        text = _text(message.text)
        chunk_id = getattr(message, "id", 0)
        if not chunk_id:
            return text
        parts = self._parts.setdefault(chunk_id, [])
        parts.append(text)
        if len(text) < STATUSTEXT_CHUNK:
            return "".join(self._parts.pop(chunk_id))
        if len(parts) > 50:
            self._parts.pop(chunk_id)
        return None


class MavlinkDriver(Driver):
    """A PX4 or ArduPilot multirotor over MAVLink 2 (see the module docstring)."""

    kind = "mavlink"

    @classmethod
    def check_spec(cls, spec: VehicleSpec) -> None:
        parse_options(spec.vehicle_id, spec.address, spec.options)

    @classmethod
    def check_fleet(cls, specs: Sequence[tuple[int, VehicleSpec]]) -> list[str]:
        return fleet_problems([(index, spec.vehicle_id, spec.address, spec.options) for index, spec in specs])

    def __init__(self, spec: VehicleSpec, context: DriverContext) -> None:
        super().__init__(spec, context)
        self.options: MavlinkOptions = parse_options(spec.vehicle_id, spec.address, spec.options)
        self.stream_rate_hz = self.options.stream_rate_hz
        self.setpoint_timeout_s = self.options.setpoint_timeout_s
        self.link_timeout_s = self.options.link_timeout_s
        self._origin_m = np.array(self.options.local_origin_m, dtype=float)
        self._telemetry = Telemetry()
        self._link: MavlinkLink | None = None
        self._pool: LinkPool | None = None
        self._flavour: Flavour | None = None
        self._system_id: int | None = self.options.system_id
        self._commands: CommandClient | None = None
        self._params: ParamClient | None = None
        self._withdraw_claim = None
        self._subscribed = False
        self._first_heartbeat: asyncio.Future | None = None
        self._task: asyncio.Task[None] | None = None
        self._closed = False
        self._connected = False
        self._link_state = LinkState.DISCONNECTED
        self._last_heard_s = -math.inf
        self._intent = Intent.IDLE
        self._setpoint: _Setpoint | None = None
        self._stream_since_s = math.inf
        self._next_setpoint_s = -math.inf
        self._last_set_velocity_s = -math.inf
        self._vehicle_failsafe = False
        self._expected_kinds: frozenset[ModeKind] = frozenset()
        self._capabilities = 0
        self._boot_s = 0.0
        self._texts: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=RECENT_TEXTS)
        self._assembler = _TextAssembler()
        self._last_external_pose_s = -math.inf
        self._firmware: Firmware | None = None
        self._last_publish_s = -math.inf
        self._withdraw_rival = None
        self._counter_base: dict[LinkCounter, int] = {}
        self.setpoints_sent = 0
        self.external_poses_sent = 0
        self.external_poses_dropped = 0

    # ------------------------------------------------------------ queries

    @property
    def flavour(self) -> Flavour | None:
        """The autopilot found at connect (``None`` before)."""
        return self._flavour

    @property
    def system_id(self) -> int | None:
        return self._system_id

    @property
    def link(self) -> MavlinkLink | None:
        return self._link

    @property
    def intent(self) -> Intent:
        return self._intent

    @property
    def telemetry(self) -> Telemetry:
        return self._telemetry

    @property
    def firmware(self) -> Firmware | None:
        """The firmware AUTOPILOT_VERSION reported (``None`` before)."""
        return self._firmware

    @property
    def parameters(self) -> ParamClient:
        if self._params is None:
            raise NotReady(self.vehicle_id, "parameters: not connected")
        return self._params

    # --------------------------------------------------------------- link

    async def connect(self, timeout_s: float = 10.0) -> None:
        """Open (or share) the link, wait for the vehicle's heartbeat, set its streams up."""
        positive(timeout_s, "timeout_s")
        if self._closed:
            raise NotReady(self.vehicle_id, "connect after close: create a new driver")
        if self._connected:
            return
        self._publish(LinkState.CONNECTING)
        try:
            await self._open_link()
            await self._await_heartbeat(timeout_s)
            self._boot_s = self.context.clock.now_s()
            self._task = asyncio.get_running_loop().create_task(self._stream(), name=f"mavlink-stream {self.vehicle_id}")
            await self._configure()
            self._refuse_if_rival()
        except BaseException:
            await self._release()
            self._publish(LinkState.DISCONNECTED)
            raise
        self._connected = True
        self._publish(LinkState.CONNECTED)
        self._command_event("connect", "ok", f"{self._flavour.name} system {self._system_id} on {self.spec.address}")

    async def _open_link(self) -> None:
        pool = self.context.resources.get(POOL_RESOURCE)
        if not isinstance(pool, LinkPool):
            pool = self.context.resources[POOL_RESOURCE] = LinkPool()
        self._pool = pool
        options = self.options
        settings = LinkSettings(
            address=self.spec.address,
            gcs_system_id=options.gcs_system_id,
            gcs_component_id=options.gcs_component_id,
            baud=options.baud,
            signing_key=options.signing_key,
            signing_link_id=options.signing_link_id,
            tlog_path=self._tlog_path(),
        )
        try:
            self._link = await pool.acquire(settings, self.context.clock)
        except AddressInUse as error:
            raise AddressInUse(self.vehicle_id, error.host, error.port) from None
        except MavlinkConfigError as error:
            raise MavlinkConfigError(self.vehicle_id, error.reason) from error
        except LinkLost as error:
            raise LinkLost(self.vehicle_id, error.reason) from None
        self._counter_base = self._link_totals()
        self._withdraw_rival = self._link.on_rival(self._on_rival)
        loop = asyncio.get_running_loop()
        self._first_heartbeat = loop.create_future()
        if self._system_id is not None:
            try:
                self._link.subscribe(self._system_id, self._on_message)
            except MavlinkConfigError as error:
                raise MavlinkConfigError(self.vehicle_id, error.reason) from error
            self._subscribed = True
        else:
            self._withdraw_claim = self._link.claim_first(self._claim)

    def _tlog_path(self) -> Path | None:
        tlog = self.options.tlog
        if tlog is False:
            return None
        if isinstance(tlog, str):
            return Path(tlog.replace("{vehicle}", self.vehicle_id).replace("{time}", time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())))
        flight_log = self.context.resources.get(FLIGHT_LOG_RESOURCE)
        return tlog_path_next_to(flight_log, self.spec.address) if flight_log else None

    def _claim(self, heartbeat) -> bool:
        link = self._link
        system_id = heartbeat.get_srcSystem()
        if link is None or system_id in link.claimed_systems:
            return False
        self._system_id = system_id
        link.subscribe(system_id, self._on_message)
        self._subscribed = True
        return True

    async def _await_heartbeat(self, timeout_s: float) -> None:
        try:
            await wait_for(self.context.clock, asyncio.shield(self._first_heartbeat), timeout_s)
        except ClockTimeout:
            who = f" (system {self._system_id})" if self._system_id is not None else ""
            raise NoHeartbeat(self.vehicle_id, self.spec.address, who, timeout_s) from None
        if self._flavour is None:
            heartbeat = self._first_heartbeat.result()
            raise MavlinkConfigError(self.vehicle_id, f"system {self._system_id} runs an unsupported autopilot (MAV_AUTOPILOT {heartbeat.autopilot}); PX4 and ArduPilot are supported")
        target = CommandTarget(self._system_id, self.options.component_id)
        send = self._send
        self._commands = CommandClient(self.vehicle_id, target, self.context.clock, send, self._explain, self.options.ack_timeout_s, self.options.command_retries)
        self._params = ParamClient(self.vehicle_id, target, self.context.clock, send, self._params_bytewise, self.options.ack_timeout_s, self.options.command_retries)

    async def _configure(self) -> None:
        """AUTOPILOT_VERSION, telemetry rates and the mission's parameters."""
        commands = self._commands
        try:
            await commands.run("request AUTOPILOT_VERSION", mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,))
        except (CommandRejected, CommandTimeout) as error:
            log.info("%s: no AUTOPILOT_VERSION: %s", self.vehicle_id, error)
        if self.options.request_streams:
            attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION if self._flavour.is_px4 else mavlink.MAVLINK_MSG_ID_ATTITUDE
            estimator = mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS if self._flavour.is_px4 else mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT
            rates = {
                estimator: 1.0,
                mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.options.telemetry_rate_hz,
                attitude: self.options.attitude_rate_hz,
                mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0,
                mavlink.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
                mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
            }
            for message_id, rate_hz in rates.items():
                try:
                    await commands.run(f"set interval of message {message_id}", _INTERVAL_COMMAND, (message_id, 1e6 / rate_hz))
                except (CommandRejected, CommandTimeout) as error:
                    log.warning("%s: %s", self.vehicle_id, error)
                    self._command_event("set_message_interval", "rejected", str(error))
            try:
                await commands.run("request HOME_POSITION", mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,))
            except (CommandRejected, CommandTimeout) as error:
                log.info("%s: no HOME_POSITION: %s", self.vehicle_id, error)
        for name, value in self.options.parameters.items():
            confirmed = await self._params.set(name, value)
            self._command_event("set_parameter", "ok", f"{name} = {confirmed:g}")

    async def close(self) -> None:
        """Stop streaming and release the link; a vehicle flying in offboard is switched
        to its own hold mode first (best effort). Safe to call twice."""
        if self._closed:
            return
        self._closed = True
        if self._connected and self._link_state is LinkState.CONNECTED and self._telemetry.armed and self._intent in (Intent.TRACK, Intent.HOLD, Intent.TAKEOFF):
            await self._hold_in_vehicle_mode()
        self._connected = False
        await self._release()
        self._publish(LinkState.DISCONNECTED)

    async def _hold_in_vehicle_mode(self) -> None:
        flavour = self._flavour
        self._expected_kinds = frozenset({ModeKind.HOLD})
        try:
            await self._commands.run("hold (closing)", mavlink.MAV_CMD_DO_SET_MODE, flavour.set_mode_params(flavour.hold_custom), ack_timeout_s=CLOSE_HOLD_TIMEOUT_S, retries=1)
        except (CommandRejected, CommandTimeout) as error:
            log.warning("%s: could not switch to the vehicle's hold mode on close: %s", self.vehicle_id, error)
            return
        self._emit(FailsafeTriggered(self.context.clock.now_s(), self.vehicle_id, "driver closed while flying: vehicle holds in its own hold mode", action="hold"))

    async def _release(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        if self._withdraw_claim is not None:
            self._withdraw_claim()
            self._withdraw_claim = None
        if self._withdraw_rival is not None:
            self._withdraw_rival()
            self._withdraw_rival = None
        link, self._link = self._link, None
        if link is not None:
            if self._subscribed:
                link.unsubscribe(self._system_id)
                self._subscribed = False
            if self._pool is not None:
                await self._pool.release(link)
        self._setpoint = None

    # ----------------------------------------------------------- commands

    async def arm(self) -> None:
        """Arm on the ground (PX4: in Hold; ArduPilot: in GUIDED); PX4's setpoint stream starts."""
        self._usable("arm")
        if self._intent is Intent.STOPPED:
            self._refuse("arm", "emergency stopped: create a new driver after checking the vehicle")
        if self._telemetry.armed:
            return
        if self._state.flight_state.airborne:
            self._refuse("arm", "the vehicle is in the air")
        self._refuse_if_rival("arm")
        flavour = self._flavour
        try:
            wanted = frozenset({ModeKind.HOLD, ModeKind.OFFBOARD}) if flavour.is_px4 else frozenset({ModeKind.OFFBOARD})
            if self._telemetry.mode.kind not in wanted:
                await self._set_mode("arm", flavour.hold_custom if flavour.is_px4 else flavour.offboard_custom)
            await self._commands.run("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        except DriverError as error:
            self._command_event("arm", type(error).__name__, error.reason)
            raise
        self._telemetry.armed = True
        self._intent = Intent.IDLE
        if flavour.is_px4:
            self._start_stream(_Setpoint(position_ned_m=self._here_ned()))
        self._command_event("arm", "ok", "armed")
        self._publish()

    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """Climb ``height_m`` above where the vehicle stands in about ``duration_s``; returns there, holding."""
        positive(height_m, "height_m")
        positive(duration_s, "duration_s")
        self._usable("takeoff")
        if not self._telemetry.armed:
            self._refuse("takeoff", "arm the vehicle on the ground first")
        if self._state.flight_state.airborne:
            self._refuse("takeoff", "already in the air")
        if not self._telemetry.has_position:
            self._refuse("takeoff", "no position from the vehicle yet")
        self._refuse_if_rival("takeoff")
        start_m = self._telemetry.position_m.copy()
        target_m = start_m + np.array([0.0, 0.0, height_m])
        flavour = self._flavour
        self._intent = Intent.TAKEOFF
        self._publish()
        try:
            if flavour.is_px4:
                await self._px4_takeoff(start_m, target_m, duration_s)
            else:
                await self._set_mode("takeoff", flavour.offboard_custom)
                self._expected_kinds = frozenset({ModeKind.OFFBOARD})
                await self._commands.run("takeoff", mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, height_m))
            self._command_event("takeoff", "accepted", f"to {height_m:g} m in {duration_s:g} s")
            await self._wait_for_height(target_m[2], max(2.0 * duration_s, duration_s + 5.0))
        except DriverError as error:
            if self._intent is Intent.TAKEOFF:
                self._intent = Intent.IDLE if not self._state.flight_state.airborne else Intent.HOLD
            self._command_event("takeoff", type(error).__name__, error.reason)
            raise
        position_m = self._telemetry.position_m
        self._start_stream(_Setpoint(position_ned_m=world_to_local_ned(np.array([position_m[0], position_m[1], target_m[2]]), self._origin_m)))
        self._intent = Intent.HOLD
        self._command_event("takeoff", "reached", f"at {position_m[2]:.2f} m")
        self._publish()

    async def _px4_takeoff(self, start_m: np.ndarray, target_m: np.ndarray, duration_s: float) -> None:
        clock = self.context.clock
        if self._setpoint is None:
            self._start_stream(_Setpoint(position_ned_m=world_to_local_ned(start_m, self._origin_m)))
        warm_until_s = self._stream_since_s + self.options.offboard_warmup_s
        if clock.now_s() < warm_until_s:
            await clock.sleep_until(warm_until_s)
        self._usable("takeoff")
        now_s = clock.now_s()
        self._setpoint = _Setpoint(
            position_ned_m=world_to_local_ned(target_m, self._origin_m),
            ramp_from_ned_m=world_to_local_ned(start_m, self._origin_m),
            ramp_start_s=now_s,
            ramp_duration_s=duration_s,
        )
        self._send_setpoint(now_s)
        await self._set_mode("takeoff", self._flavour.offboard_custom)

    async def _wait_for_height(self, target_z_m: float, timeout_s: float) -> None:
        clock = self.context.clock
        deadline_s = clock.now_s() + timeout_s
        poll_s = 1.0 / self.stream_rate_hz
        while True:
            self._usable("takeoff")
            telemetry = self._telemetry
            if abs(telemetry.position_m[2] - target_z_m) <= self.options.takeoff_tolerance_m:
                return
            if self._intent is not Intent.TAKEOFF or not telemetry.armed or self._vehicle_failsafe:
                raise CommandRejected(self.vehicle_id, "takeoff", telemetry.mode.name or "disarmed", "interrupted")
            if clock.now_s() >= deadline_s:
                raise CommandTimeout(self.vehicle_id, "takeoff", timeout_s)
            await clock.sleep(poll_s)

    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        """Track a world ENU velocity; streamed by the driver until changed or timed out."""
        velocity = finite_vector3(v_world_mps, "v_world_mps")
        self._usable("set_velocity")
        if self._link_state is LinkState.LOST:
            raise LinkLost(self.vehicle_id, f"set_velocity: nothing heard from the vehicle for over {self.link_timeout_s:g} s")
        self._flying_under_control("set_velocity")
        if self._intent not in (Intent.HOLD, Intent.TRACK):
            self._refuse("set_velocity", "only in the air after takeoff")
        started = self._intent is not Intent.TRACK
        self._setpoint = _Setpoint(velocity_ned_mps=enu_to_ned(velocity))
        self._last_set_velocity_s = self.context.clock.now_s()
        self._intent = Intent.TRACK
        self._send_setpoint(self._last_set_velocity_s)
        if self._telemetry.mode.kind is not ModeKind.OFFBOARD:
            await self._set_mode("set_velocity", self._flavour.offboard_custom)
        if started:
            self._command_event("set_velocity", "ok", "velocity tracking started")
            self._publish()

    async def hold(self) -> None:
        """Stop and hover where the vehicle is (a position setpoint in offboard / GUIDED)."""
        self._usable("hold")
        self._flying_under_control("hold")
        self._hold_here()
        if self._link_state is LinkState.LOST:
            self._command_event("hold", "queued", "link lost: the hold at the last known position streams on and applies when the link returns")
            self._publish()
            return
        if self._telemetry.mode.kind is not ModeKind.OFFBOARD:
            await self._set_mode("hold", self._flavour.offboard_custom)
        self._command_event("hold", "ok", "holding position")
        self._publish()

    async def land(self) -> None:
        """Land where the vehicle is (on the ground armed: disarm); returns once accepted."""
        self._usable("land")
        if self._intent is Intent.STOPPED:
            self._refuse("land", "the motors are off")
        telemetry = self._telemetry
        if not telemetry.armed:
            self._command_event("land", "ok", "already on the ground, disarmed")
            return
        flavour = self._flavour
        try:
            if not self._state.flight_state.airborne and telemetry.landed_state == LANDED_ON_GROUND:
                await self._commands.run("land (disarm on the ground)", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
                self._setpoint = None
                self._intent = Intent.IDLE
                telemetry.armed = False
                self._command_event("land", "ok", "disarmed on the ground")
                self._publish()
                return
            self._expected_kinds = frozenset({ModeKind.LAND})
            if flavour.is_px4:
                await self._commands.run("land", mavlink.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan))
            else:
                await self._set_mode("land", flavour.land_custom)
        except DriverError as error:
            self._command_event("land", type(error).__name__, error.reason)
            raise self._lost_or(error) from error
        self._intent = Intent.LAND
        self._setpoint = None
        self._vehicle_failsafe = False
        self._command_event("land", "ok", "landing")
        self._publish()

    async def emergency_stop(self) -> None:
        """Cut the motors now: a forced disarm (the vehicle falls)."""
        self._usable("emergency_stop")
        try:
            await self._commands.run("emergency_stop", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, float(FORCE_DISARM_MAGIC)))
        except DriverError as error:
            self._command_event("emergency_stop", type(error).__name__, error.reason)
            raise self._lost_or(error) from error
        self._intent = Intent.STOPPED
        self._setpoint = None
        self._telemetry.armed = False
        self._command_event("emergency_stop", "ok", "motors off")
        self._publish()

    async def send_external_pose(self, pose: Pose) -> None:
        """Forward a motion-capture pose to the vehicle's estimator (rate-limited)."""
        self._usable("send_external_pose")
        kind = self.options.external_pose
        if kind == "off":
            return
        now_s = self.context.clock.now_s()
        if now_s - self._last_external_pose_s < 1.0 / self.options.external_pose_rate_hz:
            self.external_poses_dropped += 1
            return
        self._last_external_pose_s = now_s
        position = world_to_local_ned(pose.position_m, self._origin_m)
        q_ned = attitude_enu_to_ned(np.asarray(pose.orientation_wxyz, dtype=float))
        usec = int(max(now_s - self._boot_s, 0.0) * 1e6)
        covariance = [math.nan] + [0.0] * 20
        x, y, z = (float(value) for value in position)
        if kind == "vision_position_estimate":
            roll, pitch, yaw = quaternion_to_euler(q_ned)
            message = mavlink.MAVLink_vision_position_estimate_message(usec, x, y, z, roll, pitch, yaw, covariance, 0)
        else:
            message = mavlink.MAVLink_att_pos_mocap_message(usec, [float(v) for v in q_ned], x, y, z, covariance)
        self._send(message)
        self.external_poses_sent += 1

    # ---------------------------------------------------------- readiness

    async def preflight(self) -> list[CheckResult]:
        """Firmware known and supported, position estimate valid (:mod:`drivers.mavlink.readiness`);
        and, when another GCS with our system id was heard, a failed CONNECTED check."""
        telemetry = self._telemetry
        view = EstimatorView(
            position_time_s=telemetry.position_time_s if telemetry.position_time_s is not None else math.nan,
            estimator_flags=telemetry.estimator_flags,
            estimator_time_s=telemetry.estimator_time_s,
            ardupilot_flags=telemetry.estimator_ardupilot,
            sensors_present=telemetry.sensors_present,
            sensors_enabled=telemetry.sensors_enabled,
            sensors_health=telemetry.sensors_health,
        )
        results = [firmware_check(self._firmware, self._flavour), estimate_check(view, self.context.clock.now_s())]
        if self._link is not None and self._link.rival is not None:
            results.insert(0, CheckResult(CheckName.CONNECTED, False, self._rival_error().reason))
        return results

    def _on_rival(self, system_id: int, source: tuple[int, int]) -> None:
        self._emit(VehicleMessage(self.context.clock.now_s(), self.vehicle_id, self._rival_error().reason, severity=Severity.CRITICAL))

    def _rival_error(self) -> AnotherGcs:
        return AnotherGcs(self.vehicle_id, self.options.gcs_system_id, self.spec.address)

    def _refuse_if_rival(self, command: str | None = None) -> None:
        if self._link is None or self._link.rival is None:
            return
        error = self._rival_error()
        if command is not None:
            self._command_event(command, type(error).__name__, error.reason)
        raise error

    def _link_totals(self) -> dict[LinkCounter, int]:
        link = self._link
        if link is None:
            return {}
        stats = link.stats
        lost = link.health(self._system_id).lost_total if self._system_id is not None else 0
        return {
            LinkCounter.MALFORMED: stats.malformed + stats.bad_signature,
            LinkCounter.TRUNCATED: stats.truncated,
            LinkCounter.UNKNOWN: stats.unknown_message + stats.unclaimed,
            LinkCounter.LOST: lost,
        }

    def _link_counters(self) -> dict[LinkCounter, int]:
        base = self._counter_base
        return {counter: total - base.get(counter, 0) for counter, total in self._link_totals().items()}

    # ------------------------------------------------------------ helpers

    def _usable(self, command: str) -> None:
        if self._closed:
            raise NotReady(self.vehicle_id, f"{command}: the driver is closed")
        if self._commands is None or self._link is None:
            raise NotReady(self.vehicle_id, f"{command}: not connected")

    def _flying_under_control(self, command: str) -> None:
        flight_state = self._state.flight_state
        if self._intent is Intent.STOPPED or not self._telemetry.armed:
            self._refuse(command, "the motors are off" if self._intent is Intent.STOPPED else "only in the air after takeoff")
        if not flight_state.airborne or self._intent in (Intent.IDLE, Intent.TAKEOFF):
            self._refuse(command, "only in the air after takeoff")
        if self._vehicle_failsafe:
            self._refuse(command, f"the vehicle's own failsafe has taken over ({self._telemetry.mode.name})")
        if self._intent is Intent.LAND:
            self._refuse(command, "landing")

    def _lost_or(self, error: DriverError) -> DriverError:
        if isinstance(error, CommandTimeout) and self._link_state is LinkState.LOST:
            return LinkLost(self.vehicle_id, f"{error.command}: no answer and nothing heard from the vehicle for over {self.link_timeout_s:g} s")
        return error

    async def _set_mode(self, command: str, custom_mode: int) -> None:
        flavour = self._flavour
        self._expected_kinds = frozenset({flavour.decode_mode(custom_mode).kind})
        await self._commands.run(f"{command}: switch to {flavour.decode_mode(custom_mode).name}", mavlink.MAV_CMD_DO_SET_MODE, flavour.set_mode_params(custom_mode))
        self._telemetry.mode = flavour.decode_mode(custom_mode)
        self._vehicle_failsafe = False

    def _hold_here(self) -> None:
        self._setpoint = _Setpoint(position_ned_m=self._here_ned())
        self._intent = Intent.HOLD
        self._send_setpoint(self.context.clock.now_s())

    def _here_ned(self) -> np.ndarray:
        return world_to_local_ned(self._telemetry.position_m, self._origin_m)

    def _start_stream(self, setpoint: _Setpoint) -> None:
        if self._setpoint is None or not math.isfinite(self._stream_since_s):
            self._stream_since_s = self.context.clock.now_s()
        self._setpoint = setpoint

    def _send(self, message) -> None:
        link = self._link
        if link is None:
            raise NotReady(self.vehicle_id, "not connected")
        link.send(message)

    def _params_bytewise(self) -> bool:
        if self._capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
            return True
        if self._capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return False
        return bool(self._flavour and self._flavour.params_bytewise)

    def _explain(self, since_s: float) -> str:
        texts = [text for time_s, severity, text in self._texts if time_s >= since_s - 0.1 and severity <= mavlink.MAV_SEVERITY_WARNING]
        return "; ".join(texts)

    # ------------------------------------------------------------- stream

    async def _stream(self) -> None:
        """The driver's own beat: setpoints at ``stream_rate_hz`` and both watchdogs.

        A new setpoint goes out at once (:meth:`set_velocity`, :meth:`hold`)
        and restarts the period, so the stream never has a gap longer than
        one period and a change never waits for the next beat.
        """
        clock = self.context.clock
        period_s = 1.0 / self.stream_rate_hz
        while True:
            now_s = clock.now_s()
            self._watch_link(now_s)
            self._watch_setpoints(now_s)
            if self._connected and now_s - self._last_publish_s >= REPUBLISH_PERIOD_S:
                self._publish()
            if now_s >= self._next_setpoint_s - 1e-9:
                self._send_setpoint(now_s, due_s=self._next_setpoint_s)
            await clock.sleep_until(min(self._next_setpoint_s, now_s + period_s))

    def _send_setpoint(self, now_s: float, due_s: float | None = None) -> None:
        """Send the current setpoint; the next is due one period after this one was due
        (so late wake-ups do not slow the stream) or, for a send out of turn, after now."""
        period_s = 1.0 / self.stream_rate_hz
        on_time = due_s is not None and now_s - due_s < period_s
        self._next_setpoint_s = (due_s if on_time else now_s) + period_s
        setpoint = self._setpoint
        link = self._link
        if setpoint is None or link is None or not link.is_open:
            return
        mask, position, velocity = setpoint.message_fields(now_s)
        boot_ms = int(max(now_s - self._boot_s, 0.0) * 1000) & 0xFFFFFFFF
        x, y, z = (float(value) for value in position)
        vx, vy, vz = (float(value) for value in velocity)
        message = mavlink.MAVLink_set_position_target_local_ned_message(
            boot_ms, self._system_id, self.options.component_id, mavlink.MAV_FRAME_LOCAL_NED, mask, x, y, z, vx, vy, vz, 0.0, 0.0, 0.0, 0.0, 0.0
        )
        try:
            link.send(message)
        except LinkLost:
            return
        self.setpoints_sent += 1

    def _watch_link(self, now_s: float) -> None:
        if self._link_state is LinkState.CONNECTED and now_s - self._last_heard_s > self.link_timeout_s:
            log.warning("%s: nothing heard from the vehicle for %.2f s: link lost", self.vehicle_id, now_s - self._last_heard_s)
            self._publish(LinkState.LOST)

    def _watch_setpoints(self, now_s: float) -> None:
        if self._intent is not Intent.TRACK:
            return
        silence_s = now_s - self._last_set_velocity_s
        if silence_s <= self.setpoint_timeout_s:
            return
        self._hold_here()
        reason = f"no velocity setpoint for {silence_s:.2f} s (limit {self.setpoint_timeout_s:g} s)"
        log.warning("%s: %s; holding", self.vehicle_id, reason)
        self._emit(FailsafeTriggered(now_s, self.vehicle_id, reason, action="hold"))
        self._publish()

    # ----------------------------------------------------------- receiving

    def _on_message(self, message) -> None:
        kind = message.get_type()
        self._telemetry.count(kind)
        if message.get_srcComponent() != self.options.component_id:
            if kind == "STATUSTEXT":
                self._on_statustext(message)
            return
        if kind != "HEARTBEAT" or message.type != GCS_TYPE:
            self._last_heard_s = self.context.clock.now_s()
            if self._connected and self._link_state is LinkState.LOST:
                log.info("%s: the vehicle is heard again: link restored", self.vehicle_id)
                self._publish(LinkState.CONNECTED)
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, message)

    def _on_heartbeat(self, message) -> None:
        if message.type == GCS_TYPE:
            return
        now_s = self.context.clock.now_s()
        first = self._first_heartbeat
        if first is not None and not first.done():
            self._flavour = flavour_of(message.autopilot)
            first.set_result(message)
        if self._flavour is None:
            return
        previous = (self._telemetry.armed, self._telemetry.mode, self._state.flight_state)
        self._telemetry.heartbeat(message, self._flavour)
        self._check_vehicle_mode(previous[1].kind, now_s)
        if (self._telemetry.armed, self._telemetry.mode, self._flight_state()) != previous:
            self._publish()

    def _check_vehicle_mode(self, previous_kind: ModeKind, now_s: float) -> None:
        """Leaving the mode the driver put the vehicle in, by itself, in the air, is the
        vehicle's own failsafe (a stale heartbeat before a switch is not)."""
        telemetry = self._telemetry
        kind = telemetry.mode.kind
        controlling = self._intent in (Intent.TAKEOFF, Intent.TRACK, Intent.HOLD, Intent.LAND)
        if not controlling or not telemetry.armed or not self._expected_kinds:
            return
        if kind in self._expected_kinds:
            if self._vehicle_failsafe:
                self._vehicle_failsafe = False
                log.info("%s: back in %s", self.vehicle_id, telemetry.mode.name)
            return
        if self._vehicle_failsafe or previous_kind not in self._expected_kinds:
            return
        self._vehicle_failsafe = True
        action = {ModeKind.HOLD: "hold", ModeKind.LAND: "land", ModeKind.RETURN: "return"}.get(kind, kind.value)
        why = self._explain(now_s - 2.0)
        reason = f"the vehicle switched to {telemetry.mode.name} by itself" + (f": {why}" if why else "")
        log.warning("%s: %s", self.vehicle_id, reason)
        self._emit(FailsafeTriggered(now_s, self.vehicle_id, reason, action=action))

    def _on_local_position(self, message) -> None:
        self._telemetry.local_position(message, self._origin_m, self.context.clock.now_s())
        self._publish()

    def _on_attitude_quaternion(self, message) -> None:
        self._telemetry.attitude_quaternion(message)

    def _on_attitude(self, message) -> None:
        self._telemetry.attitude(message)

    def _on_sys_status(self, message) -> None:
        self._telemetry.sys_status(message)

    def _on_battery_status(self, message) -> None:
        self._telemetry.battery_status(message)

    def _on_extended_sys_state(self, message) -> None:
        previous = self._telemetry.landed_state
        self._telemetry.landed_state = message.landed_state
        if message.landed_state != previous and self._flight_state() is not self._state.flight_state:
            self._publish()

    def _on_home_position(self, message) -> None:
        self._telemetry.home_position(message, self._origin_m)

    def _on_autopilot_version(self, message) -> None:
        self._capabilities = int(message.capabilities)
        if self._flavour is not None:
            self._firmware = Firmware.of(self._flavour, message.flight_sw_version)
            self._publish()

    def _on_estimator_status(self, message) -> None:
        self._telemetry.estimator(message, self.context.clock.now_s())

    def _on_command_ack(self, message) -> None:
        if self._commands is not None:
            self._commands.on_ack(message)

    def _on_param_value(self, message) -> None:
        if self._params is not None:
            self._params.on_param_value(message)

    def _on_statustext(self, message) -> None:
        text = self._assembler.add(message)
        if text is None:
            return
        now_s = self.context.clock.now_s()
        severity = int(message.severity)
        self._texts.append((now_s, severity, text))
        self._emit(VehicleMessage(now_s, self.vehicle_id, text, severity=Severity(min(max(severity, 0), 7))))

    # ------------------------------------------------------------ publish

    def _flight_state(self) -> FlightState:
        """The flight state from the vehicle's armed state, mode and landed state, and the driver's intent."""
        telemetry = self._telemetry
        if self._intent is Intent.STOPPED and not telemetry.armed:
            return FlightState.STOPPED
        if not telemetry.armed:
            return FlightState.LANDED if self._flavour is not None else FlightState.UNKNOWN
        kind = telemetry.mode.kind
        landed_state = telemetry.landed_state
        if kind is ModeKind.LAND:
            return FlightState.LANDING
        if self._vehicle_failsafe:
            return FlightState.FAILSAFE
        if self._intent is Intent.TAKEOFF:
            return FlightState.TAKING_OFF
        if landed_state == LANDED_ON_GROUND or (landed_state == LANDED_UNDEFINED and self._intent is Intent.IDLE):
            return FlightState.ARMED
        if landed_state == LANDED_LANDING:
            return FlightState.LANDING
        if kind is ModeKind.OFFBOARD:
            return FlightState.FLYING if self._intent is Intent.TRACK else FlightState.HOLDING
        if kind is ModeKind.HOLD:
            return FlightState.HOLDING
        if kind is ModeKind.TAKEOFF or landed_state == LANDED_TAKEOFF:
            return FlightState.TAKING_OFF
        return FlightState.FAILSAFE

    def _publish(self, link_state: LinkState | None = None) -> None:
        """Publish the state now; a link change also emits LinkChanged (at the present time)."""
        now_s = self.context.clock.now_s()
        old_link = self._link_state
        if link_state is not None:
            self._link_state = link_state
        telemetry = self._telemetry
        health = self._link.health(self._system_id) if self._link is not None and self._system_id is not None else None
        state = VehicleState(
            vehicle_id=self.vehicle_id,
            time_s=telemetry.position_time_s if telemetry.position_time_s is not None else now_s,
            position_m=telemetry.position_m,
            velocity_mps=telemetry.velocity_mps,
            orientation_wxyz=telemetry.orientation_wxyz,
            battery_v=telemetry.battery_v,
            battery_fraction=telemetry.battery_fraction,
            flight_state=self._flight_state(),
            link_state=self._link_state,
            armed=telemetry.armed,
            mode=telemetry.mode.name,
            link_quality=health.link_quality(now_s) if health is not None else math.nan,
            packet_loss=health.packet_loss(now_s) if health is not None else math.nan,
            link_counters=self._link_counters() if self._link is not None else self._state.link_counters,
            firmware=str(self._firmware) if self._firmware is not None else "",
        )
        self._state = state
        self._last_publish_s = now_s
        self.context.on_state(state)
        if self._link_state is not old_link:
            self._emit(LinkChanged(now_s, self.vehicle_id, f"link {old_link.value} -> {self._link_state.value}", old_link, self._link_state))


_HANDLERS = {
    "HEARTBEAT": MavlinkDriver._on_heartbeat,
    "LOCAL_POSITION_NED": MavlinkDriver._on_local_position,
    "ATTITUDE_QUATERNION": MavlinkDriver._on_attitude_quaternion,
    "ATTITUDE": MavlinkDriver._on_attitude,
    "SYS_STATUS": MavlinkDriver._on_sys_status,
    "BATTERY_STATUS": MavlinkDriver._on_battery_status,
    "EXTENDED_SYS_STATE": MavlinkDriver._on_extended_sys_state,
    "HOME_POSITION": MavlinkDriver._on_home_position,
    "AUTOPILOT_VERSION": MavlinkDriver._on_autopilot_version,
    "ESTIMATOR_STATUS": MavlinkDriver._on_estimator_status,
    "EKF_STATUS_REPORT": MavlinkDriver._on_estimator_status,
    "COMMAND_ACK": MavlinkDriver._on_command_ack,
    "PARAM_VALUE": MavlinkDriver._on_param_value,
    "STATUSTEXT": MavlinkDriver._on_statustext,
}


def _text(raw: object) -> str:
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")
    return str(raw).split("\0", 1)[0]
