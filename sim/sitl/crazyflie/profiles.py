"""The firmware builds a SITL Crazyflie can imitate, by release name.

The CRTP protocol version of each release is ``CRTP_PROTOCOL_VERSION`` in
crazyflie-firmware's ``src/modules/interface/crtp.h`` at that tag:

====================  ========  ===================================================
release               protocol  what changed for a client
====================  ========  ===================================================
2023.11               7         arming on the platform port; brushed 2.x auto-arm
2024.10               8
2025.02               9         new generic setpoint types (cflib warns below 9)
2025.09 .. 2025.12.1  10
2026.04, 2026.08      12        the supervisor port (9): arming, emergency stop,
                                state bitfield (cflib's ``Supervisor`` needs 12)
====================  ========  ===================================================

:data:`CURRENT` is the latest release (2026.08), built with
``CONFIG_MOTORS_REQUIRE_ARMING`` (motors run only after an arming request
on the supervisor port, as on a Crazyflie 2.1 Brushless). :data:`LEGACY` is
the older build earlier FlySafe versions imitated (protocol 7, a brushed
Crazyflie 2.1 that arms itself); it is also known by the name ``2024.2``
they gave it, although no crazyflie-firmware tag has that name.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.errors import SimConfigError

SUPERVISOR_PORT_PROTOCOL = 12
"""From this CRTP protocol version on the firmware serves the supervisor port (arming, stop, bitfield)."""


@dataclass(frozen=True)
class FirmwareProfile:
    """One firmware build: its release tag, CRTP protocol version, arming, device type."""

    release: str
    protocol_version: int
    require_arming: bool
    device_type: str

    @property
    def has_supervisor_port(self) -> bool:
        return self.protocol_version >= SUPERVISOR_PORT_PROTOCOL


CURRENT = FirmwareProfile("2026.08", 12, require_arming=True, device_type="Crazyflie 2.1 Brushless")
LEGACY = FirmwareProfile("2023.11", 7, require_arming=False, device_type="Crazyflie 2.1")

PROFILES: dict[str, FirmwareProfile] = {
    CURRENT.release: CURRENT,
    LEGACY.release: LEGACY,
    "2024.2": LEGACY,  # the name earlier FlySafe versions used for the protocol-7 build
    "current": CURRENT,
    "legacy": LEGACY,
}


def firmware_profile(name: str) -> FirmwareProfile:
    """The profile named ``name`` (a release such as ``2026.08``, or ``current`` / ``legacy``)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise SimConfigError(f"firmware {name!r}: expected one of {', '.join(PROFILES)}") from None
