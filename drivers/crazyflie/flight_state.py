"""What the Crazyflie driver is doing, the supervisor's bits, and the flight state they make.

:func:`flight_state` is pure: the ``supervisor.info`` bitfield (``None``
before the first status sample) and the driver's intent in, a
:class:`~drivers.state.FlightState` out.
"""

from __future__ import annotations

import enum

from drivers.state import FlightState

# supervisor.info bits (crazyflie-firmware supervisor.c)
CAN_BE_ARMED = 1 << 0
IS_ARMED = 1 << 1
AUTO_ARMED = 1 << 2
IS_FLYING = 1 << 4
IS_TUMBLED = 1 << 5
IS_LOCKED = 1 << 6


class Intent(enum.Enum):
    """What the driver is making the vehicle do."""

    IDLE = "idle"
    TAKEOFF = "takeoff"
    HOVER = "hover"  # the high-level commander hovers it (after take-off)
    TRACK = "track"  # streaming velocity setpoints
    HOLD = "hold"  # streaming hover setpoints
    LAND = "land"
    STOPPED = "stopped"


STREAMED = (Intent.TRACK, Intent.HOLD)
IN_THE_AIR = (Intent.TAKEOFF, Intent.HOVER, Intent.TRACK, Intent.HOLD)

_FLYING_STATES = {
    Intent.TAKEOFF: FlightState.TAKING_OFF,
    Intent.TRACK: FlightState.FLYING,
    Intent.LAND: FlightState.LANDING,
}


def flight_state(bits: int | None, intent: Intent) -> FlightState:
    """The flight state from ``supervisor.info`` and the driver's intent."""
    if bits is None:
        return FlightState.UNKNOWN
    if bits & IS_LOCKED or intent is Intent.STOPPED:
        return FlightState.STOPPED
    if bits & IS_FLYING:
        return _FLYING_STATES.get(intent, FlightState.HOLDING)
    if intent is Intent.TAKEOFF:
        return FlightState.TAKING_OFF
    if bits & IS_ARMED:
        return FlightState.ARMED
    return FlightState.LANDED
