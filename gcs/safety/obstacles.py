"""The obstacle rule: no vehicle enters an obstacle, grown by its radius and ``safety.obstacle_margin_m``.

Each vehicle's *exclusion zone* around an obstacle is the obstacle grown by
the vehicle's ``radius_m`` plus ``safety.obstacle_margin_m``; ``gap`` is the
signed distance from the vehicle to that zone and ``n`` its outward normal
(:mod:`gcs.obstacles`). The rule bounds how fast a setpoint may close each
gap: ``n . v >= -c_max(gap)``, where ``c_max`` is the speed at which a vehicle
flying on for the response time ``T`` and then braking at ``A`` stops at the
zone's surface (``c T + c^2 / (2 A) = gap``, the separation guard's braking
model with a fixed surface). Since ``T`` is at least one period,
``c_max * period <= gap``: one period ahead the vehicle is still outside
(the zone is convex, so its signed distance grows at least along ``n``).

Each half-space is written as a per-axis velocity box that lies inside it:
on every axis ``i`` with ``n_i != 0`` the velocity into the obstacle is at
most ``a = c_max / |n|_1`` (``v_i >= -a`` where ``n_i > 0``, ``v_i <= a``
where ``n_i < 0``); summed, ``n . v >= -a |n|_1 = -c_max``. Every axis gets
the same share, so an axis nearly along the surface (small ``n_i``) is not
pinned. The box intersects with the geofence's box, and every rule after
the geofence, which keeps its setpoints inside that box, keeps them out of
the obstacles too. (Right at a zone's surface a box inside the half-space
cannot allow sliding along a face slanted to the axes; the obstacle field
keeps the vehicles off the surface.) Zero velocity is always inside the box. A vehicle already inside a
zone may not go deeper into it and is sent out through its nearest face at
``exit_speed_mps`` (the geofence's return speed).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.safety.errors import SafetySetupError


@dataclass(frozen=True)
class ObstacleBounds:
    """One tick of the obstacle rule, per vehicle: velocity bounds ``(N, 3)`` and who is inside a zone.

    ``exit_mps`` is the velocity out of the deepest zone (zero outside every zone);
    ``deepest`` the index of that obstacle and ``depth_m`` how far inside it the vehicle is.
    """

    low_mps: np.ndarray
    high_mps: np.ndarray
    inside: np.ndarray
    exit_mps: np.ndarray
    deepest: np.ndarray
    depth_m: np.ndarray


@dataclass(frozen=True, eq=False)
class ObstacleExclusion:
    """The obstacles and how they are kept out of.

    ``clearance_m`` ``(N,)``: each vehicle's radius plus the margin, what its
    zones add to the obstacles. ``brake_decel_mps2`` (``A``) and
    ``response_s`` (``T``, at least ``period_s``) make the approach speed.
    """

    obstacles: ObstacleSet
    clearance_m: np.ndarray
    period_s: float
    brake_decel_mps2: float
    response_s: float
    exit_speed_mps: float

    def __post_init__(self) -> None:
        if not self.response_s >= self.period_s:
            raise SafetySetupError(f"obstacle rule: response_s {self.response_s!r} must be at least the period {self.period_s!r}")
        if not self.brake_decel_mps2 > 0.0:
            raise SafetySetupError(f"obstacle rule: brake_decel_mps2 must be > 0, got {self.brake_decel_mps2!r}")

    def gaps(self, positions_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance of every vehicle to each of its zones ``(N, M)``, and the outward normals ``(N, M, 3)``."""
        distance_m, normal = self.obstacles.distance_and_normal(positions_m)
        return distance_m - np.asarray(self.clearance_m, dtype=float)[..., None], normal

    def approach_speed_mps(self, gap_m: np.ndarray) -> np.ndarray:
        """``c_max``: the closing speed from which a vehicle ``gap_m`` out still stops at the surface (0 at or inside it)."""
        a, t = self.brake_decel_mps2, self.response_s
        gap = np.maximum(gap_m, 0.0)
        return 2.0 * a * gap / (a * t + np.sqrt((a * t) ** 2 + 2.0 * a * gap))  # -A T + sqrt((A T)^2 + 2 A gap), without cancellation

    def bounds(self, positions_m: np.ndarray) -> ObstacleBounds:
        """The velocity box of every vehicle ``(N, 3)`` (NaN positions: unbounded) and who is inside a zone."""
        positions = np.asarray(positions_m, dtype=float)
        known = np.all(np.isfinite(positions), axis=-1)
        gap_m, normal = self.gaps(np.where(known[..., None], positions, 0.0))
        normal = np.where(known[..., None, None], normal, 0.0)  # an unknown position is not bounded
        gap_m = np.where(known[..., None], gap_m, 0.0)
        # a = c / |n|_1 per obstacle: v_i >= -a where n_i > 0, v_i <= a where n_i < 0
        l1 = np.sum(np.abs(normal), axis=-1)
        share = self.approach_speed_mps(gap_m) / np.where(l1 > 0.0, l1, 1.0)  # (N, M)
        low = np.max(np.where(normal > 0.0, -share[..., None], -np.inf), axis=-2, initial=-np.inf)
        high = np.min(np.where(normal < 0.0, share[..., None], np.inf), axis=-2, initial=np.inf)
        inside = np.any(gap_m < 0.0, axis=-1) & known
        deepest = np.argmin(gap_m, axis=-1) if gap_m.shape[-1] else np.zeros(gap_m.shape[:-1], dtype=int)
        out = np.take_along_axis(normal, deepest[..., None, None], axis=-2)[..., 0, :] if gap_m.shape[-1] else np.zeros(positions.shape)
        exit_mps = np.where(inside[..., None], self.exit_speed_mps * out, 0.0)
        depth_m = -np.min(gap_m, axis=-1, initial=np.inf)
        return ObstacleBounds(low, high, inside, exit_mps, deepest, depth_m)

    def violations(self, positions_m: np.ndarray) -> np.ndarray:
        """``(N,)`` True where a vehicle is inside one of its zones."""
        gap_m, _ = self.gaps(positions_m)
        return np.any(gap_m < 0.0, axis=-1)
