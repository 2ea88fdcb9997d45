"""cflib's reasons a connection failed, as one-line typed errors naming the vehicle and what to check.

cflib reports a failed connection with a message that often carries a
whole traceback (``Couldn't load link driver: Cannot find a Crazyradio
Dongle`` and the stack). :func:`connect_failure` keeps the reason, drops
the rest, and says what to check.
"""

from __future__ import annotations

import re

from drivers.crazyflie.errors import NoLinkDriver, RadioNotFound, VehicleUnreachable
from drivers.errors import LinkLost

_RADIO_URI = re.compile(r"^radio://(?P<dongle>\d+)/(?P<channel>\d+)(/(?P<rate>\w+))?(/(?P<address>[0-9A-Fa-f]{10}))?")


def first_line(message: str) -> str:
    """The reason in cflib's message, without its traceback: the first non-empty line."""
    for line in str(message).splitlines():
        line = line.strip()
        if line:
            return line.removeprefix("Couldn't load link driver:").strip()
    return "no reason given"


def radio_hint(uri: str) -> str:
    """What to check of a radio vehicle that does not answer: power, channel, address."""
    radio = _RADIO_URI.match(uri)
    if radio is None:
        return "is it switched on and in reach?"
    address = radio["address"] or "E7E7E7E7E7"
    return f"is it switched on, on channel {int(radio['channel'])} with address {address.upper()}, and in reach?"


def connect_failure(vehicle_id: str, uri: str, message: str) -> LinkLost:
    """The typed one-line error for cflib's ``connection_failed`` / ``connection_lost`` message."""
    reason = first_line(message)
    lowered = reason.lower()
    if "cannot find a crazyradio" in lowered or "cannot find crazyradio" in lowered or "cannot find radio with serial" in lowered:
        return RadioNotFound(vehicle_id, f"no Crazyradio found for {uri} (is the dongle plugged in?)")
    if "access denied" in lowered or "insufficient permissions" in lowered:
        return RadioNotFound(
            vehicle_id, f"cannot open the Crazyradio for {uri}: permission denied (are the udev rules for the dongle installed?)"
        )
    if "no driver found or malformed uri" in lowered:
        return NoLinkDriver(
            vehicle_id, f"cflib cannot open {uri}: no link driver for that URI (radio://0/80/2M/E7E7E7E701, udp://HOST:PORT or usb://0)"
        )
    if lowered.startswith("could not open usb"):
        return VehicleUnreachable(vehicle_id, f"no Crazyflie found on {uri} (is it plugged in by USB and switched on?)")
    if "too many packets lost" in lowered:
        return VehicleUnreachable(vehicle_id, f"no answer from {uri} ({radio_hint(uri)})")
    return LinkLost(vehicle_id, f"connection to {uri} failed: {reason}")


def unreachable(vehicle_id: str, uri: str, timeout_s: float) -> VehicleUnreachable:
    """The connection sequence did not finish in time: the vehicle never (fully) answered."""
    hint = radio_hint(uri) if uri.startswith("radio://") else "is its SITL or link running?"
    return VehicleUnreachable(vehicle_id, f"no answer from {uri} within {timeout_s:g} s ({hint})", timeout_s)
