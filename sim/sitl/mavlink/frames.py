"""Vehicle-side frames: the simulator's world ENU as the autopilot reports it.

The SITL vehicle stands in for the autopilot, a separate program from the
GCS, so it has its own conversion (the GCS converts in
``drivers/mavlink/frames.py`` only). Local NED is x north, y east, z down,
relative to the vehicle's local origin; geodetic positions come from a flat
earth around a reference point, as an autopilot's local tangent plane does.
"""

from __future__ import annotations

import math

import numpy as np

EARTH_RADIUS_M = 6_378_137.0

WORLD_ORIGIN_LAT_DEG = 47.397742
WORLD_ORIGIN_LON_DEG = 8.545594
WORLD_ORIGIN_ALT_M = 488.0
"""Geodetic position of the world origin (PX4 SITL's default home, Zurich)."""

_SWAP = np.array([1, 0, 2])
_SIGN = np.array([1.0, 1.0, -1.0])


def enu_to_ned(vectors_enu: np.ndarray) -> np.ndarray:
    """ENU vectors (..., 3) as NED: (north, east, down) = (y, x, -z)."""
    return np.asarray(vectors_enu, dtype=float)[..., _SWAP] * _SIGN


def ned_to_enu(vectors_ned: np.ndarray) -> np.ndarray:
    """NED vectors (..., 3) as ENU (the same swap; it is its own inverse)."""
    return np.asarray(vectors_ned, dtype=float)[..., _SWAP] * _SIGN


def ned_to_geodetic(
    positions_ned: np.ndarray, reference_lat_deg: float, reference_lon_deg: float, reference_alt_m: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Latitude, longitude (degrees) and altitude AMSL (m) of NED offsets from a reference."""
    positions_ned = np.asarray(positions_ned, dtype=float)
    lat_deg = reference_lat_deg + np.degrees(positions_ned[..., 0] / EARTH_RADIUS_M)
    lon_deg = reference_lon_deg + np.degrees(positions_ned[..., 1] / (EARTH_RADIUS_M * math.cos(math.radians(reference_lat_deg))))
    return lat_deg, lon_deg, reference_alt_m - positions_ned[..., 2]
