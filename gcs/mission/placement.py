"""Initial positions for vehicles the mission file does not place."""

from __future__ import annotations

import numpy as np


class PlacementError(ValueError):
    """The vehicles do not fit on the arena floor with the required spacing."""


def floor_positions(
    count: int, arena_min_m: np.ndarray, arena_max_m: np.ndarray, spacing_m: float, margin_m: float, rng: np.random.Generator
) -> np.ndarray:
    """``count`` random positions on the floor, each pair at least ``spacing_m`` apart.

    The floor (inset by ``margin_m``) is cut into square cells 1.5 times the
    spacing; each vehicle takes a distinct random cell and a random spot in
    its central third, so any two are at least ``spacing_m`` apart.
    """
    low = np.asarray(arena_min_m, dtype=float)[:2] + margin_m
    high = np.asarray(arena_max_m, dtype=float)[:2] - margin_m
    cell_m = 1.5 * spacing_m
    cells_per_axis = np.floor((high - low) / cell_m).astype(int)
    cell_count = int(np.prod(np.maximum(cells_per_axis, 0)))
    if cell_count < count:
        raise PlacementError(
            f"{count} vehicles do not fit on a {high[0] - low[0]:.1f} x {high[1] - low[1]:.1f} m floor "
            f"{spacing_m:g} m apart (room for {cell_count}); give initial_position_m or a larger arena"
        )
    chosen = rng.choice(cell_count, size=count, replace=False)
    cell_xy = np.stack(np.unravel_index(chosen, tuple(cells_per_axis)), axis=-1).astype(float)
    jitter = rng.uniform(1.0 / 3.0, 2.0 / 3.0, size=(count, 2))
    xy = low + (cell_xy + jitter) * cell_m
    z = np.full((count, 1), float(arena_min_m[2]))
    return np.hstack([xy, z])
