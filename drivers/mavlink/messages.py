"""The MAVLink driver's receiving side: every message of the vehicle's autopilot, handled.

:class:`MessageHandling` is the part of :class:`~drivers.mavlink.driver.MavlinkDriver`
that turns messages into telemetry (:mod:`drivers.mavlink.telemetry`), the
firmware, acknowledgements for the command and parameter clients, vehicle
messages (STATUSTEXT, long ones joined from their chunks) and the vehicle's
own failsafe (a mode change the driver did not ask for while flying).
"""

from __future__ import annotations

import abc
import asyncio
import collections
import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from drivers.base import Driver
from drivers.events import FailsafeTriggered, Severity, VehicleMessage
from drivers.mavlink.dialect import GCS_TYPE, mavlink
from drivers.mavlink.flavours import Flavour, ModeKind, flavour_of
from drivers.mavlink.flight_state import CONTROLLING, Intent
from drivers.mavlink.options import MavlinkOptions
from drivers.mavlink.readiness import Firmware
from drivers.mavlink.session import Session
from drivers.mavlink.telemetry import Telemetry
from drivers.state import FlightState

log = logging.getLogger(__name__)

STATUSTEXT_CHUNK = 50
RECENT_TEXTS = 32


class _TextAssembler:
    """Joins the chunks of a long STATUSTEXT (MAVLink 2 ``id`` / ``chunk_seq``)."""

    def __init__(self) -> None:
        self._parts: dict[int, list[str]] = {}

    def add(self, message: Any) -> str | None:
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


class MessageHandling(Driver, abc.ABC):
    """Handles the vehicle's messages; the driver owns the attributes declared here."""

    options: MavlinkOptions
    _telemetry: Telemetry
    _flavour: Flavour | None
    _first_heartbeat: asyncio.Future[Any] | None
    _session: Session | None
    _intent: Intent
    _expected_kinds: frozenset[ModeKind]
    _vehicle_failsafe: bool
    _capabilities: int
    _firmware: Firmware | None
    _origin_m: np.ndarray
    _heard_at_s: float
    _texts: collections.deque[tuple[float, int, str]]
    _assembler: _TextAssembler

    @abc.abstractmethod
    def _flight_state(self) -> FlightState:
        """The flight state now (the driver's)."""

    def _explain(self, since_s: float) -> str:
        """The vehicle's warnings since ``since_s``, joined (why a command failed, why a failsafe)."""
        texts = [text for time_s, severity, text in self._texts if time_s >= since_s - 0.1 and severity <= mavlink.MAV_SEVERITY_WARNING]
        return "; ".join(texts)

    def _on_message(self, message: Any) -> None:
        kind = message.get_type()
        self._telemetry.count(kind)
        if message.get_srcComponent() != self.options.component_id:
            if kind == "STATUSTEXT":
                self._on_statustext(message)
            return
        if kind != "HEARTBEAT" or message.type != GCS_TYPE:
            self._heard_at_s = self.context.clock.now_s()
            self._heard()
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, message)

    def _on_heartbeat(self, message: Any) -> None:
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
        controlling = self._intent in CONTROLLING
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

    def _on_local_position(self, message: Any) -> None:
        self._telemetry.local_position(message, self._origin_m, self.context.clock.now_s())
        self._publish()

    def _on_attitude_quaternion(self, message: Any) -> None:
        self._telemetry.attitude_quaternion(message)

    def _on_attitude(self, message: Any) -> None:
        self._telemetry.attitude(message)

    def _on_sys_status(self, message: Any) -> None:
        self._telemetry.sys_status(message)

    def _on_battery_status(self, message: Any) -> None:
        self._telemetry.battery_status(message)

    def _on_extended_sys_state(self, message: Any) -> None:
        previous = self._telemetry.landed_state
        self._telemetry.landed_state = message.landed_state
        if message.landed_state != previous and self._flight_state() is not self._state.flight_state:
            self._publish()

    def _on_home_position(self, message: Any) -> None:
        self._telemetry.home_position(message, self._origin_m)

    def _on_autopilot_version(self, message: Any) -> None:
        self._capabilities = int(message.capabilities)
        if self._flavour is not None:
            self._firmware = Firmware.of(self._flavour, message.flight_sw_version)
            self._publish()

    def _on_estimator_status(self, message: Any) -> None:
        self._telemetry.estimator(message, self.context.clock.now_s())

    def _on_command_ack(self, message: Any) -> None:
        if self._session is not None:
            self._session.commands.on_ack(message)

    def _on_param_value(self, message: Any) -> None:
        if self._session is not None:
            self._session.params.on_param_value(message)

    def _on_statustext(self, message: Any) -> None:
        text = self._assembler.add(message)
        if text is None:
            return
        now_s = self.context.clock.now_s()
        severity = int(message.severity)
        self._texts.append((now_s, severity, text))
        self._emit(VehicleMessage(now_s, self.vehicle_id, text, severity=Severity(min(max(severity, 0), 7))))


_HANDLERS: dict[str, Callable[[MessageHandling, Any], None]] = {
    "HEARTBEAT": MessageHandling._on_heartbeat,
    "LOCAL_POSITION_NED": MessageHandling._on_local_position,
    "ATTITUDE_QUATERNION": MessageHandling._on_attitude_quaternion,
    "ATTITUDE": MessageHandling._on_attitude,
    "SYS_STATUS": MessageHandling._on_sys_status,
    "BATTERY_STATUS": MessageHandling._on_battery_status,
    "EXTENDED_SYS_STATE": MessageHandling._on_extended_sys_state,
    "HOME_POSITION": MessageHandling._on_home_position,
    "AUTOPILOT_VERSION": MessageHandling._on_autopilot_version,
    "ESTIMATOR_STATUS": MessageHandling._on_estimator_status,
    "EKF_STATUS_REPORT": MessageHandling._on_estimator_status,
    "COMMAND_ACK": MessageHandling._on_command_ack,
    "PARAM_VALUE": MessageHandling._on_param_value,
    "STATUSTEXT": MessageHandling._on_statustext,
}


def _text(raw: object) -> str:
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("utf-8", "replace")
    return str(raw).split("\0", 1)[0]
