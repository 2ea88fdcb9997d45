"""Landing spots: where each vehicle of a landing wave touches down.

A landing is straight down, so a vehicle lands at its own ``(x, y)`` unless
that spot is taken. A spot is *clear* for a vehicle when it is

* inside the geofence (seen from above: its x-y box),
* outside every obstacle's footprint seen from above, each obstacle grown
  by that vehicle's clearance (its radius plus ``safety.obstacle_margin_m``,
  as the supervisor's obstacle rule grows it), and
* farther than ``clearance_m`` (the waves' conflict distance,
  :func:`gcs.safety.waves.conflict_distance_m`) from every vehicle on the
  ground and from every other spot of the plan.

:func:`plan_landing_spots` keeps every vehicle whose own spot is clear, the
lower of two vehicles whose spots conflict first (the lower one lands first,
:func:`gcs.safety.waves.landing_waves`), and gives each of the others the
nearest clear candidate on rings of offsets around it, taking the spots
already given into account; a moved vehicle's spot also keeps the clearance
from the vehicles still hovering (``hovering_m``: later waves), so it does
not descend in the column of one still up or past one below it, and the way
there at its current height is clear of every obstacle. No clear spot
within the fence: :class:`NoClearSpot`, naming the vehicle.

Candidates lie on rings ``RING_STEP_FRACTION * clearance_m`` apart, so the
spot chosen is the nearest clear one to within that step. Vectorised: the
candidates of one vehicle are tested as arrays, band by band of growing
radius (stopping at the first band with a clear one); the loop is over the
vehicles that have to move (few), never over candidates or pairs. Pure:
arrays in, arrays out.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.safety.errors import SafetyError, SafetyInputError
from gcs.safety.geofence import Geofence
from gcs.safety.pairs import cross_pairs, pairs_within
from gcs.safety.waves import maximal_independent

RING_STEP_FRACTION = 0.25
"""Spacing of the candidate rings (and of the points on each ring), as a fraction of ``clearance_m``."""
PATH_SAMPLES = 24
"""Points checked along the way from a vehicle to a candidate spot (obstacles on the way)."""
WAY_CHECK_CHUNK = 16
"""Candidates whose way is checked at once (nearest first; the first chunk with a clear way ends the search)."""
FIRST_BAND_M = 1.0
"""Candidates are tested band by band: out to this radius first, then each band twice as far out."""


class SpotReason(enum.StrEnum):
    """Why a vehicle's landing spot is not below it (``CLEAR``: it is)."""

    CLEAR = "clear"
    OBSTACLE = "obstacle"  # above an obstacle's (grown) footprint
    GROUNDED_VEHICLE = "grounded_vehicle"  # within the clearance of a vehicle on the ground
    OTHER_SPOT = "other_spot"  # within the clearance of another vehicle's spot (a lower one's, landing first)
    OUTSIDE_FENCE = "outside_fence"  # outside the geofence seen from above


class NoClearSpot(SafetyError):
    """No clear landing spot for ``vehicle_id`` within the geofence."""

    def __init__(self, vehicle_id: str, reason: SpotReason) -> None:
        super().__init__(f"{vehicle_id}: no clear landing spot within the geofence (its own spot: {reason.value})")
        self.vehicle_id = vehicle_id
        self.reason = reason


@dataclass(frozen=True)
class LandingSpots:
    """The plan: ``spots_xy_m`` ``(K, 2)``, which vehicles must move there first (``moved``, ``(K,)``) and why."""

    spots_xy_m: np.ndarray
    moved: np.ndarray
    reasons: tuple[SpotReason, ...]


def _flat(points_xy_m: np.ndarray) -> np.ndarray:
    """``(P, 2)`` -> ``(P, 3)`` at height 0 (the pair searches are 3-D)."""
    points = np.asarray(points_xy_m, dtype=float).reshape(-1, 2)
    return np.concatenate([points, np.zeros((points.shape[0], 1))], axis=1)


def _xy(points_m: np.ndarray | None, name: str) -> np.ndarray:
    """The finite x-y of ``(P, 2)`` or ``(P, 3)`` points (rows with a NaN are left out: nothing known there)."""
    if points_m is None:
        return np.empty((0, 2))
    points = np.asarray(points_m, dtype=float)
    if points.size == 0:
        return np.empty((0, 2))
    if points.ndim != 2 or points.shape[1] not in (2, 3):
        raise SafetyInputError(f"{name} must have shape (P, 2) or (P, 3), got {points.shape}")
    points = points[:, :2]
    return points[np.all(np.isfinite(points), axis=1)]


def _near(points_xy_m: np.ndarray, taken_xy_m: np.ndarray, clearance_m: float) -> np.ndarray:
    """``(C,)`` True where a point is at most ``clearance_m`` from one of ``taken_xy_m``."""
    near = np.zeros(points_xy_m.shape[0], dtype=bool)
    if taken_xy_m.shape[0]:
        sources, _, _ = cross_pairs(_flat(points_xy_m), _flat(taken_xy_m), clearance_m)
        near[sources] = True
    return near


class _Rings:
    """Candidate offsets on rings ``step_m`` apart (points about ``step_m`` apart on each), nearest first,
    out to ``reach_m``, in bands of growing radius (``FIRST_BAND_M``, then doubling), each built once when first asked for."""

    def __init__(self, step_m: float, reach_m: float) -> None:
        self.step_m = step_m
        self.rings = max(1, math.ceil(reach_m / step_m))
        self._bands: list[np.ndarray] = []

    def _ring_limits(self) -> list[int]:
        """The last ring (exclusive) of every band."""
        limits: list[int] = []
        radius_m = FIRST_BAND_M
        while True:
            last = min(self.rings, max(1, math.floor(radius_m / self.step_m)))
            if not limits or last > limits[-1]:
                limits.append(last)
            if last >= self.rings:
                return limits
            radius_m *= 2.0

    def bands(self) -> Iterator[np.ndarray]:
        """The bands' offsets ``(C, 2)``, nearest band first; within a band by radius, then angle from east."""
        limits = self._ring_limits()
        for number, last in enumerate(limits):
            if number == len(self._bands):
                first = limits[number - 1] if number else 0
                self._bands.append(self._offsets(first, last))
            yield self._bands[number]

    def _offsets(self, first: int, last: int) -> np.ndarray:
        radii_m = self.step_m * np.arange(first + 1, last + 1)
        counts = np.maximum(8, np.ceil(2.0 * np.pi * radii_m / self.step_m).astype(np.int64))
        ring = np.repeat(np.arange(radii_m.size), counts)
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        angle = 2.0 * np.pi * (np.arange(ring.size) - starts[ring]) / counts[ring]
        radius = radii_m[ring]
        return np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)


class _Footprints:
    """The obstacles' footprints and volumes grown by each distinct vehicle clearance (built once per clearance)."""

    def __init__(self, obstacles: ObstacleSet | None) -> None:
        self._obstacles = obstacles if obstacles is not None and len(obstacles) else None
        self._grown: dict[float, ObstacleSet] = {}

    def _grown_by(self, clearance_m: float) -> ObstacleSet | None:
        if self._obstacles is None:
            return None
        if clearance_m not in self._grown:
            self._grown[clearance_m] = self._obstacles.inflated(clearance_m)
        return self._grown[clearance_m]

    def covered(self, points_xy_m: np.ndarray, clearance_m: float) -> np.ndarray:
        """``(C,)`` True where a point is in a grown footprint."""
        grown = self._grown_by(clearance_m)
        if grown is None:
            return np.zeros(points_xy_m.shape[0], dtype=bool)
        return np.any(grown.covers_xy(points_xy_m), axis=-1)

    def blocks_way(self, start_m: np.ndarray, ends_xy_m: np.ndarray, clearance_m: float) -> np.ndarray:
        """``(C,)`` True where the straight way from ``start_m`` to an end (at the start's height) enters a grown obstacle.

        An obstacle the vehicle is already inside does not block (the supervisor's obstacle rule sends it out);
        only the obstacles within reach of the ways are measured.
        """
        grown = self._grown_by(clearance_m)
        if grown is None or not ends_xy_m.shape[0]:
            return np.zeros(ends_xy_m.shape[0], dtype=bool)
        reach_m = float(np.max(np.linalg.norm(ends_xy_m - start_m[:2], axis=-1)))
        half_diagonal_m = np.linalg.norm(grown.half_extent_m[:, :2], axis=-1) + grown.clearance_m
        near = np.linalg.norm(grown.centre_m[:, :2] - start_m[:2], axis=-1) <= reach_m + half_diagonal_m
        if not near.any():
            return np.zeros(ends_xy_m.shape[0], dtype=bool)
        shapes = tuple(shape for shape, kept in zip(grown.shapes, near.tolist(), strict=True) if kept)
        grown = ObstacleSet(shapes, grown.centre_m[near], grown.half_extent_m[near], grown.cylinder[near], grown.clearance_m)
        fractions = np.linspace(0.0, 1.0, PATH_SAMPLES)
        ways_xy = start_m[:2] + fractions[None, :, None] * (ends_xy_m[:, None, :] - start_m[:2])
        ways = np.concatenate([ways_xy, np.full((*ways_xy.shape[:2], 1), start_m[2])], axis=-1)
        entering = (grown.signed_distance_m(ways) < 0.0) & (grown.signed_distance_m(start_m) >= 0.0)
        return np.any(entering, axis=(-2, -1))


def plan_landing_spots(
    positions_m: np.ndarray,
    vehicle_ids: Sequence[str],
    *,
    fence: Geofence,
    clearance_m: float,
    grounded_m: np.ndarray | None = None,
    hovering_m: np.ndarray | None = None,
    obstacles: ObstacleSet | None = None,
    obstacle_clearance_m: float | Sequence[float] | np.ndarray = 0.0,
    step_m: float | None = None,
    move_margin_m: float = 0.0,
) -> LandingSpots:
    """Each vehicle's landing spot (see the module docstring).

    Args:
        positions_m: the landing vehicles, ``(K, 3)`` (finite).
        vehicle_ids: their names, for :class:`NoClearSpot`.
        fence: the geofence (its x-y box bounds every spot).
        clearance_m: the least horizontal distance between two spots, and
            between a spot and a vehicle on the ground (exclusive).
        grounded_m: the vehicles on the ground, ``(G, 2)`` or ``(G, 3)``.
        hovering_m: the vehicles still in the air that land later, ``(H, 2)``
            or ``(H, 3)``: a moved spot keeps ``clearance_m`` from them too.
        obstacles: the mission's obstacles (as given; grown here).
        obstacle_clearance_m: what each vehicle's zones add to the
            obstacles, a number or ``(K,)``.
        step_m: spacing of the candidate rings; default
            ``RING_STEP_FRACTION * clearance_m``.
        move_margin_m: a moved spot keeps this much more than ``clearance_m``
            from the others and than its obstacle clearance from the
            obstacles (room for a vehicle that stops short of its spot).
    """
    positions = np.asarray(positions_m, dtype=float)
    if positions.ndim != 2 or positions.shape[1] != 3:
        raise SafetyInputError(f"positions_m must have shape (K, 3), got {positions.shape}")
    count = positions.shape[0]
    ids = tuple(str(vehicle_id) for vehicle_id in vehicle_ids)
    if len(ids) != count:
        raise SafetyInputError(f"{len(ids)} vehicle ids for {count} positions")
    if not np.all(np.isfinite(positions)):
        raise SafetyInputError("positions_m must be finite (a landing spot needs the vehicle's position)")
    if not (math.isfinite(clearance_m) and clearance_m > 0.0):
        raise SafetyInputError(f"clearance_m must be a positive finite number, got {clearance_m!r}")
    step = RING_STEP_FRACTION * clearance_m if step_m is None else float(step_m)
    if not (math.isfinite(step) and step > 0.0):
        raise SafetyInputError(f"step_m must be a positive finite number, got {step_m!r}")
    if not (math.isfinite(move_margin_m) and move_margin_m >= 0.0):
        raise SafetyInputError(f"move_margin_m must be a finite number >= 0, got {move_margin_m!r}")
    clearances = np.broadcast_to(np.asarray(obstacle_clearance_m, dtype=float), (count,))
    grounded, hovering = _xy(grounded_m, "grounded_m"), _xy(hovering_m, "hovering_m")
    footprints = _Footprints(obstacles)
    low_xy, high_xy = np.asarray(fence.low_m[:2], dtype=float), np.asarray(fence.high_m[:2], dtype=float)
    own_xy = positions[:, :2]

    def outside(points_xy: np.ndarray) -> np.ndarray:
        return np.any((points_xy < low_xy) | (points_xy > high_xy), axis=-1)

    on_obstacle = np.zeros(count, dtype=bool)
    for value in np.unique(clearances).tolist():  # one footprint test per distinct clearance (one, for a uniform fleet)
        sharing = clearances == value
        on_obstacle[sharing] = footprints.covered(own_xy[sharing], value)
    fence_out = outside(own_xy)
    on_grounded = _near(own_xy, grounded, clearance_m)
    alone = ~on_obstacle & ~fence_out & ~on_grounded

    # of the vehicles clear on their own, keep the lower of each conflicting pair (then the lower index)
    order = np.lexsort((np.arange(count), positions[:, 2]))
    pairs = pairs_within(_flat(own_xy[order]), clearance_m)
    kept = np.zeros(count, dtype=bool)
    kept[order] = maximal_independent(alone[order], pairs.first, pairs.second)
    spots = own_xy.copy()
    causes = (SpotReason.CLEAR, SpotReason.OBSTACLE, SpotReason.GROUNDED_VEHICLE, SpotReason.OUTSIDE_FENCE, SpotReason.OTHER_SPOT)
    cause = np.select([kept, on_obstacle, on_grounded, fence_out], [0, 1, 2, 3], default=4)  # the first that holds
    reasons = tuple(causes[code] for code in cause.tolist())

    movers = order[~kept[order]]  # lowest first, as they land
    if movers.size:
        corners_xy = np.array([[low_xy[0], low_xy[1]], [low_xy[0], high_xy[1]], [high_xy[0], low_xy[1]], [high_xy[0], high_xy[1]]])
        reach_m = float(np.max(np.linalg.norm(own_xy[movers, None, :] - corners_xy, axis=-1)))  # every spot of the fence is this near
        rings = _Rings(step, reach_m)
        taken = [own_xy[kept], grounded, hovering]
        for index in movers.tolist():
            taken_xy = np.concatenate(taken)
            spot = _nearest_clear(
                positions[index],
                rings,
                taken_xy,
                clearance_m + move_margin_m,
                float(clearances[index]) + move_margin_m,
                footprints,
                outside,
            )
            if spot is None:
                raise NoClearSpot(ids[index], reasons[index])
            spots[index] = spot
            taken.append(spot[None])
    moved = ~kept
    spots.flags.writeable = False
    moved.flags.writeable = False
    return LandingSpots(spots, moved, reasons)


def _nearest_clear(
    position_m: np.ndarray,
    rings: _Rings,
    taken_xy_m: np.ndarray,
    clearance_m: float,
    obstacle_clearance_m: float,
    footprints: _Footprints,
    outside: Callable[[np.ndarray], np.ndarray],
) -> np.ndarray | None:
    """The first clear candidate around ``position_m`` (band by band, nearest first), or ``None``."""
    for offsets_m in rings.bands():
        candidates = position_m[:2] + offsets_m
        clear = ~outside(candidates)
        clear[clear] = ~footprints.covered(candidates[clear], obstacle_clearance_m)
        clear[clear] = ~_near(candidates[clear], taken_xy_m, clearance_m)
        open_spots = candidates[clear]
        for first in range(0, open_spots.shape[0], WAY_CHECK_CHUNK):  # the dearer way check, nearest first, a chunk at a time
            chunk = open_spots[first : first + WAY_CHECK_CHUNK]
            way_clear = ~footprints.blocks_way(position_m, chunk, obstacle_clearance_m)
            if way_clear.any():
                return chunk[int(np.argmax(way_clear))].copy()
    return None
