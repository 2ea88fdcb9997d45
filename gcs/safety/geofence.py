"""The geofence: an axis-aligned box inside the arena, and what it allows.

The fence is the arena shrunk by ``geofence_margin_m`` on every side, its
bottom raised to at least ``floor_m`` above the arena floor, and its top
lowered to ``ceiling_m`` above the arena floor when a ceiling is set.

Velocity bounds: a vehicle at ``x`` may fly any ``v`` with ``x + v * period``
inside the fence, per axis. A vehicle already outside on an axis may not move
further out on it (but may move in). Zero velocity is always allowed, so the
bounds are never empty.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.safety.errors import SafetySetupError

_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Geofence:
    """The fence box ``[low_m, high_m]`` in world ENU metres."""

    low_m: np.ndarray  # (3,)
    high_m: np.ndarray  # (3,)

    @classmethod
    def from_config(cls, arena: ArenaConfig, safety: SafetyConfig) -> Geofence:
        arena_low = np.array(arena.min_m, dtype=float)
        arena_high = np.array(arena.max_m, dtype=float)
        low = arena_low + safety.geofence_margin_m
        high = arena_high - safety.geofence_margin_m
        low[2] = max(low[2], arena_low[2] + safety.floor_m)
        if safety.ceiling_m is not None:
            high[2] = min(high[2], arena_low[2] + safety.ceiling_m)
        for axis, name in enumerate(_AXES):
            if not high[axis] > low[axis]:
                raise SafetySetupError(
                    f"geofence is empty along {name}: {low[axis]:.3f} m .. {high[axis]:.3f} m "
                    f"(arena {arena_low[axis]} .. {arena_high[axis]} m, geofence_margin_m {safety.geofence_margin_m}, "
                    f"floor_m {safety.floor_m}, ceiling_m {safety.ceiling_m})"
                )
        low.flags.writeable = False
        high.flags.writeable = False
        return cls(low_m=low, high_m=high)

    @property
    def centre_m(self) -> np.ndarray:
        return (self.low_m + self.high_m) / 2.0

    def outside(self, positions_m: np.ndarray, *, floor: bool = True) -> np.ndarray:
        """``(N,)`` True where a position is outside the fence (NaN positions are not).

        ``floor=False`` leaves the floor out: a vehicle taking off or landing
        passes below it on its way from or to the ground.
        """
        low = self.low_m if floor else np.array([self.low_m[0], self.low_m[1], -np.inf])
        return np.any((positions_m < low) | (positions_m > self.high_m), axis=-1)

    def why_outside(self, point_m: np.ndarray | tuple[float, float, float]) -> str | None:
        """Why one point is outside the fence (naming the axis, the value and the bounds), or ``None`` inside."""
        point = np.asarray(point_m, dtype=float).reshape(3)
        for axis, name in enumerate(_AXES):
            value, low, high = float(point[axis]), float(self.low_m[axis]), float(self.high_m[axis])
            if not low <= value <= high:
                where = "below the floor margin" if axis == 2 and value < low else "outside the fence"
                return f"{name} {value:.2f} m is {where} ({name} must be within {low:.2f} .. {high:.2f} m)"
        return None

    def nearest_inside_m(self, positions_m: np.ndarray) -> np.ndarray:
        """The closest point of the fence to every position."""
        return np.clip(positions_m, self.low_m, self.high_m)

    def velocity_bounds(self, positions_m: np.ndarray, period_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Per-axis velocity bounds ``(low, high)``, ``(N, 3)`` each, with ``low <= 0 <= high``."""
        low = np.minimum((self.low_m - positions_m) / period_s, 0.0)
        high = np.maximum((self.high_m - positions_m) / period_s, 0.0)
        return low, high

    def return_velocity(self, positions_m: np.ndarray, speed_mps: float, period_s: float) -> np.ndarray:
        """Velocities toward the nearest inside point at ``speed_mps``, never overshooting it in one period."""
        offset = self.nearest_inside_m(positions_m) - positions_m
        distance = np.linalg.norm(offset, axis=-1, keepdims=True)
        speed = np.minimum(speed_mps, distance / period_s)
        with np.errstate(divide="ignore", invalid="ignore"):
            direction = np.where(distance > 0.0, offset / distance, 0.0)
        return direction * speed
