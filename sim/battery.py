"""A vectorised LiPo battery: charge drains with the power the motors draw.

Power is measured relative to hover. By momentum theory a rotor's power grows
as thrust ** 1.5, so a vehicle accelerating (thrust above its weight) drains
faster than one hovering; ``capacity_s`` is the hover endurance from full.
The terminal voltage follows a LiPo open-circuit curve of the remaining charge
and sags with the load. All functions work on arrays of any shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.errors import SimConfigError

_OPEN_CIRCUIT_FRACTION = np.array([0.0, 0.05, 0.10, 0.20, 0.40, 0.60, 0.80, 0.95, 1.0])
_OPEN_CIRCUIT_CELL_V = np.array([3.00, 3.45, 3.60, 3.68, 3.75, 3.82, 3.95, 4.10, 4.20])


@dataclass(frozen=True)
class BatteryParams:
    """A battery pack.

    Attributes:
        capacity_s: hover endurance from full charge, in seconds.
        cell_count: cells in series (a Crazyflie: 1).
        idle_load: power drawn while armed on the ground, relative to hover.
        sag_cell_v: voltage drop per cell at hover load (internal resistance).
        low_fraction: below this the vehicle's own failsafe lands it.
    """

    capacity_s: float = 420.0
    cell_count: int = 1
    idle_load: float = 0.05
    sag_cell_v: float = 0.15
    low_fraction: float = 0.05

    def __post_init__(self) -> None:
        if not (math.isfinite(self.capacity_s) and self.capacity_s > 0):
            raise SimConfigError(f"BatteryParams.capacity_s must be > 0, got {self.capacity_s!r}")
        if not (isinstance(self.cell_count, int) and self.cell_count >= 1):
            raise SimConfigError(f"BatteryParams.cell_count must be an integer >= 1, got {self.cell_count!r}")
        if not 0 <= self.idle_load <= 1:
            raise SimConfigError(f"BatteryParams.idle_load must be in [0, 1], got {self.idle_load!r}")
        if not self.sag_cell_v >= 0:
            raise SimConfigError(f"BatteryParams.sag_cell_v must be >= 0, got {self.sag_cell_v!r}")
        if not 0 <= self.low_fraction < 1:
            raise SimConfigError(f"BatteryParams.low_fraction must be in [0, 1), got {self.low_fraction!r}")


def thrust_load(accel_mps2: np.ndarray, gravity_mps2: float) -> np.ndarray:
    """Motor power relative to hover for world accelerations ``accel_mps2`` (..., 3).

    The thrust balances gravity plus the acceleration; power ~ thrust ** 1.5.
    """
    thrust = np.array(accel_mps2, dtype=float)
    thrust[..., 2] += gravity_mps2
    # (|thrust| / g) ** 1.5 == (|thrust|^2 / g^2) ** 0.75
    return (np.einsum("...i,...i->...", thrust, thrust) / (gravity_mps2 * gravity_mps2)) ** 0.75


def drain(fraction: np.ndarray, load: np.ndarray, dt_s: float, params: BatteryParams) -> np.ndarray:
    """The charge fraction after drawing ``load`` (relative to hover) for ``dt_s``."""
    return np.clip(np.asarray(fraction, dtype=float) - np.asarray(load, dtype=float) * (dt_s / params.capacity_s), 0.0, 1.0)


def voltage_v(fraction: np.ndarray, load: np.ndarray, params: BatteryParams) -> np.ndarray:
    """Terminal voltage of the pack at charge ``fraction`` under ``load``."""
    open_circuit_v = np.interp(np.asarray(fraction, dtype=float), _OPEN_CIRCUIT_FRACTION, _OPEN_CIRCUIT_CELL_V)
    return params.cell_count * (open_circuit_v - params.sag_cell_v * np.asarray(load, dtype=float))
