"""Where vehicles start on the arena floor: a grid, or random spots a least distance apart.

One implementation for the mission (vehicles the mission file does not
place), the SITL fleets (MAVLink, Crazyflie) and their command lines.
"""

from __future__ import annotations

import math

import numpy as np

from sim.errors import SimConfigError


class PlacementError(SimConfigError):
    """The vehicles do not fit on the arena floor with the required spacing."""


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
    count: int, arena_min_m: np.ndarray, arena_max_m: np.ndarray, spacing_m: float, margin_m: float, rng: np.random.Generator
) -> np.ndarray:
    """``count`` random positions on the floor, each pair at least ``spacing_m`` apart.

    The floor (inset by ``margin_m``) is cut into square cells 1.5 times the
    spacing; each vehicle takes a distinct random cell and a random spot in
    its central third, so any two are at least ``spacing_m`` apart.
    """
    _checked(count, spacing_m)
    low = np.asarray(arena_min_m, dtype=float)[:2] + margin_m
    high = np.asarray(arena_max_m, dtype=float)[:2] - margin_m
    cell_m = 1.5 * spacing_m
    cells_per_axis = np.maximum(np.floor((high - low) / cell_m).astype(int), 0)
    cell_count = int(np.prod(cells_per_axis))
    if cell_count < count:
        raise PlacementError(
            f"{count} vehicles do not fit on a {high[0] - low[0]:.1f} x {high[1] - low[1]:.1f} m floor "
            f"{spacing_m:g} m apart (room for {cell_count}); give initial positions or a larger arena"
        )
    chosen = rng.choice(cell_count, size=count, replace=False)
    cell_xy = np.stack(np.unravel_index(chosen, tuple(cells_per_axis)), axis=-1).astype(float)
    jitter = rng.uniform(1.0 / 3.0, 2.0 / 3.0, size=(count, 2))
    xy = low + (cell_xy + jitter) * cell_m
    return np.column_stack([xy, np.full(count, float(np.asarray(arena_min_m, dtype=float)[2]))])
