"""What the driver must know of each autopilot: how modes are encoded and commanded.

The flavour is read from the vehicle's HEARTBEAT (``autopilot`` field):

- PX4 (MAV_AUTOPILOT_PX4): ``custom_mode`` is ``main << 16 | sub << 24``
  (Offboard: main 6; Hold: main 4 sub 3; Land: main 4 sub 6). Offboard needs
  a setpoint stream running before the switch (over a second, PX4 v1.14+)
  and for as long as the mode lasts; it is entered with MAV_CMD_DO_SET_MODE
  (base mode MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main, sub), landing is
  MAV_CMD_NAV_LAND. Integer parameters travel bytewise.
- ArduPilot (MAV_AUTOPILOT_ARDUPILOTMEGA, ArduCopter): ``custom_mode`` is the
  mode number (GUIDED 4, LOITER 5, RTL 6, LAND 9, BRAKE 17). Flying needs
  GUIDED and MAV_CMD_NAV_TAKEOFF; landing is the LAND mode. Integer
  parameters are cast to float.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from drivers.mavlink.dialect import mavlink


class ModeKind(enum.Enum):
    """What a flight mode means to the driver."""

    OFFBOARD = "offboard"  # following our setpoints (PX4 Offboard, ArduCopter GUIDED)
    HOLD = "hold"
    LAND = "land"
    TAKEOFF = "takeoff"
    RETURN = "return"
    MISSION = "mission"
    MANUAL = "manual"
    UNKNOWN = "unknown"


@dataclass(frozen=True)
class Mode:
    name: str
    kind: ModeKind


@dataclass(frozen=True)
class Flavour:
    """One autopilot's conventions."""

    name: str
    mav_autopilot: int
    modes: dict[int, Mode]
    offboard_custom: int
    hold_custom: int
    land_custom: int
    params_bytewise: bool

    def decode_mode(self, custom_mode: int) -> Mode:
        mode = self.modes.get(self.normalise(custom_mode))
        return mode if mode is not None else Mode(f"MODE({custom_mode})", ModeKind.UNKNOWN)

    def normalise(self, custom_mode: int) -> int:
        return int(custom_mode) & 0xFFFFFFFF

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        """param1..3 of MAV_CMD_DO_SET_MODE for ``custom_mode``."""
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(custom_mode), 0.0

    @property
    def is_px4(self) -> bool:
        return self.mav_autopilot == mavlink.MAV_AUTOPILOT_PX4


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    return (main_mode & 0xFF) << 16 | (sub_mode & 0xFF) << 24


class _Px4Flavour(Flavour):
    def normalise(self, custom_mode: int) -> int:
        main_mode, sub_mode = (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF
        return px4_custom_mode(main_mode, sub_mode if main_mode == 4 else 0)

    def set_mode_params(self, custom_mode: int) -> tuple[float, float, float]:
        return float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float((custom_mode >> 16) & 0xFF), float((custom_mode >> 24) & 0xFF)


PX4 = _Px4Flavour(
    name="PX4",
    mav_autopilot=mavlink.MAV_AUTOPILOT_PX4,
    modes={
        px4_custom_mode(1): Mode("MANUAL", ModeKind.MANUAL),
        px4_custom_mode(2): Mode("ALTCTL", ModeKind.MANUAL),
        px4_custom_mode(3): Mode("POSCTL", ModeKind.MANUAL),
        px4_custom_mode(4, 1): Mode("READY", ModeKind.HOLD),
        px4_custom_mode(4, 2): Mode("TAKEOFF", ModeKind.TAKEOFF),
        px4_custom_mode(4, 3): Mode("HOLD", ModeKind.HOLD),
        px4_custom_mode(4, 4): Mode("MISSION", ModeKind.MISSION),
        px4_custom_mode(4, 5): Mode("RTL", ModeKind.RETURN),
        px4_custom_mode(4, 6): Mode("LAND", ModeKind.LAND),
        px4_custom_mode(4, 7): Mode("RTGS", ModeKind.RETURN),
        px4_custom_mode(4, 8): Mode("FOLLOW_TARGET", ModeKind.MISSION),
        px4_custom_mode(4, 9): Mode("PRECLAND", ModeKind.LAND),
        px4_custom_mode(5): Mode("ACRO", ModeKind.MANUAL),
        px4_custom_mode(6): Mode("OFFBOARD", ModeKind.OFFBOARD),
        px4_custom_mode(7): Mode("STABILIZED", ModeKind.MANUAL),
    },
    offboard_custom=px4_custom_mode(6),
    hold_custom=px4_custom_mode(4, 3),
    land_custom=px4_custom_mode(4, 6),
    params_bytewise=True,
)

ARDUPILOT = Flavour(
    name="ArduPilot",
    mav_autopilot=mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
    modes={
        0: Mode("STABILIZE", ModeKind.MANUAL),
        1: Mode("ACRO", ModeKind.MANUAL),
        2: Mode("ALT_HOLD", ModeKind.MANUAL),
        3: Mode("AUTO", ModeKind.MISSION),
        4: Mode("GUIDED", ModeKind.OFFBOARD),
        5: Mode("LOITER", ModeKind.HOLD),
        6: Mode("RTL", ModeKind.RETURN),
        7: Mode("CIRCLE", ModeKind.MISSION),
        9: Mode("LAND", ModeKind.LAND),
        16: Mode("POSHOLD", ModeKind.HOLD),
        17: Mode("BRAKE", ModeKind.HOLD),
        21: Mode("SMART_RTL", ModeKind.RETURN),
    },
    offboard_custom=4,
    hold_custom=17,
    land_custom=9,
    params_bytewise=False,
)

FLAVOURS = {flavour.mav_autopilot: flavour for flavour in (PX4, ARDUPILOT)}


def flavour_of(mav_autopilot: int) -> Flavour | None:
    """The flavour a HEARTBEAT's ``autopilot`` field names, or ``None`` if unsupported."""
    return FLAVOURS.get(int(mav_autopilot))
