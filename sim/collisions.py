"""Collision bookkeeping for the simulated world.

Pairs near each other come from the shared neighbour search
(:mod:`sim.kernel.neighbours`).
A collision is two bodies closer than the sum of their radii. The tracker
counts one collision per contact *onset*: a pair that goes from apart to in
contact. A pair that stays in contact is not counted again until it has
separated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kernel.neighbours import NEIGHBOUR_SEARCH_MIN_POINTS, all_pairs_within, neighbour_pairs
from sim.swept import contact_onsets

__all__ = ["CollisionRecord", "ContactTracker"]

_PAIR_KEY_BASE = np.int64(1) << np.int64(32)


@dataclass(frozen=True)
class CollisionRecord:
    """One contact onset between vehicles ``vehicle_a`` and ``vehicle_b``."""

    time_s: float
    vehicle_a: str
    vehicle_b: str
    distance_m: float


class ContactTracker:
    """Which pairs are in contact now, and how many contact onsets there were.

    Args:
        watch_distance_m: pairs closer than this are measured for the
            minimum-separation record (contacts are always measured).
    """

    def __init__(self, watch_distance_m: float = 0.5) -> None:
        self.watch_distance_m = float(watch_distance_m)
        self.collision_count = 0
        self.min_separation_m = float("inf")
        self._contact_keys = np.empty(0, dtype=np.int64)
        self._previous_positions_m: np.ndarray | None = None

    @property
    def contact_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """Index arrays ``(a, b)``, ``a < b``, of the pairs in contact now."""
        return self._contact_keys // _PAIR_KEY_BASE, self._contact_keys % _PAIR_KEY_BASE

    def contact_matrix(self, count: int) -> np.ndarray:
        """Symmetric boolean (count, count) matrix of the pairs in contact now."""
        matrix = np.zeros((count, count), dtype=bool)
        index_a, index_b = self.contact_pairs
        matrix[index_a, index_b] = True
        matrix[index_b, index_a] = True
        return matrix

    def update(self, positions_m: np.ndarray, radii_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measure the bodies now; return the onsets ``(a, b, closest_m)`` since the last update.

        Motion since the last update is taken as straight, and a pair counts
        when its closest approach along it is a contact
        (:func:`sim.swept.contact_onsets`, the definition used everywhere), so
        a pair that passes through contact between two updates is not missed.
        """
        positions_m = np.asarray(positions_m, dtype=float)
        radii_m = np.asarray(radii_m, dtype=float)
        previous = (
            self._previous_positions_m
            if self._previous_positions_m is not None and len(self._previous_positions_m) == len(positions_m)
            else positions_m
        )
        moved = positions_m - previous
        moved_m = float(np.sqrt(np.max(np.einsum("ai,ai->a", moved, moved), initial=0.0)))
        reach_m = max(self.watch_distance_m, 2.0 * float(radii_m.max(initial=0.0))) + 2.0 * moved_m
        index_a, index_b = _pairs_within(positions_m, reach_m)
        self._previous_positions_m = positions_m.copy()
        if not index_a.size and not self._contact_keys.size:
            return index_a, index_b, np.empty(0)
        keys = index_a * _PAIR_KEY_BASE + index_b
        onset, closest_m, self._contact_keys = contact_onsets(
            previous[index_a] - previous[index_b],
            positions_m[index_a] - positions_m[index_b],
            radii_m[index_a] + radii_m[index_b],
            keys,
            self._contact_keys,
        )
        if closest_m.size:
            self.min_separation_m = min(self.min_separation_m, float(closest_m.min()))
        self.collision_count += int(onset.sum())
        order = np.argsort(keys[onset])
        return index_a[onset][order], index_b[onset][order], closest_m[onset][order]


def _pairs_within(positions_m: np.ndarray, reach_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``a < b`` at most ``reach_m`` apart: all pairs for a small world, the grid search for a large one."""
    if len(positions_m) < NEIGHBOUR_SEARCH_MIN_POINTS:
        _, index_a, index_b = all_pairs_within(positions_m, reach_m)
        return index_a.astype(np.int64), index_b.astype(np.int64)
    index_a, index_b, _ = neighbour_pairs(positions_m, reach_m)
    return index_a, index_b
