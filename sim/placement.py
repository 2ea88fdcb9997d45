"""Where vehicles start on the arena floor: a grid, or random spots a least distance apart and outside keep-out footprints.

One implementation for the mission (vehicles the mission file does not
place), the SITL fleets (MAVLink, Crazyflie) and their command lines. The
footprints (:class:`FloorFootprints`) are plain data: whoever knows the
obstacles hands them over, already grown by the clearance a start needs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sim.errors import SimConfigError


class PlacementError(SimConfigError):
    """The vehicles do not fit on the arena floor with the required spacing."""


CANDIDATES_PER_CELL = 16
"""With footprints, each floor cell offers this many random spots; the first outside every footprint is its spot."""


@dataclass(frozen=True)
class FloorFootprints:
    """Regions of the floor (x, y metres) no start may fall in: every point within ``radius_m[k]`` of the rectangle
    ``[low_m[k], high_m[k]]`` (a rectangle of zero size makes a disc; a box grown by a clearance is its rectangle with
    that radius, exactly). ``names`` name them in messages."""

    low_m: np.ndarray  # (K, 2)
    high_m: np.ndarray  # (K, 2)
    radius_m: np.ndarray  # (K,)
    names: tuple[str, ...] = field(default=())

    @classmethod
    def of(cls, rectangles: Sequence[tuple[Sequence[float], Sequence[float], float, str]]) -> FloorFootprints:
        """From ``(low_xy_m, high_xy_m, radius_m, name)`` items; a rectangle's low must not exceed its high."""
        low = np.array([item[0] for item in rectangles], dtype=float).reshape(-1, 2)
        high = np.array([item[1] for item in rectangles], dtype=float).reshape(-1, 2)
        radius = np.array([item[2] for item in rectangles], dtype=float).reshape(-1)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(np.isfinite(radius))):
            raise PlacementError("footprints: every corner and radius must be a finite number")
        if np.any(high < low) or np.any(radius < 0):
            raise PlacementError("footprints: each rectangle needs low <= high and a radius >= 0")
        return cls(low, high, radius, tuple(item[3] for item in rectangles))

    def __len__(self) -> int:
        return len(self.radius_m)

    def covering(self, points_xy_m: np.ndarray) -> np.ndarray:
        """``(..., 2) -> (..., K)``: True where a point is in footprint ``k`` (its boundary included)."""
        points = np.asarray(points_xy_m, dtype=float)[..., None, :]
        gap = np.maximum(np.maximum(self.low_m - points, points - self.high_m), 0.0)
        return gap[..., 0] ** 2 + gap[..., 1] ** 2 <= self.radius_m**2

    def covers(self, points_xy_m: np.ndarray) -> np.ndarray:
        """``(..., 2) -> (...)``: True where a point is in any footprint."""
        return np.any(self.covering(points_xy_m), axis=-1)


NO_FOOTPRINTS = FloorFootprints(np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))


def _checked(count: int, spacing_m: float) -> None:
    if count < 0:
        raise PlacementError(f"count must be 0 or more, got {count}")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise PlacementError(f"spacing_m must be a finite number > 0, got {spacing_m!r}")


def grid_positions(count: int, arena_min_m: np.ndarray, arena_max_m: np.ndarray, spacing_m: float) -> np.ndarray:
    """``count`` floor positions on a square grid ``spacing_m`` apart, centred on the floor."""
    _checked(count, spacing_m)
    low, high = np.asarray(arena_min_m, dtype=float), np.asarray(arena_max_m, dtype=float)
    columns = max(math.ceil(math.sqrt(count)), 1)
    rows = math.ceil(count / columns)
    size = np.array([(columns - 1) * spacing_m, (rows - 1) * spacing_m])
    if np.any(size > high[:2] - low[:2]):
        raise PlacementError(
            f"{count} vehicles {spacing_m:g} m apart need {size[0]:g} x {size[1]:g} m; the arena floor is {high[0] - low[0]:g} x {high[1] - low[1]:g} m"
        )
    corner = (low[:2] + high[:2]) / 2.0 - size / 2.0
    index = np.arange(count)
    xy = corner + spacing_m * np.stack([index % columns, index // columns], axis=-1)
    return np.column_stack([xy, np.full(count, low[2])])


def random_floor_positions(
    count: int,
    arena_min_m: np.ndarray,
    arena_max_m: np.ndarray,
    spacing_m: float,
    margin_m: float,
    rng: np.random.Generator,
    keep_out: FloorFootprints = NO_FOOTPRINTS,
) -> np.ndarray:
    """``count`` random positions on the floor, each pair at least ``spacing_m`` apart, none in a ``keep_out`` footprint.

    The floor (inset by ``margin_m``) is cut into square cells 1.5 times the
    spacing; each vehicle takes a distinct random cell and a random spot in
    its central third, so any two are at least ``spacing_m`` apart. With
    footprints each cell draws :data:`CANDIDATES_PER_CELL` spots at once and
    keeps the first outside every footprint (rejection sampling, vectorised
    over cells); cells with none are left out, and the vehicles take
    distinct random cells among the rest.
    """
    _checked(count, spacing_m)
    low = np.asarray(arena_min_m, dtype=float)[:2] + margin_m
    high = np.asarray(arena_max_m, dtype=float)[:2] - margin_m
    floor_z = float(np.asarray(arena_min_m, dtype=float)[2])
    cell_m = 1.5 * spacing_m
    cells_per_axis = np.maximum(np.floor((high - low) / cell_m).astype(int), 0)
    cell_count = int(np.prod(cells_per_axis))
    if cell_count < count:
        raise PlacementError(
            f"{count} vehicles do not fit on a {high[0] - low[0]:.1f} x {high[1] - low[1]:.1f} m floor "
            f"{spacing_m:g} m apart (room for {cell_count}); give initial positions or a larger arena"
        )
    if not len(keep_out):
        chosen = rng.choice(cell_count, size=count, replace=False)
        cell_xy = np.stack(np.unravel_index(chosen, tuple(cells_per_axis)), axis=-1).astype(float)
        jitter = rng.uniform(1.0 / 3.0, 2.0 / 3.0, size=(count, 2))
        xy = low + (cell_xy + jitter) * cell_m
        return np.column_stack([xy, np.full(count, floor_z)])
    cell_xy = np.stack(np.unravel_index(np.arange(cell_count), tuple(cells_per_axis)), axis=-1).astype(float)
    candidates = low + (cell_xy[:, None, :] + rng.uniform(1.0 / 3.0, 2.0 / 3.0, size=(cell_count, CANDIDATES_PER_CELL, 2))) * cell_m
    free = ~_covered_by(keep_out, candidates.reshape(-1, 2)).any(axis=-1).reshape(cell_count, CANDIDATES_PER_CELL)
    has_spot = free.any(axis=1)
    usable = np.flatnonzero(has_spot)
    if len(usable) < count:
        blocking = _covered_by(keep_out, candidates[~has_spot].reshape(-1, 2), reduce=True)
        names = ", ".join(name for name, hit in zip(keep_out.names, blocking.tolist(), strict=False) if hit) or "the footprints"
        raise PlacementError(
            f"{count} vehicles {spacing_m:g} m apart do not fit on the {high[0] - low[0]:.1f} x {high[1] - low[1]:.1f} m floor "
            f"outside the obstacles ({names}): room for {len(usable)} of its {cell_count} spots; "
            "give initial positions, fewer vehicles or a larger arena"
        )
    chosen = rng.choice(usable, size=count, replace=False)
    xy = candidates[chosen, free[chosen].argmax(axis=1)]
    return np.column_stack([xy, np.full(count, floor_z)])


CHUNK_TESTS = 1_000_000
"""At most this many point-footprint tests at once (a few tens of MB)."""


def _covered_by(keep_out: FloorFootprints, points_xy_m: np.ndarray, reduce: bool = False) -> np.ndarray:
    """:meth:`FloorFootprints.covering` of many points ``(P, 2)``, a slice at a time: ``(P, K)``, or with ``reduce``
    ``(K,)``: whether any point is in each footprint."""
    step = max(1, CHUNK_TESTS // max(len(keep_out), 1))
    parts = [keep_out.covering(points_xy_m[start : start + step]) for start in range(0, len(points_xy_m), step)]
    if reduce:
        return np.any([part.any(axis=0) for part in parts], axis=0) if parts else np.zeros(len(keep_out), dtype=bool)
    return np.concatenate(parts) if parts else np.zeros((0, len(keep_out)), dtype=bool)
