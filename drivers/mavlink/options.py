"""The ``options`` of a ``driver: mavlink`` vehicle, checked and typed.

Every key is optional; unknown keys are errors, and every error names the
key and what was expected::

    - id: mav1
      driver: mavlink
      address: udpin:127.0.0.1:14540       # as pymavlink takes it: udpin / udpout / tcp / serial
      options:
        system_id: 1                       # the vehicle's MAVLink system id (default: the first heard)
        stream_rate_hz: 20                 # setpoint stream rate, >= 10
        link_timeout_s: 3.0                # no heartbeat for this long: link lost
        signing_key: "5b6f...e1"           # 64 hex digits, or a passphrase (its SHA-256)
"""

from __future__ import annotations

import hashlib
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from drivers.mavlink.errors import MavlinkConfigError
from drivers.options import boolean, choice, integer, number, parameter_values, vector3
from drivers.options import parse_options as parse_checked

EXTERNAL_POSE_MESSAGES = ("vision_position_estimate", "att_pos_mocap", "off")
_ADDRESS_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:", "serial:", "/dev/", "com")
_HEX_KEY = re.compile(r"^[0-9a-fA-F]{64}$")


@dataclass(frozen=True)
class MavlinkOptions:
    system_id: int | None = None
    component_id: int = 1
    gcs_system_id: int = 255
    gcs_component_id: int = 190
    baud: int = 57600
    stream_rate_hz: float = 20.0
    setpoint_timeout_s: float = 1.0
    link_timeout_s: float = 3.0
    ack_timeout_s: float = 0.5
    command_retries: int = 3
    telemetry_rate_hz: float = 30.0
    attitude_rate_hz: float = 10.0
    request_streams: bool = True
    local_origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    external_pose: str = "vision_position_estimate"
    external_pose_rate_hz: float = 50.0
    signing_key: bytes | None = None
    signing_link_id: int | None = None
    tlog: bool | str = True
    parameters: Mapping[str, float] = field(default_factory=dict)
    takeoff_tolerance_m: float = 0.1
    offboard_warmup_s: float = 1.2



def parse_options(vehicle_id: str, address: str, options: Mapping[str, Any]) -> MavlinkOptions:
    """Check ``address`` and ``options``; raise :class:`MavlinkConfigError` naming the first bad key."""
    check_address(vehicle_id, address)
    checkers = {
        "system_id": lambda v: None if v in (None, "auto") else integer(v, 1, 255),
        "component_id": lambda v: integer(v, 1, 255),
        "gcs_system_id": lambda v: integer(v, 1, 255),
        "gcs_component_id": lambda v: integer(v, 1, 255),
        "baud": lambda v: integer(v, 1200, 10_000_000),
        "stream_rate_hz": lambda v: number(v, 10.0, 200.0),
        "setpoint_timeout_s": lambda v: number(v, 0.05, 60.0),
        "link_timeout_s": lambda v: number(v, 0.2, 600.0),
        "ack_timeout_s": lambda v: number(v, 0.01, 30.0),
        "command_retries": lambda v: integer(v, 0, 20),
        "telemetry_rate_hz": lambda v: number(v, 0.1, 500.0),
        "attitude_rate_hz": lambda v: number(v, 0.1, 500.0),
        "request_streams": boolean,
        "local_origin_m": vector3,
        "external_pose": lambda v: choice(v, EXTERNAL_POSE_MESSAGES),
        "external_pose_rate_hz": lambda v: number(v, 0.1, 1000.0),
        "signing_key": _signing_key,
        "signing_link_id": lambda v: None if v is None else integer(v, 0, 255),
        "tlog": _tlog,
        "parameters": _parameters,
        "takeoff_tolerance_m": lambda v: number(v, 0.01, 5.0),
        "offboard_warmup_s": lambda v: number(v, 0.0, 30.0),
    }
    return parse_checked(vehicle_id, options, MavlinkOptions, checkers, MavlinkConfigError)


def check_address(vehicle_id: str, address: str) -> None:
    if not isinstance(address, str) or not address.strip():
        raise MavlinkConfigError(vehicle_id, "address: a pymavlink connection string is required, e.g. udpin:127.0.0.1:14540")
    lowered = address.lower()
    if not lowered.startswith(_ADDRESS_PREFIXES):
        raise MavlinkConfigError(vehicle_id, f"address: {address!r} is not a connection string (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device)")
    if lowered.startswith(("udp", "tcp")):
        host_port = address.split(":", 1)[1]
        host, _, port = host_port.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise MavlinkConfigError(vehicle_id, f"address: {address!r} needs HOST:PORT with a port in 1..65535")


def _signing_key(value: Any) -> bytes | None:
    """64 hex digits are the key itself; any other text is a passphrase, hashed with SHA-256 (as MAVProxy does)."""
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        raise TypeError("expected 64 hex digits or a passphrase")
    if _HEX_KEY.match(value):
        return bytes.fromhex(value)
    return hashlib.sha256(value.encode("utf-8")).digest()


def _tlog(value: Any) -> bool | str:
    if isinstance(value, bool):
        return value
    if isinstance(value, str) and value.strip():
        return value
    raise TypeError(f"expected true, false or a file path, got {value!r}")


def _parameters(value: Any) -> dict[str, float]:
    return parameter_values(value, lambda name: 0 < len(name) <= 16, "1..16 characters")
