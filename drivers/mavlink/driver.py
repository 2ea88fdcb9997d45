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

The driver's jobs sit in their own modules: the link share and the
connected session (:mod:`~drivers.mavlink.session`), the setpoint stream
(:mod:`~drivers.mavlink.setpoints`), the receiving side
(:mod:`~drivers.mavlink.messages`) and the flight state
(:mod:`~drivers.mavlink.flight_state`); the lifecycle (connect and its
rollback, close, the beat and its watchdogs, publishing) is the
:class:`~drivers.base.Driver` base's.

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
import logging
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from drivers.base import DriverContext, VehicleSpec
from drivers.errors import (
    CommandRejected,
    CommandTimeout,
    DriverError,
    LinkLost,
    NotReady,
)
from drivers.events import FailsafeTriggered, Severity, VehicleMessage
from drivers.mavlink.commands import CommandClient, CommandTarget
from drivers.mavlink.dialect import FORCE_DISARM_MAGIC, mavlink
from drivers.mavlink.errors import AnotherGcs, MavlinkConfigError, NoHeartbeat
from drivers.mavlink.flavours import Flavour, ModeKind
from drivers.mavlink.flight_state import Intent, flight_state
from drivers.mavlink.frames import (
    attitude_enu_to_ned,
    enu_to_ned,
    quaternion_to_euler,
    world_to_local_ned,
)
from drivers.mavlink.link import LinkSettings, MavlinkLink
from drivers.mavlink.messages import RECENT_TEXTS, MessageHandling, _TextAssembler
from drivers.mavlink.options import MavlinkOptions, fleet_problems, parse_options
from drivers.mavlink.params import ParamClient
from drivers.mavlink.readiness import EstimatorView, Firmware, estimate_check, firmware_check
from drivers.mavlink.session import FLIGHT_LOG_RESOURCE, LinkShare, Session, link_pool, tlog_path
from drivers.mavlink.setpoints import Setpoint, SetpointStream
from drivers.mavlink.telemetry import LANDED_ON_GROUND, Telemetry
from drivers.preflight import CheckName, CheckResult
from drivers.state import FlightState, LinkState, Pose, VehicleState
from sim.kernel.clock import ClockTimeout, wait_for
from sim.kernel.validation import finite_vector3, positive

log = logging.getLogger(__name__)

__all__ = ["FLIGHT_LOG_RESOURCE", "Intent", "MavlinkDriver"]

CLOSE_HOLD_TIMEOUT_S = 0.5
REPUBLISH_PERIOD_S = 1.0
"""With no other reason to publish (no positions arriving), the state goes out this often, so its
link health stays current."""

_INTERVAL_COMMAND = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL


class MavlinkDriver(MessageHandling):
    """A PX4 or ArduPilot multirotor over MAVLink 2 (see the module docstring)."""

    kind = "mavlink"
    republish_period_s = REPUBLISH_PERIOD_S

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
        self._share: LinkShare | None = None
        self._session: Session | None = None
        self._flavour: Flavour | None = None
        self._first_heartbeat: asyncio.Future[Any] | None = None
        self._heard_at_s = -math.inf
        self._intent = Intent.IDLE
        self._stream = SetpointStream(self.stream_rate_hz, lambda: self.system_id, self.options.component_id)
        self._vehicle_failsafe = False
        self._expected_kinds: frozenset[ModeKind] = frozenset()
        self._capabilities = 0
        self._boot_s = 0.0
        self._texts: collections.deque[tuple[float, int, str]] = collections.deque(maxlen=RECENT_TEXTS)
        self._assembler = _TextAssembler()
        self._last_external_pose_s = -math.inf
        self._firmware: Firmware | None = None
        self.external_poses_sent = 0
        self.external_poses_dropped = 0

    # ------------------------------------------------------------ queries

    @property
    def flavour(self) -> Flavour | None:
        """The autopilot found at connect (``None`` before)."""
        return self._flavour

    @property
    def system_id(self) -> int | None:
        return self._share.system_id if self._share is not None else self.options.system_id

    @property
    def link(self) -> MavlinkLink | None:
        return self._share.link if self._share is not None else None

    @property
    def local_port(self) -> int | None:
        """The local port of the vehicle's link (for ``udpin:HOST:0`` the system's pick); ``None`` before connect."""
        link = self.link
        return link.local_port if link is not None else None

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
        if self._session is None:
            raise NotReady(self.vehicle_id, "parameters: not connected")
        return self._session.params

    @property
    def setpoints_sent(self) -> int:
        """SET_POSITION_TARGET_LOCAL_NED messages sent since the driver was made."""
        return self._stream.sent

    # --------------------------------------------------------------- link

    async def _open(self, timeout_s: float) -> None:
        """Open (or share) the link, wait for the vehicle's heartbeat, set its streams up."""
        options = self.options
        settings = LinkSettings(
            address=self.spec.address,
            gcs_system_id=options.gcs_system_id,
            gcs_component_id=options.gcs_component_id,
            baud=options.baud,
            signing_key=options.signing_key,
            signing_link_id=options.signing_link_id,
            tlog_path=tlog_path(options, self.vehicle_id, self.spec.address, self.context.resources),
        )
        self._first_heartbeat = asyncio.get_running_loop().create_future()
        self._share = LinkShare(self.vehicle_id, link_pool(self.context.resources), options.system_id)
        await self._share.open(settings, self.context.clock, self._on_message, self._on_rival)
        session = self._session = await self._await_heartbeat(self._share, self._first_heartbeat, timeout_s)
        self._boot_s = self.context.clock.now_s()
        self._start_beat()
        await self._configure(session)
        self._refuse_if_rival()

    def _connect_detail(self) -> str:
        flavour = self._flavour.name if self._flavour is not None else "unknown autopilot"
        return f"{flavour} system {self.system_id} on {self.spec.address}"

    async def _await_heartbeat(self, share: LinkShare, first: asyncio.Future[Any], timeout_s: float) -> Session:
        try:
            heartbeat = await wait_for(self.context.clock, asyncio.shield(first), timeout_s)
        except ClockTimeout:
            who = f" (system {share.system_id})" if share.system_id is not None else ""
            raise NoHeartbeat(self.vehicle_id, self.spec.address, who, timeout_s) from None
        system_id = share.system_id
        if system_id is None:
            system_id = int(heartbeat.get_srcSystem())
        if self._flavour is None:
            raise MavlinkConfigError(
                self.vehicle_id,
                f"system {system_id} runs an unsupported autopilot (MAV_AUTOPILOT {heartbeat.autopilot}); PX4 and ArduPilot are supported",
            )
        target = CommandTarget(system_id, self.options.component_id)
        clock, send, options = self.context.clock, self._send, self.options
        return Session(
            share=share,
            system_id=system_id,
            flavour=self._flavour,
            commands=CommandClient(self.vehicle_id, target, clock, send, self._explain, options.ack_timeout_s, options.command_retries),
            params=ParamClient(self.vehicle_id, target, clock, send, self._params_bytewise, options.ack_timeout_s, options.command_retries),
        )

    async def _configure(self, session: Session) -> None:
        """AUTOPILOT_VERSION, telemetry rates and the mission's parameters."""
        commands, flavour = session.commands, session.flavour
        try:
            await commands.run("request AUTOPILOT_VERSION", mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION,))
        except (CommandRejected, CommandTimeout) as error:
            log.info("%s: no AUTOPILOT_VERSION: %s", self.vehicle_id, error)
        if self.options.request_streams:
            attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION if flavour.is_px4 else mavlink.MAVLINK_MSG_ID_ATTITUDE
            estimator = mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS if flavour.is_px4 else mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT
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
            confirmed = await session.params.set(name, value)
            self._command_event("set_parameter", "ok", f"{name} = {confirmed:g}")

    async def _before_close(self) -> None:
        """A vehicle flying in offboard is switched to its own hold mode first (best effort)."""
        session = self._session
        if session is None or self._link_state is not LinkState.CONNECTED or not self._telemetry.armed:
            return
        if self._intent not in (Intent.TRACK, Intent.HOLD, Intent.TAKEOFF):
            return
        flavour = session.flavour
        self._expected_kinds = frozenset({ModeKind.HOLD})
        try:
            await session.commands.run(
                "hold (closing)",
                mavlink.MAV_CMD_DO_SET_MODE,
                flavour.set_mode_params(flavour.hold_custom),
                ack_timeout_s=CLOSE_HOLD_TIMEOUT_S,
                retries=1,
            )
        except (CommandRejected, CommandTimeout) as error:
            log.warning("%s: could not switch to the vehicle's hold mode on close: %s", self.vehicle_id, error)
            return
        self._emit(
            FailsafeTriggered(
                self.context.clock.now_s(), self.vehicle_id, "driver closed while flying: vehicle holds in its own hold mode", action="hold"
            )
        )

    async def _release(self) -> None:
        share, self._share = self._share, None
        self._session = None
        if share is not None:
            await share.release()
        self._stream.stop()

    # ----------------------------------------------------------- commands

    async def arm(self) -> None:
        """Arm on the ground (PX4: in Hold; ArduPilot: in GUIDED); PX4's setpoint stream starts."""
        session = self._session_for("arm")
        if self._intent is Intent.STOPPED:
            self._refuse("arm", "emergency stopped: create a new driver after checking the vehicle")
        if self._telemetry.armed:
            return
        if self._state.flight_state.airborne:
            self._refuse("arm", "the vehicle is in the air")
        self._refuse_if_rival("arm")
        flavour = session.flavour
        try:
            wanted = frozenset({ModeKind.HOLD, ModeKind.OFFBOARD}) if flavour.is_px4 else frozenset({ModeKind.OFFBOARD})
            if self._telemetry.mode.kind not in wanted:
                await self._set_mode("arm", flavour.hold_custom if flavour.is_px4 else flavour.offboard_custom)
            await session.commands.run("arm", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,))
        except DriverError as error:
            self._command_event("arm", type(error).__name__, error.reason)
            raise
        self._telemetry.armed = True
        self._intent = Intent.IDLE
        if flavour.is_px4:
            self._start_stream(Setpoint(position_ned_m=self._here_ned()))
        self._command_event("arm", "ok", "armed")
        self._publish()

    async def takeoff(self, height_m: float, duration_s: float) -> None:
        """Climb ``height_m`` above where the vehicle stands in about ``duration_s``; returns there, holding."""
        positive(height_m, "height_m")
        positive(duration_s, "duration_s")
        session = self._session_for("takeoff")
        if not self._telemetry.armed:
            self._refuse("takeoff", "arm the vehicle on the ground first")
        if self._state.flight_state.airborne:
            self._refuse("takeoff", "already in the air")
        if not self._telemetry.has_position:
            self._refuse("takeoff", "no position from the vehicle yet")
        self._refuse_if_rival("takeoff")
        start_m = self._telemetry.position_m.copy()
        target_m = start_m + np.array([0.0, 0.0, height_m])
        flavour = session.flavour
        self._intent = Intent.TAKEOFF
        self._publish()
        try:
            if flavour.is_px4:
                await self._px4_takeoff(start_m, target_m, duration_s)
            else:
                await self._set_mode("takeoff", flavour.offboard_custom)
                self._expected_kinds = frozenset({ModeKind.OFFBOARD})
                await session.commands.run("takeoff", mavlink.MAV_CMD_NAV_TAKEOFF, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, height_m))
            self._command_event("takeoff", "accepted", f"to {height_m:g} m in {duration_s:g} s")
            await self._wait_for_height(target_m[2], max(2.0 * duration_s, duration_s + 5.0))
        except DriverError as error:
            if self._intent is Intent.TAKEOFF:
                self._intent = Intent.IDLE if not self._state.flight_state.airborne else Intent.HOLD
            self._command_event("takeoff", type(error).__name__, error.reason)
            raise
        position_m = self._telemetry.position_m
        self._start_stream(
            Setpoint(position_ned_m=world_to_local_ned(np.array([position_m[0], position_m[1], target_m[2]]), self._origin_m))
        )
        self._intent = Intent.HOLD
        self._command_event("takeoff", "reached", f"at {position_m[2]:.2f} m")
        self._publish()

    async def _px4_takeoff(self, start_m: np.ndarray, target_m: np.ndarray, duration_s: float) -> None:
        clock = self.context.clock
        if self._stream.setpoint is None:
            self._start_stream(Setpoint(position_ned_m=world_to_local_ned(start_m, self._origin_m)))
        warm_until_s = self._stream.since_s + self.options.offboard_warmup_s
        if clock.now_s() < warm_until_s:
            await clock.sleep_until(warm_until_s)
        session = self._session_for("takeoff")
        now_s = clock.now_s()
        self._stream.setpoint = Setpoint(
            position_ned_m=world_to_local_ned(target_m, self._origin_m),
            ramp_from_ned_m=world_to_local_ned(start_m, self._origin_m),
            ramp_start_s=now_s,
            ramp_duration_s=duration_s,
        )
        self._send_setpoint(now_s)
        await self._set_mode("takeoff", session.flavour.offboard_custom)

    async def _wait_for_height(self, target_z_m: float, timeout_s: float) -> None:
        telemetry = self._telemetry
        await self._wait_until(
            lambda: abs(telemetry.position_m[2] - target_z_m) <= self.options.takeoff_tolerance_m,
            lambda: self._intent is not Intent.TAKEOFF or not telemetry.armed or self._vehicle_failsafe,
            timeout_s,
            "takeoff",
        )

    async def set_velocity(self, v_world_mps: np.ndarray) -> None:
        """Track a world ENU velocity; streamed by the driver until changed or timed out."""
        velocity = finite_vector3(v_world_mps, "v_world_mps")
        session = self._session_for("set_velocity")
        if self._link_state is LinkState.LOST:
            raise LinkLost(self.vehicle_id, f"set_velocity: nothing heard from the vehicle for over {self.link_timeout_s:g} s")
        self._flying_under_control("set_velocity")
        if self._intent not in (Intent.HOLD, Intent.TRACK):
            self._refuse("set_velocity", "only in the air after takeoff")
        started = self._intent is not Intent.TRACK
        self._stream.setpoint = Setpoint(velocity_ned_mps=enu_to_ned(velocity))
        self._last_set_velocity_s = self.context.clock.now_s()
        self._intent = Intent.TRACK
        self._send_setpoint(self._last_set_velocity_s)
        if self._telemetry.mode.kind is not ModeKind.OFFBOARD:
            await self._set_mode("set_velocity", session.flavour.offboard_custom)
        if started:
            self._command_event("set_velocity", "ok", "velocity tracking started")
            self._publish()

    async def hold(self) -> None:
        """Stop and hover where the vehicle is (a position setpoint in offboard / GUIDED)."""
        session = self._session_for("hold")
        self._flying_under_control("hold")
        self._hold_here()
        if self._link_state is LinkState.LOST:
            self._command_event(
                "hold", "queued", "link lost: the hold at the last known position streams on and applies when the link returns"
            )
            self._publish()
            return
        if self._telemetry.mode.kind is not ModeKind.OFFBOARD:
            await self._set_mode("hold", session.flavour.offboard_custom)
        self._command_event("hold", "ok", "holding position")
        self._publish()

    async def land(self) -> None:
        """Land where the vehicle is (on the ground armed: disarm); returns once accepted."""
        session = self._session_for("land")
        if self._intent is Intent.STOPPED:
            self._refuse("land", "the motors are off")
        telemetry = self._telemetry
        if not telemetry.armed:
            self._command_event("land", "ok", "already on the ground, disarmed")
            return
        flavour = session.flavour
        try:
            if not self._state.flight_state.airborne and telemetry.landed_state == LANDED_ON_GROUND:
                await session.commands.run("land (disarm on the ground)", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,))
                self._stream.stop()
                self._intent = Intent.IDLE
                telemetry.armed = False
                self._command_event("land", "ok", "disarmed on the ground")
                self._publish()
                return
            self._expected_kinds = frozenset({ModeKind.LAND})
            if flavour.is_px4:
                await session.commands.run("land", mavlink.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, math.nan, math.nan, math.nan, math.nan))
            else:
                await self._set_mode("land", flavour.land_custom)
        except DriverError as error:
            self._command_event("land", type(error).__name__, error.reason)
            raise self._lost_or(error) from error
        self._intent = Intent.LAND
        self._stream.stop()
        self._vehicle_failsafe = False
        self._command_event("land", "ok", "landing")
        self._publish()

    async def emergency_stop(self) -> None:
        """Cut the motors now: a forced disarm (the vehicle falls)."""
        session = self._session_for("emergency_stop")
        try:
            await session.commands.run("emergency_stop", mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, float(FORCE_DISARM_MAGIC)))
        except DriverError as error:
            self._command_event("emergency_stop", type(error).__name__, error.reason)
            raise self._lost_or(error) from error
        self._intent = Intent.STOPPED
        self._stream.stop()
        self._telemetry.armed = False
        self._command_event("emergency_stop", "ok", "motors off")
        self._publish()

    async def send_external_pose(self, pose: Pose) -> None:
        """Forward a motion-capture pose to the vehicle's estimator (rate-limited)."""
        self._session_for("send_external_pose")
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
        link = self.link
        if link is not None and link.rival is not None:
            results.insert(0, CheckResult(CheckName.CONNECTED, False, self._rival_error().reason))
        return results

    def _on_rival(self, system_id: int, source: tuple[int, int]) -> None:
        self._emit(VehicleMessage(self.context.clock.now_s(), self.vehicle_id, self._rival_error().reason, severity=Severity.CRITICAL))

    def _rival_error(self) -> AnotherGcs:
        return AnotherGcs(self.vehicle_id, self.options.gcs_system_id, self.spec.address)

    def _refuse_if_rival(self, command: str | None = None) -> None:
        link = self.link
        if link is None or link.rival is None:
            return
        error = self._rival_error()
        if command is not None:
            self._command_event(command, type(error).__name__, error.reason)
        raise error

    # ------------------------------------------------------------ helpers

    def _session_for(self, command: str) -> Session:
        """The connected session, or NotReady (closed, not connected)."""
        self._usable(command)
        if self._session is None:
            raise NotReady(self.vehicle_id, f"{command}: not connected")
        return self._session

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
            return LinkLost(
                self.vehicle_id, f"{error.command}: no answer and nothing heard from the vehicle for over {self.link_timeout_s:g} s"
            )
        return error

    async def _set_mode(self, command: str, custom_mode: int) -> None:
        session = self._session_for(command)
        flavour = session.flavour
        self._expected_kinds = frozenset({flavour.decode_mode(custom_mode).kind})
        await session.commands.run(
            f"{command}: switch to {flavour.decode_mode(custom_mode).name}",
            mavlink.MAV_CMD_DO_SET_MODE,
            flavour.set_mode_params(custom_mode),
        )
        self._telemetry.mode = flavour.decode_mode(custom_mode)
        self._vehicle_failsafe = False

    def _hold_here(self) -> None:
        self._stream.setpoint = Setpoint(position_ned_m=self._here_ned())
        self._intent = Intent.HOLD
        self._send_setpoint(self.context.clock.now_s())

    def _here_ned(self) -> np.ndarray:
        return world_to_local_ned(self._telemetry.position_m, self._origin_m)

    def _start_stream(self, setpoint: Setpoint) -> None:
        self._stream.start(setpoint, self.context.clock.now_s())

    def _send(self, message: object) -> None:
        share = self._share
        if share is None or share.link is None:
            raise NotReady(self.vehicle_id, "not connected")
        share.send(message)

    def _params_bytewise(self) -> bool:
        if self._capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE:
            return True
        if self._capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST:
            return False
        return bool(self._flavour and self._flavour.params_bytewise)

    # ------------------------------------------------------------- stream

    def _keepalive(self, now_s: float) -> float:
        """The setpoint stream: the current setpoint whenever one is due."""
        if now_s >= self._stream.next_s - 1e-9:
            self._send_setpoint(now_s, due_s=self._stream.next_s)
        return self._stream.next_s

    def _send_setpoint(self, now_s: float, due_s: float | None = None) -> None:
        link = self.link
        self._stream.send(now_s, self._boot_s, link.send if link is not None and link.is_open else None, due_s)

    def _last_heard_s(self) -> float | None:
        return self._heard_at_s

    def _tracking(self) -> bool:
        return self._intent is Intent.TRACK

    def _interrupted_state(self) -> str:
        return self._telemetry.mode.name or "disarmed"

    # ------------------------------------------------------------ publish

    def _flight_state(self) -> FlightState:
        """The flight state from the vehicle's armed state, mode and landed state, and the driver's intent."""
        telemetry = self._telemetry
        return flight_state(
            armed=telemetry.armed,
            kind=telemetry.mode.kind,
            landed_state=telemetry.landed_state,
            intent=self._intent,
            vehicle_failsafe=self._vehicle_failsafe,
            autopilot_known=self._flavour is not None,
        )

    def _compose_state(self) -> VehicleState:
        now_s = self.context.clock.now_s()
        telemetry = self._telemetry
        share = self._share
        health = share.health() if share is not None else None
        return VehicleState(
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
            link_counters=share.counters() if share is not None and share.link is not None else self._state.link_counters,
            firmware=str(self._firmware) if self._firmware is not None else "",
        )
