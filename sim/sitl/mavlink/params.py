"""The parameters each SITL autopilot offers over the parameter protocol.

Only parameters the simulated autopilot actually uses are offered, and every
one of them takes effect at once. Names, types, units and defaults follow
PX4's ``commander_params.yaml`` / ``ekf2_params.yaml`` and ArduCopter's
parameter list, with one deliberate change: the PX4 SITL ships with
``COM_OBL_RC_ACT = 4`` (Land on offboard loss), the setting for indoor
flight. PX4's own default, 0 (Position mode), needs a pilot; without RC PX4
falls back to Return, which the SITL does too when set to 0, 1 or 2.

Encoding on the wire: PX4 sends integer parameters bytewise (the int32 bits
in the float field, MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE);
ArduPilot casts them to float (PARAM_ENCODE_C_CAST).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl.mavlink.modes import Autopilot

INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT8 = mavlink.MAV_PARAM_TYPE_INT8
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
_INTEGER_TYPES = {INT8, INT16, INT32}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name (at most 16 characters), MAV_PARAM_TYPE, default and range."""

    name: str
    param_type: int
    default: float
    minimum: float
    maximum: float

    @property
    def integer(self) -> bool:
        return self.param_type in _INTEGER_TYPES

    def accepts(self, value: float) -> bool:
        if not math.isfinite(value) or not self.minimum <= value <= self.maximum:
            return False
        return not self.integer or float(value).is_integer()


PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("MAV_SYS_ID", INT32, 1, 1, 250),
    ParamSpec("COM_OF_LOSS_T", REAL32, 1.0, 0.0, 60.0),
    ParamSpec("COM_OBL_RC_ACT", INT32, 4, 0, 7),
    ParamSpec("COM_FAIL_ACT_T", REAL32, 5.0, 0.0, 25.0),
    ParamSpec("COM_DISARM_LAND", REAL32, 2.0, -1.0, 20.0),
    ParamSpec("COM_DISARM_PRFLT", REAL32, 10.0, -1.0, 20.0),
    ParamSpec("NAV_DLL_ACT", INT32, 0, 0, 6),
    ParamSpec("COM_DL_LOSS_T", INT32, 10, 5, 300),
    ParamSpec("MIS_TAKEOFF_ALT", REAL32, 2.5, 0.0, 80.0),
    ParamSpec("EKF2_GPS_CTRL", INT32, 7, 0, 15),
    ParamSpec("EKF2_EV_CTRL", INT32, 0, 0, 15),
)

ARDUPILOT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("SYSID_THISMAV", INT16, 1, 1, 255),
    ParamSpec("GUID_TIMEOUT", REAL32, 3.0, 0.1, 5.0),
    ParamSpec("DISARM_DELAY", INT8, 10, 0, 127),
    ParamSpec("FS_GCS_ENABLE", INT8, 0, 0, 7),
    ParamSpec("FS_GCS_TIMEOUT", REAL32, 5.0, 2.0, 120.0),
    ParamSpec("WPNAV_SPEED_UP", REAL32, 250.0, 10.0, 1000.0),
    ParamSpec("EK3_SRC1_POSXY", INT8, 3, 0, 6),
)

PARAMS: dict[Autopilot, tuple[ParamSpec, ...]] = {Autopilot.PX4: PX4_PARAMS, Autopilot.ARDUPILOT: ARDUPILOT_PARAMS}

SYSTEM_ID_PARAM: dict[Autopilot, str] = {Autopilot.PX4: "MAV_SYS_ID", Autopilot.ARDUPILOT: "SYSID_THISMAV"}


def param_index(autopilot: Autopilot) -> dict[str, int]:
    """Column of each parameter in the fleet's parameter table."""
    return {spec.name: index for index, spec in enumerate(PARAMS[autopilot])}


def to_wire(autopilot: Autopilot, spec: ParamSpec, value: float) -> float:
    """The float a PARAM_VALUE carries for ``value``."""
    if spec.integer and autopilot is Autopilot.PX4:
        return struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return float(value)


def from_wire(autopilot: Autopilot, spec: ParamSpec, wire_value: float) -> float:
    """The value a PARAM_SET's float field means for this parameter."""
    if spec.integer and autopilot is Autopilot.PX4:
        return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
    return float(wire_value)
