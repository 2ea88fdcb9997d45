"""Is a MAVLink vehicle ready to fly: a supported firmware, and a converged position estimate.

Firmware: AUTOPILOT_VERSION's ``flight_sw_version`` is ``major << 24 |
minor << 16 | patch << 8 | type`` on PX4 and ArduPilot alike (type 255 an
official release, 192 a release candidate, 128 beta, 64 alpha, 0 a
development build). It reads ``"px4 1.14.3"`` or ``"ardupilot 4.5.7"``, with
``-rc``, ``-beta``, ``-alpha`` or ``-dev`` for the others. The oldest
versions the driver supports (:data:`MIN_VERSIONS`) are PX4 1.13 and
ArduPilot (Copter) 4.3: the first releases that answer
MAV_CMD_REQUEST_MESSAGE and MAV_CMD_SET_MESSAGE_INTERVAL for every message
the driver needs and stream ESTIMATOR_STATUS / EKF_STATUS_REPORT with the
flags read here; older firmware may fly, but is not what this driver was
checked against.

Estimate: LOCAL_POSITION_NED must be arriving (one within
:data:`POSITION_FRESH_S`). Where the vehicle reports its estimator (PX4:
ESTIMATOR_STATUS, ArduPilot: EKF_STATUS_REPORT; the same low flag bits),
the flags must say attitude, horizontal and vertical velocity, a horizontal
position (relative or absolute) and a vertical position are good, and none
of the bad ones is set: a constant-position mode, and on PX4 a GPS glitch
(1024) or an accelerometer error (2048), on ArduPilot an uninitialised EKF
(1024) or GPS glitching (32768). Where SYS_STATUS says the
AHRS is present and enabled, its health bit must be set.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drivers.mavlink.dialect import mavlink
from drivers.mavlink.flavours import Flavour
from drivers.preflight import CheckName, CheckResult

MIN_VERSIONS: dict[str, tuple[int, int, int]] = {"px4": (1, 13, 0), "ardupilot": (4, 3, 0)}
"""The oldest firmware the driver supports, by flavour."""
POSITION_FRESH_S = 1.0
ESTIMATOR_FRESH_S = 5.0
"""ESTIMATOR_STATUS / EKF_STATUS_REPORT older than this is not taken as the estimator's word."""

_RELEASE_TYPES = {255: "", 192: "-rc", 128: "-beta", 64: "-alpha", 0: "-dev"}
_NEEDED_FLAGS = {
    mavlink.ESTIMATOR_ATTITUDE: "attitude",
    mavlink.ESTIMATOR_VELOCITY_HORIZ: "horizontal velocity",
    mavlink.ESTIMATOR_VELOCITY_VERT: "vertical velocity",
}
_HORIZONTAL = mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS
_VERTICAL = mavlink.ESTIMATOR_POS_VERT_ABS | mavlink.ESTIMATOR_POS_VERT_AGL
_BAD_PX4_FLAGS = {
    mavlink.ESTIMATOR_CONST_POS_MODE: "constant position mode",
    mavlink.ESTIMATOR_GPS_GLITCH: "GPS glitch",
    mavlink.ESTIMATOR_ACCEL_ERROR: "accelerometer error",
}
_BAD_ARDUPILOT_FLAGS = {
    mavlink.EKF_CONST_POS_MODE: "constant position mode",
    mavlink.EKF_UNINITIALIZED: "uninitialised state",
    mavlink.EKF_GPS_GLITCHING: "GPS glitch",
}


@dataclass(frozen=True)
class Firmware:
    """An autopilot and its version, from AUTOPILOT_VERSION."""

    flavour: str  # "px4" or "ardupilot"
    major: int
    minor: int
    patch: int
    release_type: int = 255

    @classmethod
    def of(cls, flavour: Flavour, flight_sw_version: int) -> Firmware:
        version = int(flight_sw_version) & 0xFFFFFFFF
        return cls(flavour.name.lower(), version >> 24, (version >> 16) & 0xFF, (version >> 8) & 0xFF, version & 0xFF)

    @property
    def version(self) -> tuple[int, int, int]:
        return (self.major, self.minor, self.patch)

    def __str__(self) -> str:
        suffix = _RELEASE_TYPES.get(self.release_type, f"-type{self.release_type}")
        return f"{self.flavour} {self.major}.{self.minor}.{self.patch}{suffix}"

    def problem(self) -> str | None:
        """Why this firmware is not supported, or ``None``."""
        oldest = MIN_VERSIONS.get(self.flavour)
        if oldest is None:
            return f"{self}: only {', '.join(MIN_VERSIONS)} are supported"
        if self.version == (0, 0, 0):
            return f"{self.flavour} reports no version"
        if self.version < oldest:
            return f"{self}: older than {oldest[0]}.{oldest[1]}.{oldest[2]}, the oldest supported"
        return None


def firmware_check(firmware: Firmware | None, heartbeat_flavour: Flavour | None) -> CheckResult:
    """FIRMWARE: known (AUTOPILOT_VERSION received), PX4 or ArduPilot, and recent enough."""
    if firmware is None:
        seen = heartbeat_flavour.name if heartbeat_flavour is not None else "unknown autopilot"
        return CheckResult(CheckName.FIRMWARE, False, f"{seen}: no AUTOPILOT_VERSION, the version is unknown")
    problem = firmware.problem()
    return CheckResult(CheckName.FIRMWARE, problem is None, problem or str(firmware))


@dataclass(frozen=True)
class EstimatorView:
    """What the vehicle said of its position estimate, and when (GCS clock; NaN: never)."""

    position_time_s: float = math.nan
    estimator_flags: int | None = None
    estimator_time_s: float = math.nan
    ardupilot_flags: bool = False  # EKF_STATUS_REPORT's meaning of the high bits, not ESTIMATOR_STATUS's
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0


def estimate_check(view: EstimatorView, now_s: float) -> CheckResult:
    """ESTIMATE: LOCAL_POSITION_NED arriving, estimator flags good, AHRS healthy (module docstring)."""
    problems = []
    position_age_s = now_s - view.position_time_s
    if not position_age_s <= POSITION_FRESH_S:
        problems.append("no LOCAL_POSITION_NED" if math.isnan(position_age_s) else f"no LOCAL_POSITION_NED for {position_age_s:.1f} s")
    flags = view.estimator_flags
    fresh = flags is not None and now_s - view.estimator_time_s <= ESTIMATOR_FRESH_S
    if fresh:
        missing = [name for bit, name in _NEEDED_FLAGS.items() if not flags & bit]
        if not flags & _HORIZONTAL:
            missing.append("horizontal position")
        if not flags & _VERTICAL:
            missing.append("vertical position")
        if missing:
            problems.append("estimator lacks " + ", ".join(missing))
        bad = _BAD_ARDUPILOT_FLAGS if view.ardupilot_flags else _BAD_PX4_FLAGS
        problems.extend(f"estimator reports {name}" for bit, name in bad.items() if flags & bit)
    ahrs = mavlink.MAV_SYS_STATUS_AHRS
    if view.sensors_present & view.sensors_enabled & ahrs and not view.sensors_health & ahrs:
        problems.append("AHRS unhealthy (SYS_STATUS)")
    if problems:
        return CheckResult(CheckName.ESTIMATE, False, "; ".join(problems))
    detail = f"position estimate valid (estimator flags 0x{flags:x})" if fresh else "position estimate arriving (no estimator report)"
    return CheckResult(CheckName.ESTIMATE, True, detail)
