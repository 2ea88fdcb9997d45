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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from drivers.mavlink.errors import MavlinkConfigError
from drivers.options import Checker, boolean, checked_values, choice, integer, number, parameter_values, vector3
from drivers.options import parse_options as parse_checked

EXTERNAL_POSE_MESSAGES = ("vision_position_estimate", "att_pos_mocap", "off")
_ADDRESS_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:", "serial:", "/dev/", "com")
_LISTENING_UDP = ("udpin:", "udp:")  # pymavlink listens on these (and may be given port 0)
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
    """Check ``address`` and ``options``; raise :class:`MavlinkConfigError` listing every bad key, one per line."""
    return parse_checked(vehicle_id, options, MavlinkOptions, _CHECKERS, MavlinkConfigError, address_problems(vehicle_id, address))


def address_problems(vehicle_id: str, address: str) -> list[str]:
    """What is wrong with ``address`` (at most one line), for :func:`parse_options` to report with the options."""
    try:
        check_address(vehicle_id, address)
    except MavlinkConfigError as error:
        return [error.reason]
    return []


def check_address(vehicle_id: str, address: str) -> None:
    if not isinstance(address, str) or not address.strip():
        raise MavlinkConfigError(vehicle_id, "address: a pymavlink connection string is required, e.g. udpin:127.0.0.1:14540")
    lowered = address.lower()
    if not lowered.startswith(_ADDRESS_PREFIXES):
        raise MavlinkConfigError(
            vehicle_id,
            f"address: {address!r} is not a connection string (udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT or a serial device)",
        )
    if lowered.startswith(("udp", "tcp")):
        host_port = address.split(":", 1)[1]
        host, _, port = host_port.rpartition(":")
        if host and port == "0" and lowered.startswith(_LISTENING_UDP):
            return  # a port the system picks (MavlinkLink.local_port tells which)
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            zero = " (or 0 for a port the system picks)" if lowered.startswith(_LISTENING_UDP) else ""
            raise MavlinkConfigError(vehicle_id, f"address: {address!r} needs HOST:PORT with a port in 1..65535{zero}")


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


_CHECKERS: dict[str, Checker] = {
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


# --------------------------------------------------------------------------- several vehicles


_SHARED_LINK_SETTINGS = ("gcs_system_id", "gcs_component_id", "baud", "signing_key", "signing_link_id")


def endpoint(address: str) -> str:
    """The endpoint a connection string opens: ``udp:`` is ``udpin:``, ``localhost`` is
    127.0.0.1, and a ``udpin:`` is its port (one port binds once, whatever the host)."""
    text = address.strip()
    kind, _, rest = text.partition(":")
    kind = kind.lower()
    if kind in ("udp", "udpin", "udpout", "udpbcast", "tcp", "tcpin"):
        host, _, port = rest.rpartition(":")
        host = "127.0.0.1" if host.lower() == "localhost" else host
        kind = "udpin" if kind == "udp" else kind
        return f"udpin:*:{port}" if kind == "udpin" else f"{kind}:{host}:{port}"
    return text


def fleet_problems(vehicles: Sequence[tuple[int, str, str, Mapping[str, Any]]]) -> list[str]:
    """Clashes between the MAVLink vehicles of one mission, each line naming ``vehicles[i].<key>``.

    ``vehicles`` holds (index in the file, vehicle id, address, options).
    Vehicles on one endpoint share one link: they must write the address
    alike, agree on the link's settings, and not both name one system id
    (two vehicles would fly one; ``system_id`` left out takes the first
    system heard that no other vehicle drives, so it never clashes).
    """
    problems: list[str] = []
    first_on: dict[str, tuple[int, str, str, MavlinkOptions]] = {}
    system_owner: dict[tuple[str, int], tuple[int, str]] = {}
    for index, vehicle_id, address, raw_options in vehicles:
        if address_problems(vehicle_id, address) or not isinstance(raw_options, Mapping):
            continue  # the vehicle's own check reports it
        good, _bad = checked_values(raw_options, MavlinkOptions, _CHECKERS)  # bad keys: the vehicle's own check reports them
        options = MavlinkOptions(**good)
        key = endpoint(address)
        first = first_on.setdefault(key, (index, vehicle_id, address, options))
        if first[0] != index:
            first_index, first_id, first_address, first_options = first
            if address != first_address:
                problems.append(
                    f"vehicles[{index}].address: {address!r} opens the same endpoint as vehicles[{first_index}] ({first_id})'s "
                    f"{first_address!r}: write it the same way, so the vehicles share one link"
                )
            for name in _SHARED_LINK_SETTINGS:
                mine, theirs = getattr(options, name), getattr(first_options, name)
                if mine != theirs:
                    shown = "differs" if name == "signing_key" else f"is {mine!r} here, {theirs!r} there"
                    problems.append(
                        f"vehicles[{index}].options.{name}: vehicles sharing {first_address} share one link and must agree on {name} "
                        f"(it {shown}, vehicles[{first_index}] ({first_id}))"
                    )
        if options.system_id is not None:
            owner = system_owner.setdefault((key, options.system_id), (index, vehicle_id))
            if owner[0] != index:
                problems.append(
                    f"vehicles[{index}].options.system_id: system {options.system_id} on {address} is already flown by "
                    f"vehicles[{owner[0]}] ({owner[1]}): give each vehicle on one link its own system id"
                )
    return problems
