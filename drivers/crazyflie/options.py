"""The ``options`` of a ``driver: crazyflie`` vehicle, checked and typed.

Every key is optional; unknown keys are errors, and every error names the
key and what was expected::

    - id: cf1
      driver: crazyflie
      address: radio://0/80/2M/E7E7E7E701    # or udp://127.0.0.1:19850 (SITL), usb://0
      options:
        estimator: kalman                    # auto | complementary | kalman | ukf (stabilizer.estimator)
        controller: pid                      # auto | pid | mellinger | indi | brescianini | lee
        reset_estimator: true                # kalman.resetEstimation after connecting
        stream_rate_hz: 20                   # setpoint keepalive, >= 4 (the firmware levels out after 0.5 s)
        external_pose: pose                  # pose | position | off: how mocap poses are forwarded
        parameters: {locSrv.extPosStdDev: 0.005}
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drivers.crazyflie.errors import CrazyflieConfigError
from drivers.options import boolean, choice, number, parameter_values
from drivers.options import parse_options as parse_checked

ESTIMATORS = {"auto": 0, "complementary": 1, "kalman": 2, "ukf": 3}
CONTROLLERS = {"auto": 0, "pid": 1, "mellinger": 2, "indi": 3, "brescianini": 4, "lee": 5}
EXTERNAL_POSE_MODES = ("pose", "position", "off")
DEFAULT_TOC_CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "flysafe" / "cflib-toc"

_RADIO = re.compile(r"^radio://\d+/\d{1,3}(/(250K|1M|2M))?(/[0-9A-Fa-f]{10})?(\?.*)?$")
_UDP = re.compile(r"^udp://(?P<host>[^:/]+):(?P<port>\d{1,5})$")
_RADIO_PARTS = re.compile(r"^radio://(?P<dongle>\d+)/(?P<channel>\d{1,3})(/(?P<rate>250K|1M|2M))?(/(?P<address>[0-9A-Fa-f]{10}))?(\?.*)?$")
_DEFAULT_RADIO_RATE = "2M"  # cflib's defaults for a radio URI without them
_DEFAULT_RADIO_ADDRESS = "E7E7E7E7E7"
_USB = re.compile(r"^usb://\d+$")
_PARAMETER_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*\.[A-Za-z_][A-Za-z0-9_]*$")


@dataclass(frozen=True)
class CrazyflieOptions:
    stream_rate_hz: float = 20.0
    setpoint_timeout_s: float = 1.0
    link_timeout_s: float = 1.0
    telemetry_rate_hz: float = 20.0
    status_rate_hz: float = 10.0
    estimator: int | None = None
    controller: int | None = None
    reset_estimator: bool = False
    parameters: Mapping[str, float] = field(default_factory=dict)
    external_pose: str = "pose"
    external_pose_rate_hz: float = 50.0
    toc_cache_dir: Path | None = DEFAULT_TOC_CACHE
    takeoff_tolerance_m: float = 0.1
    landing_speed_mps: float = 0.3
    handover_ms: int = 200
    command_timeout_s: float = 1.0
    reconnect: bool = True
    reconnect_interval_s: float = 1.0


def parse_options(vehicle_id: str, address: str, options: Mapping[str, Any]) -> CrazyflieOptions:
    """Check ``address`` and ``options``; raise :class:`CrazyflieConfigError` listing every bad key, one per line."""
    checkers = {
        "stream_rate_hz": lambda v: number(v, 4.0, 100.0),
        "setpoint_timeout_s": lambda v: number(v, 0.05, 60.0),
        "link_timeout_s": lambda v: number(v, 0.2, 60.0),
        "telemetry_rate_hz": lambda v: number(v, 1.0, 100.0),
        "status_rate_hz": lambda v: number(v, 1.0, 100.0),
        "estimator": lambda v: _named(v, ESTIMATORS),
        "controller": lambda v: _named(v, CONTROLLERS),
        "reset_estimator": boolean,
        "parameters": _parameters,
        "external_pose": lambda v: choice(v, EXTERNAL_POSE_MODES),
        "external_pose_rate_hz": lambda v: number(v, 0.5, 200.0),
        "toc_cache_dir": _cache_dir,
        "takeoff_tolerance_m": lambda v: number(v, 0.01, 1.0),
        "landing_speed_mps": lambda v: number(v, 0.05, 2.0),
        "handover_ms": lambda v: int(number(v, 0.0, 1500.0)),
        "command_timeout_s": lambda v: number(v, 0.05, 30.0),
        "reconnect": boolean,
        "reconnect_interval_s": lambda v: number(v, 0.1, 60.0),
    }
    return parse_checked(vehicle_id, options, CrazyflieOptions, checkers, CrazyflieConfigError, address_problems(vehicle_id, address))


def address_problems(vehicle_id: str, address: str) -> list[str]:
    """What is wrong with ``address`` (at most one line), for :func:`parse_options` to report with the options."""
    try:
        check_address(vehicle_id, address)
    except CrazyflieConfigError as error:
        return [error.reason]
    return []


def check_address(vehicle_id: str, address: str) -> None:
    """A cflib URI: ``radio://<dongle>/<channel>[/<rate>][/<address>]``, ``udp://HOST:PORT`` or ``usb://N``."""
    if not isinstance(address, str) or not address.strip():
        raise CrazyflieConfigError(vehicle_id, "address: a cflib URI is required, e.g. radio://0/80/2M/E7E7E7E701 or udp://127.0.0.1:19850")
    udp = _UDP.match(address)
    if udp:
        if not 0 < int(udp["port"]) < 65536:
            raise CrazyflieConfigError(vehicle_id, f"address: {address!r} needs a port in 1..65535")
        return
    if _RADIO.match(address) or _USB.match(address):
        if _RADIO.match(address):
            channel = int(address.split("/")[3])
            if channel > 125:
                raise CrazyflieConfigError(vehicle_id, f"address: radio channel {channel} of {address!r} must be within 0..125")
        return
    raise CrazyflieConfigError(
        vehicle_id, f"address: {address!r} is not a cflib URI (radio://0/80/2M/E7E7E7E701, udp://HOST:PORT or usb://0)"
    )


def _named(value: Any, names: Mapping[str, int]) -> int | None:
    if value is None:
        return None
    if isinstance(value, str) and value in names:
        return names[value]
    raise TypeError(f"expected one of {', '.join(names)}, got {value!r}")


def _parameters(value: Any) -> dict[str, float]:
    return parameter_values(value, lambda name: _PARAMETER_NAME.match(name) is not None, "group.name")


def _cache_dir(value: Any) -> Path | None:
    if value is None or value is False:
        return None
    if isinstance(value, str) and value.strip():
        return Path(value).expanduser()
    raise TypeError(f"expected a directory path, or false for no TOC cache, got {value!r}")


# --------------------------------------------------------------------------- several vehicles


def crazyflie_at(address: str) -> str:
    """Which Crazyflie a URI reaches: a radio URI is its channel, data rate and address
    (cflib's defaults filled in, whichever dongle sends), a UDP URI its host and port."""
    text = address.strip()
    radio = _RADIO_PARTS.match(text)
    if radio:
        rate = radio["rate"] or _DEFAULT_RADIO_RATE
        radio_address = (radio["address"] or _DEFAULT_RADIO_ADDRESS).upper()
        return f"radio channel {int(radio['channel'])}, {rate}, address {radio_address}"
    udp = _UDP.match(text)
    if udp:
        host = "127.0.0.1" if udp["host"].lower() == "localhost" else udp["host"]
        return f"udp {host}:{int(udp['port'])}"
    return text.lower()


def fleet_problems(vehicles: Sequence[tuple[int, str, str]]) -> list[str]:
    """Two vehicles of one mission on one Crazyflie, each line naming ``vehicles[i].address``.

    ``vehicles`` holds (index in the file, vehicle id, address); addresses
    the vehicle's own check refuses are left to it.
    """
    problems: list[str] = []
    first_at: dict[str, tuple[int, str, str]] = {}
    for index, vehicle_id, address in vehicles:
        if address_problems(vehicle_id, address):
            continue
        target = crazyflie_at(address)
        first_index, first_id, first_address = first_at.setdefault(target, (index, vehicle_id, address))
        if first_index != index:
            same = "is also the address of" if address == first_address else f"reaches the same Crazyflie ({target}) as"
            problems.append(
                f"vehicles[{index}].address: {address!r} {same} vehicles[{first_index}] ({first_id}), {first_address!r}: two vehicles would fly one Crazyflie"
            )
    return problems
