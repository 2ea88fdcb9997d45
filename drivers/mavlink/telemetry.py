"""What a vehicle's telemetry says, gathered from its messages into world-frame values.

Positions come from LOCAL_POSITION_NED, attitude from ATTITUDE_QUATERNION
(or ATTITUDE), battery from BATTERY_STATUS / SYS_STATUS, armed state and
mode from HEARTBEAT, the landed state from EXTENDED_SYS_STATE, the
estimator's flags from ESTIMATOR_STATUS (PX4) or EKF_STATUS_REPORT
(ArduPilot) and sensor health from SYS_STATUS. All frame
conversion goes through :mod:`drivers.mavlink.frames`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from drivers.mavlink.dialect import mavlink
from drivers.mavlink.flavours import Flavour, Mode, ModeKind
from drivers.mavlink.frames import (
    attitude_ned_to_enu,
    euler_to_quaternion,
    local_ned_to_world,
    ned_to_enu,
)
from drivers.state import IDENTITY_QUATERNION

UINT16_MAX = 65535
LANDED_UNDEFINED = mavlink.MAV_LANDED_STATE_UNDEFINED
LANDED_ON_GROUND = mavlink.MAV_LANDED_STATE_ON_GROUND
LANDED_IN_AIR = mavlink.MAV_LANDED_STATE_IN_AIR
LANDED_TAKEOFF = mavlink.MAV_LANDED_STATE_TAKEOFF
LANDED_LANDING = mavlink.MAV_LANDED_STATE_LANDING


@dataclass
class Telemetry:
    """The latest of everything a vehicle reported (world ENU)."""

    position_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity_mps: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation_wxyz: tuple[float, float, float, float] = IDENTITY_QUATERNION
    position_time_s: float | None = None
    battery_v: float = math.nan
    battery_fraction: float = math.nan
    armed: bool = False
    mode: Mode = field(default_factory=lambda: Mode("", ModeKind.UNKNOWN))
    system_status: int = 0
    landed_state: int = LANDED_UNDEFINED
    home_m: np.ndarray | None = None
    estimator_flags: int | None = None
    estimator_time_s: float = math.nan
    estimator_ardupilot: bool = False
    sensors_present: int = 0
    sensors_enabled: int = 0
    sensors_health: int = 0
    counts: dict[str, int] = field(default_factory=dict)

    @property
    def has_position(self) -> bool:
        return bool(np.all(np.isfinite(self.position_m)))

    def count(self, kind: str) -> None:
        self.counts[kind] = self.counts.get(kind, 0) + 1

    def local_position(self, message, origin_enu_m: np.ndarray, time_s: float) -> None:
        self.position_m = local_ned_to_world(np.array([message.x, message.y, message.z]), origin_enu_m)
        self.velocity_mps = ned_to_enu(np.array([message.vx, message.vy, message.vz]))
        self.position_time_s = time_s

    def attitude_quaternion(self, message) -> None:
        q = np.array([message.q1, message.q2, message.q3, message.q4], dtype=float)
        norm = float(np.linalg.norm(q))
        if math.isfinite(norm) and norm > 1e-6:
            self.orientation_wxyz = _wxyz(attitude_ned_to_enu(q / norm))

    def attitude(self, message) -> None:
        angles = (message.roll, message.pitch, message.yaw)
        if all(math.isfinite(angle) for angle in angles):
            self.orientation_wxyz = _wxyz(attitude_ned_to_enu(euler_to_quaternion(*angles)))

    def estimator(self, message, time_s: float) -> None:
        """ESTIMATOR_STATUS / EKF_STATUS_REPORT flags (the same low bits)."""
        self.estimator_flags = int(message.flags)
        self.estimator_time_s = time_s
        self.estimator_ardupilot = message.get_type() == "EKF_STATUS_REPORT"

    def sys_status(self, message) -> None:
        self.sensors_present = int(message.onboard_control_sensors_present)
        self.sensors_enabled = int(message.onboard_control_sensors_enabled)
        self.sensors_health = int(message.onboard_control_sensors_health)
        if message.voltage_battery not in (0, UINT16_MAX):
            self.battery_v = message.voltage_battery / 1000.0
        if message.battery_remaining >= 0:
            self.battery_fraction = message.battery_remaining / 100.0

    def battery_status(self, message) -> None:
        cells = [value for value in list(message.voltages) + list(getattr(message, "voltages_ext", [])) if value not in (0, UINT16_MAX)]
        if cells:
            self.battery_v = sum(cells) / 1000.0
        if message.battery_remaining >= 0:
            self.battery_fraction = message.battery_remaining / 100.0

    def heartbeat(self, message, flavour: Flavour) -> None:
        self.armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
        self.mode = flavour.decode_mode(message.custom_mode)
        self.system_status = message.system_status

    def home_position(self, message, origin_enu_m: np.ndarray) -> None:
        self.home_m = local_ned_to_world(np.array([message.x, message.y, message.z]), origin_enu_m)


def _wxyz(q: np.ndarray) -> tuple[float, float, float, float]:
    """A quaternion array as the (w, x, y, z) tuple a state carries."""
    w, x, y, z = (float(value) for value in q)
    return (w, x, y, z)
