"""Telemetry streams of the SITL vehicles and the messages they carry.

Rates follow what each autopilot sends a companion link by default, thinned
where Python would waste time on messages nobody here reads: PX4 (MAVLink
"onboard" mode) LOCAL_POSITION_NED 30 Hz, ATTITUDE_QUATERNION 10 Hz,
EXTENDED_SYS_STATE 5 Hz, GLOBAL_POSITION_INT 5 Hz, SYS_STATUS and
BATTERY_STATUS 1 Hz, HOME_POSITION 0.5 Hz, ESTIMATOR_STATUS 0.5 Hz;
ArduCopter streams at its ``SRn_`` defaults (a few hertz; EKF_STATUS_REPORT
1 Hz) until a client raises them with MAV_CMD_SET_MESSAGE_INTERVAL.
HEARTBEAT is always 1 Hz.

Health as the autopilots report it: SYS_STATUS marks gyro, accelerometer,
magnetometer, AHRS and the pre-arm check present and enabled, and AHRS and
pre-arm healthy only with a valid position estimate. ESTIMATOR_STATUS (PX4)
and EKF_STATUS_REPORT (ArduPilot) carry the same flag bits: attitude,
vertical velocity and position always; horizontal velocity and a relative
horizontal position (absolute too when GPS is the source) with a valid
estimate, else the constant-position mode an EKF falls back to without one.
Battery: SYS_STATUS and BATTERY_STATUS report the world's charge and
terminal voltage (:mod:`sim.battery`: it drains with the motors' load).

Which streams are due is worked out for all vehicles at once
(:class:`StreamSchedule`); building a message is per vehicle by nature.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl.mavlink.frames import (
    WORLD_ORIGIN_ALT_M,
    WORLD_ORIGIN_LAT_DEG,
    WORLD_ORIGIN_LON_DEG,
    enu_to_ned,
    ned_to_geodetic,
)
from sim.sitl.mavlink.modes import (
    Autopilot,
    Behaviour,
    heartbeat_base_mode,
    heartbeat_system_status,
)
from sim.sitl.mavlink.state import FleetState

UINT16_MAX = 65535
_SENSORS = (
    mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
    | mavlink.MAV_SYS_STATUS_AHRS
    | mavlink.MAV_SYS_STATUS_PREARM_CHECK
)
_NEED_ESTIMATE = mavlink.MAV_SYS_STATUS_AHRS | mavlink.MAV_SYS_STATUS_PREARM_CHECK
_ALWAYS_FLAGS = mavlink.ESTIMATOR_ATTITUDE | mavlink.ESTIMATOR_VELOCITY_VERT | mavlink.ESTIMATOR_POS_VERT_ABS
_VALID_FLAGS = mavlink.ESTIMATOR_VELOCITY_HORIZ | mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_PRED_POS_HORIZ_REL
_GPS_FLAGS = mavlink.ESTIMATOR_POS_HORIZ_ABS | mavlink.ESTIMATOR_PRED_POS_HORIZ_ABS


@dataclass(frozen=True)
class StreamSpec:
    message_id: int
    name: str
    px4_rate_hz: float
    ardupilot_rate_hz: float

    def default_rate_hz(self, autopilot: Autopilot) -> float:
        return self.px4_rate_hz if autopilot is Autopilot.PX4 else self.ardupilot_rate_hz


STREAMS: tuple[StreamSpec, ...] = (
    StreamSpec(mavlink.MAVLINK_MSG_ID_HEARTBEAT, "HEARTBEAT", 1.0, 1.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_SYS_STATUS, "SYS_STATUS", 1.0, 1.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, "BATTERY_STATUS", 1.0, 1.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, "EXTENDED_SYS_STATE", 5.0, 1.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, "LOCAL_POSITION_NED", 30.0, 4.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, "ATTITUDE_QUATERNION", 10.0, 0.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_ATTITUDE, "ATTITUDE", 0.0, 4.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, "GLOBAL_POSITION_INT", 5.0, 4.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_HOME_POSITION, "HOME_POSITION", 0.5, 0.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS, "ESTIMATOR_STATUS", 0.5, 0.0),
    StreamSpec(mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT, "EKF_STATUS_REPORT", 0.0, 1.0),
)
STREAM_COLUMN = {spec.message_id: column for column, spec in enumerate(STREAMS)}
HEARTBEAT_COLUMN = STREAM_COLUMN[mavlink.MAVLINK_MSG_ID_HEARTBEAT]
POSITION_COLUMNS = np.array(
    [STREAM_COLUMN[mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED], STREAM_COLUMN[mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT]]
)
REQUESTABLE = frozenset(STREAM_COLUMN) | {mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION}


class StreamSchedule:
    """Intervals and next send times of every stream of every vehicle, ``(N, M)``."""

    def __init__(self, autopilot: Autopilot, count: int, start_s: float) -> None:
        rates = np.array([spec.default_rate_hz(autopilot) for spec in STREAMS])
        self.default_interval_s = np.where(rates > 0, 1.0 / np.where(rates > 0, rates, 1.0), np.inf)
        self.interval_s = np.tile(self.default_interval_s, (count, 1))
        self.next_s = np.full((count, len(STREAMS)), start_s)

    def due(self, now_s: float, sending: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the streams to send now; advances their next times.

        ``sending`` (N,) masks the vehicles that send at all. A stream that
        fell more than one period behind restarts from now (no bursts).
        """
        due = (now_s >= self.next_s - 1e-9) & np.isfinite(self.interval_s) & sending[:, None]
        rows, columns = np.nonzero(due)
        if rows.size:
            advanced = self.next_s[rows, columns] + self.interval_s[rows, columns]
            self.next_s[rows, columns] = np.where(advanced <= now_s, now_s + self.interval_s[rows, columns], advanced)
        return rows, columns

    def set_interval(self, index: int, message_id: int, interval_us: float, now_s: float) -> bool:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 off, 0 default, else microseconds."""
        column = STREAM_COLUMN.get(int(message_id))
        if column is None or not math.isfinite(interval_us) or interval_us < -1:
            return False
        if interval_us == -1:
            interval_s = np.inf
        elif interval_us == 0:
            interval_s = self.default_interval_s[column]
        else:
            interval_s = interval_us * 1e-6
        self.interval_s[index, column] = interval_s
        self.next_s[index, column] = now_s if math.isfinite(interval_s) else np.inf
        return True

    def interval_us(self, index: int, message_id: int) -> int | None:
        column = STREAM_COLUMN.get(int(message_id))
        if column is None:
            return None
        interval_s = self.interval_s[index, column]
        return -1 if not math.isfinite(interval_s) else round(interval_s * 1e6)


@dataclass(frozen=True)
class TickData:
    """One tick's telemetry of every vehicle, already in the vehicles' NED frames."""

    time_s: float
    boot_ms: int
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    battery_fraction: np.ndarray
    battery_voltage_v: np.ndarray
    landed_state: np.ndarray
    estimate_valid: np.ndarray


def tick_data(
    time_s: float,
    boot_s: float,
    positions_enu_m: np.ndarray,
    velocities_enu_mps: np.ndarray,
    state: FleetState,
    battery_fraction: np.ndarray,
    battery_voltage_v: np.ndarray,
    landed_state: np.ndarray,
    estimate_valid: np.ndarray,
) -> TickData:
    return TickData(
        time_s=time_s,
        boot_ms=int(max(time_s - boot_s, 0.0) * 1000) & 0xFFFFFFFF,
        position_ned_m=enu_to_ned(positions_enu_m - state.origin_enu_m),
        velocity_ned_mps=enu_to_ned(velocities_enu_mps),
        battery_fraction=battery_fraction,
        battery_voltage_v=battery_voltage_v,
        landed_state=landed_state,
        estimate_valid=estimate_valid,
    )


class MessageFactory:
    """Builds the telemetry messages of one autopilot flavour."""

    def __init__(self, autopilot: Autopilot, cell_count: int) -> None:
        self.autopilot = autopilot
        self.cell_count = max(1, min(int(cell_count), 10))
        self._builders = {
            mavlink.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            mavlink.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: self.battery_status,
            mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position_ned,
            mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: self.attitude_quaternion,
            mavlink.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position_int,
            mavlink.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
            mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION: self.autopilot_version,
            mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS: self.estimator_status,
            mavlink.MAVLINK_MSG_ID_EKF_STATUS_REPORT: self.ekf_status_report,
        }

    def build(self, message_id: int, state: FleetState, index: int, tick: TickData):
        """The message ``message_id`` of vehicle ``index``, or ``None`` if it has none now."""
        return self._builders[message_id](state, index, tick)

    def heartbeat(self, state: FleetState, index: int, tick: TickData):
        mode = state.modes[index]
        armed = bool(state.armed[index])
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR,
            self.autopilot.mav_autopilot,
            heartbeat_base_mode(self.autopilot, mode, armed),
            mode.custom_mode,
            heartbeat_system_status(armed, state.in_failsafe(index)),
            3,
        )

    def sys_status(self, state: FleetState, index: int, tick: TickData):
        health = _SENSORS if tick.estimate_valid[index] else _SENSORS & ~_NEED_ESTIMATE
        return mavlink.MAVLink_sys_status_message(
            _SENSORS,
            _SENSORS,
            health,
            0,
            round(tick.battery_voltage_v[index] * 1000.0),
            -1,
            math.ceil(tick.battery_fraction[index] * 100.0),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def battery_status(self, state: FleetState, index: int, tick: TickData):
        cell_mv = round(tick.battery_voltage_v[index] * 1000.0 / self.cell_count)
        voltages = [cell_mv] * self.cell_count + [UINT16_MAX] * (10 - self.cell_count)
        return mavlink.MAVLink_battery_status_message(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            32767,
            voltages,
            -1,
            -1,
            -1,
            math.ceil(tick.battery_fraction[index] * 100.0),
        )

    def estimator_flags(self, state: FleetState, index: int, tick: TickData) -> int:
        """The EKF's flags (module docstring); the same bits in ESTIMATOR_STATUS and EKF_STATUS_REPORT."""
        if not tick.estimate_valid[index]:
            return _ALWAYS_FLAGS | mavlink.ESTIMATOR_CONST_POS_MODE
        if self.autopilot is Autopilot.PX4:
            gps = state.params[index, state.param_column["EKF2_GPS_CTRL"]] > 0
        else:
            gps = state.params[index, state.param_column["EK3_SRC1_POSXY"]] == 3
        return _ALWAYS_FLAGS | _VALID_FLAGS | (_GPS_FLAGS if gps else 0)

    def estimator_status(self, state: FleetState, index: int, tick: TickData):
        ratio = 0.1 if tick.estimate_valid[index] else 1.5
        return mavlink.MAVLink_estimator_status_message(
            int(tick.time_s * 1e6),
            self.estimator_flags(state, index, tick),
            ratio,
            ratio,
            ratio,
            0.1,
            0.0,
            0.0,
            0.05,
            0.05,
        )

    def ekf_status_report(self, state: FleetState, index: int, tick: TickData):
        variance = 0.1 if tick.estimate_valid[index] else 1.5
        return mavlink.MAVLink_ekf_status_report_message(self.estimator_flags(state, index, tick), variance, variance, variance, 0.1, 0.0)

    def extended_sys_state(self, state: FleetState, index: int, tick: TickData):
        return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, int(tick.landed_state[index]))

    def local_position_ned(self, state: FleetState, index: int, tick: TickData):
        if not tick.estimate_valid[index]:
            return None
        x, y, z = tick.position_ned_m[index].tolist()
        vx, vy, vz = tick.velocity_ned_mps[index].tolist()
        return mavlink.MAVLink_local_position_ned_message(tick.boot_ms, x, y, z, vx, vy, vz)

    def attitude_quaternion(self, state: FleetState, index: int, tick: TickData):
        return mavlink.MAVLink_attitude_quaternion_message(tick.boot_ms, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def attitude(self, state: FleetState, index: int, tick: TickData):
        return mavlink.MAVLink_attitude_message(tick.boot_ms, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def global_position_int(self, state: FleetState, index: int, tick: TickData):
        if not tick.estimate_valid[index]:
            return None
        position_ned = tick.position_ned_m[index] + enu_to_ned(state.origin_enu_m[index])
        lat_deg, lon_deg, alt_m = ned_to_geodetic(position_ned, WORLD_ORIGIN_LAT_DEG, WORLD_ORIGIN_LON_DEG, WORLD_ORIGIN_ALT_M)
        home_up_m = float(state.home_enu_m[index, 2])
        vx, vy, vz = (tick.velocity_ned_mps[index] * 100.0).round().astype(int).tolist()
        return mavlink.MAVLink_global_position_int_message(
            tick.boot_ms,
            round(float(lat_deg) * 1e7),
            round(float(lon_deg) * 1e7),
            round(float(alt_m) * 1000.0),
            round((float(alt_m) - WORLD_ORIGIN_ALT_M - home_up_m) * 1000.0),
            vx,
            vy,
            vz,
            0,
        )

    def home_position(self, state: FleetState, index: int, tick: TickData):
        home_world_ned = enu_to_ned(state.home_enu_m[index])
        lat_deg, lon_deg, alt_m = ned_to_geodetic(home_world_ned, WORLD_ORIGIN_LAT_DEG, WORLD_ORIGIN_LON_DEG, WORLD_ORIGIN_ALT_M)
        x, y, z = enu_to_ned(state.home_enu_m[index] - state.origin_enu_m[index]).tolist()
        return mavlink.MAVLink_home_position_message(
            round(float(lat_deg) * 1e7),
            round(float(lon_deg) * 1e7),
            round(float(alt_m) * 1000.0),
            x,
            y,
            z,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(tick.time_s * 1e6),
        )

    def autopilot_version(self, state: FleetState, index: int, tick: TickData):
        common = (
            mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
            | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
            | mavlink.MAV_PROTOCOL_CAPABILITY_FLIGHT_TERMINATION
            | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
        )
        if self.autopilot is Autopilot.PX4:
            capabilities = common | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
            version = (1 << 24) | (14 << 16) | (3 << 8) | 255
        else:
            capabilities = common | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST
            version = (4 << 24) | (5 << 16) | (7 << 8) | 255
        uid = 0x5349_544C_0000_0000 | int(state.system_ids[index])
        return mavlink.MAVLink_autopilot_version_message(capabilities, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, uid)


def landed_states(armed: np.ndarray, landed: np.ndarray, behaviour: np.ndarray, climbing: np.ndarray, descending: np.ndarray) -> np.ndarray:
    """EXTENDED_SYS_STATE landed state of every vehicle."""
    return np.select(
        [~armed | landed, climbing | (behaviour == int(Behaviour.TAKEOFF)), descending | (behaviour == int(Behaviour.LAND))],
        [mavlink.MAV_LANDED_STATE_ON_GROUND, mavlink.MAV_LANDED_STATE_TAKEOFF, mavlink.MAV_LANDED_STATE_LANDING],
        mavlink.MAV_LANDED_STATE_IN_AIR,
    )
