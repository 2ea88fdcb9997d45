"""The flight modes each imitated autopilot offers, and how HEARTBEAT encodes them.

PX4 packs its mode into ``custom_mode`` as ``main_mode << 16 | sub_mode << 24``
(``px4_custom_mode.h``) and sets the AUTO, GUIDED and STABILIZE base-mode
flags in its autonomous modes (``get_mavlink_navigation_mode``). ArduCopter
puts its mode number in ``custom_mode`` (GUIDED 4, LOITER 5, RTL 6, LAND 9,
BRAKE 17, ...) and always sets STABILIZE, MANUAL_INPUT and CUSTOM_MODE,
adding GUIDED when position control is active
(``GCS_MAVLINK_Copter::base_mode``).

Every mode maps onto one :class:`Behaviour`, what the simulated vehicle does
in it.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink


class Autopilot(str, enum.Enum):
    """The autopilot a SITL vehicle imitates."""

    PX4 = "px4"
    ARDUPILOT = "ardupilot"

    @property
    def mav_autopilot(self) -> int:
        return mavlink.MAV_AUTOPILOT_PX4 if self is Autopilot.PX4 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


class Behaviour(enum.IntEnum):
    """What the simulated vehicle does in a mode."""

    MANUAL = 0  # needs stick input; the SITL has no RC, so it cannot fly these
    HOLD = 1  # stop and hold position
    OFFBOARD = 2  # follow external setpoints (PX4 Offboard, ArduCopter GUIDED)
    LAND = 3  # descend where it is, disarm on the ground
    TAKEOFF = 4  # climb to the takeoff height, then hold (PX4 Takeoff)
    RETURN = 5  # fly home at the current height, then land
    MISSION = 6  # fly an uploaded mission (none can be uploaded: refused)


@dataclass(frozen=True)
class ModeSpec:
    """One flight mode: its name, its ``custom_mode`` value and its behaviour."""

    name: str
    custom_mode: int
    behaviour: Behaviour


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """PX4's ``custom_mode`` word: main mode in bits 16-23, sub mode in bits 24-31."""
    return (main_mode & 0xFF) << 16 | (sub_mode & 0xFF) << 24


PX4_MODES: tuple[ModeSpec, ...] = (
    ModeSpec("MANUAL", px4_custom_mode(1), Behaviour.MANUAL),
    ModeSpec("ALTCTL", px4_custom_mode(2), Behaviour.MANUAL),
    ModeSpec("POSCTL", px4_custom_mode(3), Behaviour.MANUAL),
    ModeSpec("TAKEOFF", px4_custom_mode(4, 2), Behaviour.TAKEOFF),
    ModeSpec("HOLD", px4_custom_mode(4, 3), Behaviour.HOLD),
    ModeSpec("MISSION", px4_custom_mode(4, 4), Behaviour.MISSION),
    ModeSpec("RTL", px4_custom_mode(4, 5), Behaviour.RETURN),
    ModeSpec("LAND", px4_custom_mode(4, 6), Behaviour.LAND),
    ModeSpec("ACRO", px4_custom_mode(5), Behaviour.MANUAL),
    ModeSpec("OFFBOARD", px4_custom_mode(6), Behaviour.OFFBOARD),
    ModeSpec("STABILIZED", px4_custom_mode(7), Behaviour.MANUAL),
)

ARDUCOPTER_MODES: tuple[ModeSpec, ...] = (
    ModeSpec("STABILIZE", 0, Behaviour.MANUAL),
    ModeSpec("ACRO", 1, Behaviour.MANUAL),
    ModeSpec("ALT_HOLD", 2, Behaviour.MANUAL),
    ModeSpec("AUTO", 3, Behaviour.MISSION),
    ModeSpec("GUIDED", 4, Behaviour.OFFBOARD),
    ModeSpec("LOITER", 5, Behaviour.HOLD),
    ModeSpec("RTL", 6, Behaviour.RETURN),
    ModeSpec("LAND", 9, Behaviour.LAND),
    ModeSpec("POSHOLD", 16, Behaviour.HOLD),
    ModeSpec("BRAKE", 17, Behaviour.HOLD),
    ModeSpec("SMART_RTL", 21, Behaviour.RETURN),
)

MODES: dict[Autopilot, dict[str, ModeSpec]] = {
    Autopilot.PX4: {mode.name: mode for mode in PX4_MODES},
    Autopilot.ARDUPILOT: {mode.name: mode for mode in ARDUCOPTER_MODES},
}

BOOT_MODE: dict[Autopilot, str] = {Autopilot.PX4: "HOLD", Autopilot.ARDUPILOT: "STABILIZE"}
"""The mode a vehicle is in after boot."""

FAILSAFE_MODE: dict[Autopilot, dict[Behaviour, str]] = {
    Autopilot.PX4: {Behaviour.HOLD: "HOLD", Behaviour.LAND: "LAND", Behaviour.RETURN: "RTL"},
    Autopilot.ARDUPILOT: {Behaviour.HOLD: "BRAKE", Behaviour.LAND: "LAND", Behaviour.RETURN: "RTL"},
}
"""The mode a failsafe switches to for each reaction."""

_PX4_AUTO_FLAGS = mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
_PX4_MANUAL_FLAGS = mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
_COPTER_POSITION_CONTROLLED = {Behaviour.HOLD, Behaviour.OFFBOARD, Behaviour.LAND, Behaviour.RETURN, Behaviour.MISSION}


_BY_CUSTOM: dict[Autopilot, dict[int, ModeSpec]] = {
    autopilot: {mode.custom_mode: mode for mode in modes.values()} for autopilot, modes in MODES.items()
}


def px4_mode(main_mode: int, sub_mode: int) -> ModeSpec | None:
    """The PX4 mode of a main / sub mode pair (AUTO without a sub mode is Mission)."""
    main_mode, sub_mode = int(main_mode) & 0xFF, int(sub_mode) & 0xFF
    if main_mode != 4:
        sub_mode = 0
    elif sub_mode == 0:
        sub_mode = 4
    return _BY_CUSTOM[Autopilot.PX4].get(px4_custom_mode(main_mode, sub_mode))


def mode_for_custom(autopilot: Autopilot, custom_mode: int) -> ModeSpec | None:
    """The mode a HEARTBEAT / SET_MODE ``custom_mode`` value names, or ``None``."""
    if autopilot is Autopilot.PX4:
        return px4_mode((int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF)
    return _BY_CUSTOM[autopilot].get(int(custom_mode))


def heartbeat_base_mode(autopilot: Autopilot, mode: ModeSpec, armed: bool) -> int:
    """The HEARTBEAT ``base_mode`` flags each autopilot sends in ``mode``."""
    flags = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if autopilot is Autopilot.PX4:
        flags |= _PX4_MANUAL_FLAGS if mode.behaviour is Behaviour.MANUAL else _PX4_AUTO_FLAGS
    else:
        flags |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        if mode.behaviour in _COPTER_POSITION_CONTROLLED:
            flags |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
    return flags


def heartbeat_system_status(armed: bool, in_failsafe: bool) -> int:
    """MAV_STATE: CRITICAL in a failsafe, ACTIVE when armed, else STANDBY."""
    if in_failsafe:
        return mavlink.MAV_STATE_CRITICAL
    return mavlink.MAV_STATE_ACTIVE if armed else mavlink.MAV_STATE_STANDBY
