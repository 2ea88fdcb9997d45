"""The flight-state derivations of the three drivers, as tables: pure functions, no link."""

from __future__ import annotations

import pytest

from drivers.crazyflie.flight_state import AUTO_ARMED, CAN_BE_ARMED, IS_ARMED, IS_FLYING, IS_LOCKED, IS_TUMBLED
from drivers.crazyflie.flight_state import Intent as CfIntent
from drivers.crazyflie.flight_state import flight_state as crazyflie_flight_state
from drivers.mavlink.flavours import ModeKind
from drivers.mavlink.flight_state import Intent as MavIntent
from drivers.mavlink.flight_state import flight_state as mavlink_flight_state
from drivers.mavlink.telemetry import LANDED_IN_AIR, LANDED_LANDING, LANDED_ON_GROUND, LANDED_TAKEOFF, LANDED_UNDEFINED
from drivers.sim import flight_state as sim_flight_state
from drivers.state import FlightState
from sim.modes import VehicleMode

F = FlightState


@pytest.mark.parametrize(
    ("mode", "expected"),
    [
        (VehicleMode.IDLE, F.LANDED),
        (VehicleMode.ARMED, F.ARMED),
        (VehicleMode.TAKING_OFF, F.TAKING_OFF),
        (VehicleMode.VELOCITY, F.FLYING),
        (VehicleMode.HOLD, F.HOLDING),
        (VehicleMode.LANDING, F.LANDING),
        (VehicleMode.FALLING, F.STOPPED),
        (VehicleMode.STOPPED, F.STOPPED),
    ],
)
def test_sim_flight_state(mode: VehicleMode, expected: FlightState) -> None:
    assert sim_flight_state(mode) is expected


def test_every_sim_mode_has_a_flight_state() -> None:
    assert {sim_flight_state(mode) for mode in VehicleMode} <= set(FlightState)


@pytest.mark.parametrize(
    ("bits", "intent", "expected"),
    [
        (None, CfIntent.IDLE, F.UNKNOWN),
        (None, CfIntent.TRACK, F.UNKNOWN),
        (CAN_BE_ARMED, CfIntent.IDLE, F.LANDED),
        (0, CfIntent.IDLE, F.LANDED),
        (CAN_BE_ARMED | IS_ARMED, CfIntent.IDLE, F.ARMED),
        (IS_ARMED | AUTO_ARMED, CfIntent.IDLE, F.ARMED),
        (IS_ARMED, CfIntent.TAKEOFF, F.TAKING_OFF),
        (0, CfIntent.TAKEOFF, F.TAKING_OFF),  # the take-off was sent, the supervisor not yet flying
        (IS_ARMED | IS_FLYING, CfIntent.TAKEOFF, F.TAKING_OFF),
        (IS_ARMED | IS_FLYING, CfIntent.HOVER, F.HOLDING),
        (IS_ARMED | IS_FLYING, CfIntent.HOLD, F.HOLDING),
        (IS_ARMED | IS_FLYING, CfIntent.TRACK, F.FLYING),
        (IS_ARMED | IS_FLYING, CfIntent.LAND, F.LANDING),
        (IS_ARMED | IS_FLYING, CfIntent.IDLE, F.HOLDING),
        (IS_ARMED | IS_FLYING | IS_TUMBLED, CfIntent.TRACK, F.FLYING),
        (IS_LOCKED, CfIntent.IDLE, F.STOPPED),
        (IS_LOCKED | IS_FLYING, CfIntent.TRACK, F.STOPPED),
        (IS_ARMED | IS_FLYING, CfIntent.STOPPED, F.STOPPED),
        (IS_ARMED, CfIntent.LAND, F.ARMED),
    ],
)
def test_crazyflie_flight_state(bits: int | None, intent: CfIntent, expected: FlightState) -> None:
    assert crazyflie_flight_state(bits, intent) is expected


def _mav(
    armed: bool = True,
    kind: ModeKind = ModeKind.OFFBOARD,
    landed: int = LANDED_IN_AIR,
    intent: MavIntent = MavIntent.HOLD,
    failsafe: bool = False,
    known: bool = True,
) -> FlightState:
    return mavlink_flight_state(
        armed=armed, kind=kind, landed_state=landed, intent=intent, vehicle_failsafe=failsafe, autopilot_known=known
    )


@pytest.mark.parametrize(
    ("arguments", "expected"),
    [
        ({"armed": False, "known": False}, F.UNKNOWN),
        ({"armed": False}, F.LANDED),
        ({"armed": False, "intent": MavIntent.STOPPED}, F.STOPPED),
        ({"armed": False, "intent": MavIntent.STOPPED, "known": False}, F.STOPPED),
        ({"intent": MavIntent.STOPPED}, F.HOLDING),  # still armed: the forced disarm has not shown yet
        ({"kind": ModeKind.LAND}, F.LANDING),
        ({"kind": ModeKind.LAND, "failsafe": True}, F.LANDING),
        ({"kind": ModeKind.RETURN, "failsafe": True}, F.FAILSAFE),
        ({"intent": MavIntent.TAKEOFF, "landed": LANDED_ON_GROUND}, F.TAKING_OFF),
        ({"intent": MavIntent.IDLE, "landed": LANDED_ON_GROUND, "kind": ModeKind.HOLD}, F.ARMED),
        ({"intent": MavIntent.IDLE, "landed": LANDED_UNDEFINED, "kind": ModeKind.HOLD}, F.ARMED),
        ({"intent": MavIntent.HOLD, "landed": LANDED_UNDEFINED}, F.HOLDING),
        ({"intent": MavIntent.HOLD, "landed": LANDED_LANDING}, F.LANDING),
        ({"intent": MavIntent.TRACK}, F.FLYING),
        ({"intent": MavIntent.HOLD}, F.HOLDING),
        ({"intent": MavIntent.TRACK, "kind": ModeKind.HOLD}, F.HOLDING),
        ({"intent": MavIntent.HOLD, "kind": ModeKind.TAKEOFF}, F.TAKING_OFF),
        ({"intent": MavIntent.HOLD, "kind": ModeKind.MISSION, "landed": LANDED_TAKEOFF}, F.TAKING_OFF),
        ({"intent": MavIntent.HOLD, "kind": ModeKind.MANUAL}, F.FAILSAFE),
        ({"intent": MavIntent.HOLD, "kind": ModeKind.UNKNOWN}, F.FAILSAFE),
    ],
)
def test_mavlink_flight_state(arguments: dict, expected: FlightState) -> None:
    assert _mav(**arguments) is expected
