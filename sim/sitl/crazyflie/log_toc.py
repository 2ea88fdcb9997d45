"""The log variables of the SITL Crazyflie and their values, for every vehicle at once.

:func:`log_values` builds one ``(N, V)`` array per tick from the world and
the firmware state (no loop over vehicles); log blocks pick their columns
from it. Frames and units as the firmware logs them: world frame (the
motion-capture frame, z up), metres, metres per second, degrees for
roll / pitch / yaw, volts. The simulated vehicle does not yaw, so the
attitude is level and the quaternion is the identity.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from sim.sitl.crazyflie.crtp import Port
from sim.sitl.crazyflie.toc import LogType, Toc, TocItem

LOG_MAX_BLOCKS = 16
LOG_MAX_OPS = 128
RSSI_DBM = 35.0
"""``radio.rssi`` (minus dBm, as the radio reports it) on the simulated link."""


class PmState:
    """``pm.state`` values (firmware ``pm.h``)."""

    BATTERY = 0
    CHARGING = 1
    CHARGED = 2
    LOW_POWER = 3
    SHUTDOWN = 4


@dataclass(frozen=True)
class LogSpec:
    group: str
    name: str
    type_code: LogType


LOG_SPECS: tuple[LogSpec, ...] = (
    LogSpec("stateEstimate", "x", LogType.FLOAT),
    LogSpec("stateEstimate", "y", LogType.FLOAT),
    LogSpec("stateEstimate", "z", LogType.FLOAT),
    LogSpec("stateEstimate", "vx", LogType.FLOAT),
    LogSpec("stateEstimate", "vy", LogType.FLOAT),
    LogSpec("stateEstimate", "vz", LogType.FLOAT),
    LogSpec("stateEstimate", "roll", LogType.FLOAT),
    LogSpec("stateEstimate", "pitch", LogType.FLOAT),
    LogSpec("stateEstimate", "yaw", LogType.FLOAT),
    LogSpec("stateEstimate", "qx", LogType.FLOAT),
    LogSpec("stateEstimate", "qy", LogType.FLOAT),
    LogSpec("stateEstimate", "qz", LogType.FLOAT),
    LogSpec("stateEstimate", "qw", LogType.FLOAT),
    LogSpec("pm", "vbat", LogType.FLOAT),
    LogSpec("pm", "batteryLevel", LogType.UINT8),
    LogSpec("pm", "state", LogType.INT8),
    LogSpec("supervisor", "info", LogType.UINT16),
    LogSpec("sys", "canfly", LogType.UINT8),
    LogSpec("sys", "isFlying", LogType.UINT8),
    LogSpec("sys", "isTumbled", LogType.UINT8),
    LogSpec("radio", "rssi", LogType.UINT8),
    LogSpec("locSrv", "x", LogType.FLOAT),
    LogSpec("locSrv", "y", LogType.FLOAT),
    LogSpec("locSrv", "z", LogType.FLOAT),
    LogSpec("kalman", "varPX", LogType.FLOAT),
    LogSpec("kalman", "varPY", LogType.FLOAT),
    LogSpec("kalman", "varPZ", LogType.FLOAT),
)


class LogToc(Toc):
    """The log TOC: its info reply also gives the firmware's block and operation limits."""

    def info_tail(self) -> bytes:
        return struct.pack("<BB", LOG_MAX_BLOCKS, LOG_MAX_OPS)


LOG_TOC = LogToc(Port.LOG, [TocItem(spec.group, spec.name, spec.type_code) for spec in LOG_SPECS])
COLUMN = LOG_TOC.index_of


def log_values(
    positions_m: np.ndarray,
    velocities_mps: np.ndarray,
    battery_v: np.ndarray,
    battery_fraction: np.ndarray,
    battery_low: np.ndarray,
    supervisor_info: np.ndarray,
    external_positions_m: np.ndarray,
    position_variance_m2: np.ndarray | None = None,
) -> np.ndarray:
    """Every log variable of every vehicle: ``(N, V)``, columns in TOC order.

    ``supervisor_info`` is the firmware's ``supervisor.info`` bitfield of
    each vehicle; the ``sys`` variables are derived from it as the firmware
    does. ``positions_m`` / ``velocities_mps`` are the estimates (what
    ``stateEstimate`` reports), ``position_variance_m2`` the Kalman filter's
    position variances (``kalman.varPX/Y/Z``; zero if not given).
    """
    count = len(positions_m)
    values = np.zeros((count, len(LOG_SPECS)))
    values[:, COLUMN["stateEstimate.x"] : COLUMN["stateEstimate.z"] + 1] = positions_m
    values[:, COLUMN["stateEstimate.vx"] : COLUMN["stateEstimate.vz"] + 1] = velocities_mps
    values[:, COLUMN["stateEstimate.qw"]] = 1.0
    values[:, COLUMN["pm.vbat"]] = battery_v
    values[:, COLUMN["pm.batteryLevel"]] = np.clip(np.round(battery_fraction * 100.0), 0, 100)
    values[:, COLUMN["pm.state"]] = np.where(battery_low, PmState.LOW_POWER, PmState.BATTERY)
    info = supervisor_info.astype(np.int64)
    values[:, COLUMN["supervisor.info"]] = info
    values[:, COLUMN["sys.canfly"]] = (info >> 3) & 1
    values[:, COLUMN["sys.isFlying"]] = (info >> 4) & 1
    values[:, COLUMN["sys.isTumbled"]] = (info >> 5) & 1
    values[:, COLUMN["radio.rssi"]] = RSSI_DBM
    values[:, COLUMN["locSrv.x"] : COLUMN["locSrv.z"] + 1] = external_positions_m
    if position_variance_m2 is not None:
        values[:, COLUMN["kalman.varPX"] : COLUMN["kalman.varPZ"] + 1] = position_variance_m2
    return values
