"""Downdraft-column conflicts while the vehicles' own controllers fly them (takeoff, landing).

During takeoff and landing no velocity setpoints are streamed, so the
downdraft *filter* (:mod:`gcs.safety.downdraft`) has nothing to change; what
is left is to notice a vehicle inside another's column and stop the one that
can make it worse. A pair is a conflict when the lower vehicle is in the upper
one's column: horizontal distance ``< radius_m`` and ``0 < z_upper - z_lower <
vertical_m`` (the same test as the filter's).

The vehicle **above** is held (HOLD: it hovers where it is) and the lower one
is left to its manoeuvre. Why the upper one: the danger is to the lower vehicle
(it flies in the other's downdraft), and the lower one is the one that ends the
conflict: landing, it reaches the ground and leaves the column; the upper one
descending would push it down or land on it, and holding the upper one stops
that. A lower vehicle climbing into a held upper one is what the staggered
takeoff (:func:`gcs.safety.waves.plan_waves`) prevents: vehicles within each
other's column never climb in the same wave. A vehicle whose landing is
latched is not held (a latched LAND is never weakened): the planner lands the
lower of a conflicting pair first, so the upper one is still waiting, and
holdable, while the lower one is in the air.

The pairs come from the supervisor's near-pair list (at least the column's
diagonal apart, :func:`gcs.safety.pairs.pairs_within`), so no ``(N, N)`` array
is built.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gcs.safety.downdraft import Column
from gcs.safety.pairs import Pairs


@dataclass(frozen=True)
class ColumnConflicts:
    """Directed conflicts ``(upper[i], lower[i])``: ``lower`` in ``upper``'s column."""

    upper: np.ndarray  # (C,) int64
    lower: np.ndarray  # (C,) int64
    horizontal_m: np.ndarray  # (C,)
    height_m: np.ndarray  # (C,) z_upper - z_lower, > 0

    def held(self, count: int) -> np.ndarray:
        """``(count,)`` bool: the vehicles with another one in their column (the upper members)."""
        mask = np.zeros(count, dtype=bool)
        mask[self.upper] = True
        return mask

    def nearest(self, vehicles: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """For each upper vehicle in ``vehicles``: the index, horizontal and height of its nearest lower one."""
        order = np.lexsort((self.horizontal_m, self.upper))  # by upper, then horizontal distance
        upper = self.upper[order]
        first = np.ones(upper.size, dtype=bool)
        first[1:] = upper[1:] != upper[:-1]
        keep = order[first]  # the nearest conflict of each upper vehicle, by upper index
        rows = np.searchsorted(self.upper[keep], vehicles)
        chosen = keep[rows]
        return self.lower[chosen], self.horizontal_m[chosen], self.height_m[chosen]


def column_conflicts(positions_m: np.ndarray, pairs: Pairs, column: Column, upper_ok: np.ndarray, lower_ok: np.ndarray) -> ColumnConflicts:
    """The conflicts among ``pairs`` whose upper vehicle has ``upper_ok`` and lower one ``lower_ok`` (``(N,)`` bool)."""
    first_positions = positions_m[pairs.first]
    second_positions = positions_m[pairs.second]
    offset_xy = first_positions[:, :2] - second_positions[:, :2]
    horizontal = np.hypot(offset_xy[:, 0], offset_xy[:, 1])
    height = first_positions[:, 2] - second_positions[:, 2]
    with np.errstate(invalid="ignore"):
        inside = horizontal < column.radius_m
        first_above = inside & (height > 0.0) & (height < column.vertical_m)
        second_above = inside & (-height > 0.0) & (-height < column.vertical_m)
    upper = np.concatenate([pairs.first[first_above], pairs.second[second_above]])
    lower = np.concatenate([pairs.second[first_above], pairs.first[second_above]])
    horizontal_m = np.concatenate([horizontal[first_above], horizontal[second_above]])
    height_m = np.concatenate([height[first_above], -height[second_above]])
    keep = upper_ok[upper] & lower_ok[lower]
    return ColumnConflicts(upper[keep].astype(np.int64), lower[keep].astype(np.int64), horizontal_m[keep], height_m[keep])
