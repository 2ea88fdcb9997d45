"""The one place the GCS converts between world ENU and a vehicle's local NED.

World frame: ENU (x east, y north, z up), bodies FLU (forward, left, up).
MAVLink local frame: NED (x north, y east, z down), bodies FRD (forward,
right, down), relative to the vehicle's local origin, which sits at
``origin_enu_m`` in the world. Quaternions are (w, x, y, z), rotating body to
frame.
"""

from __future__ import annotations

import math

import numpy as np

_SWAP = np.array([1, 0, 2])
_SIGN = np.array([1.0, 1.0, -1.0])
_HALF_SQRT2 = math.sqrt(0.5)

NED_TO_ENU = np.array([0.0, _HALF_SQRT2, _HALF_SQRT2, 0.0])
"""The rotation taking NED axes to ENU (180 degrees about the north-east diagonal)."""
FLU_TO_FRD = np.array([0.0, 1.0, 0.0, 0.0])
"""The rotation between FLU and FRD bodies (180 degrees about x; its own inverse)."""


def enu_to_ned(vectors_enu: np.ndarray) -> np.ndarray:
    """ENU vectors (..., 3) in NED: (north, east, down) = (y, x, -z)."""
    return np.asarray(vectors_enu, dtype=float)[..., _SWAP] * _SIGN


def ned_to_enu(vectors_ned: np.ndarray) -> np.ndarray:
    """NED vectors (..., 3) in ENU (the same swap: it is its own inverse)."""
    return np.asarray(vectors_ned, dtype=float)[..., _SWAP] * _SIGN


def world_to_local_ned(positions_enu_m: np.ndarray, origin_enu_m: np.ndarray) -> np.ndarray:
    """World ENU positions as offsets in the vehicle's local NED frame."""
    return enu_to_ned(np.asarray(positions_enu_m, dtype=float) - np.asarray(origin_enu_m, dtype=float))


def local_ned_to_world(positions_ned_m: np.ndarray, origin_enu_m: np.ndarray) -> np.ndarray:
    """Local NED positions of a vehicle in the world ENU frame."""
    return np.asarray(origin_enu_m, dtype=float) + ned_to_enu(positions_ned_m)


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of (w, x, y, z) quaternions (..., 4)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def attitude_ned_to_enu(q_ned_frd: np.ndarray) -> np.ndarray:
    """A MAVLink attitude (FRD body in NED) as an FLU body in ENU."""
    return quaternion_multiply(quaternion_multiply(NED_TO_ENU, q_ned_frd), FLU_TO_FRD)


def attitude_enu_to_ned(q_enu_flu: np.ndarray) -> np.ndarray:
    """An FLU body attitude in ENU as a MAVLink attitude (FRD body in NED)."""
    return quaternion_multiply(quaternion_multiply(_conjugate(NED_TO_ENU), q_enu_flu), _conjugate(FLU_TO_FRD))


def euler_to_quaternion(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """Aerospace (z-y-x) Euler angles as a quaternion (w, x, y, z)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def quaternion_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (z-y-x, radians) of a quaternion (w, x, y, z)."""
    w, x, y, z = (float(value) for value in np.asarray(q, dtype=float) / np.linalg.norm(q))
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw
