"""What the MAVLink driver is doing, and the flight state it makes with the vehicle's telemetry.

:func:`flight_state` is pure: the vehicle's armed state, mode kind and
landed state, the driver's intent and whether the vehicle's own failsafe
has taken over in, a :class:`~drivers.state.FlightState` out.
"""

from __future__ import annotations

import enum

from drivers.mavlink.flavours import ModeKind
from drivers.mavlink.telemetry import LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, LANDED_UNDEFINED
from drivers.state import FlightState


class Intent(enum.Enum):
    """What the driver is making the vehicle do."""

    IDLE = "idle"
    TAKEOFF = "takeoff"
    TRACK = "track"
    HOLD = "hold"
    LAND = "land"
    STOPPED = "stopped"


CONTROLLING = (Intent.TAKEOFF, Intent.TRACK, Intent.HOLD, Intent.LAND)
"""The intents in which the vehicle flies in a mode the driver put it in."""


def flight_state(
    *, armed: bool, kind: ModeKind, landed_state: int, intent: Intent, vehicle_failsafe: bool, autopilot_known: bool
) -> FlightState:
    """The flight state from the vehicle's armed state, mode kind and landed state, and the driver's intent.

    ``autopilot_known``: a heartbeat named a supported autopilot (before that a
    disarmed vehicle is UNKNOWN, not LANDED).
    """
    if intent is Intent.STOPPED and not armed:
        return FlightState.STOPPED
    if not armed:
        return FlightState.LANDED if autopilot_known else FlightState.UNKNOWN
    if kind is ModeKind.LAND:
        return FlightState.LANDING
    if vehicle_failsafe:
        return FlightState.FAILSAFE
    if intent is Intent.TAKEOFF:
        return FlightState.TAKING_OFF
    if landed_state == LANDED_ON_GROUND or (landed_state == LANDED_UNDEFINED and intent is Intent.IDLE):
        return FlightState.ARMED
    if landed_state == LANDED_LANDING:
        return FlightState.LANDING
    if kind is ModeKind.OFFBOARD:
        return FlightState.FLYING if intent is Intent.TRACK else FlightState.HOLDING
    if kind is ModeKind.HOLD:
        return FlightState.HOLDING
    if kind is ModeKind.TAKEOFF or landed_state == LANDED_TAKEOFF:
        return FlightState.TAKING_OFF
    return FlightState.FAILSAFE
