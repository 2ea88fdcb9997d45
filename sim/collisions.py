"""Pairwise proximity and collision bookkeeping for the simulated world.

Neighbour search is a uniform grid, vectorised: bodies are hashed into cells
as large as the distance of interest and only bodies in the same or adjacent
cells are measured. That costs O(N log N + N k), k the bodies near one body,
so a thousand vehicles spread over a room check in about a millisecond; the
worst case (every body in one cell) degrades to all pairs, O(N^2).

A collision is two bodies closer than the sum of their radii. The tracker
counts one collision per contact *onset*: a pair that goes from apart to in
contact. A pair that stays in contact is not counted again until it has
separated.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.swept import contact_onsets

_PAIR_KEY_BASE = np.int64(1) << np.int64(32)


@dataclass(frozen=True)
class CollisionRecord:
    """One contact onset between vehicles ``vehicle_a`` and ``vehicle_b``."""

    time_s: float
    vehicle_a: str
    vehicle_b: str
    distance_m: float


_FORWARD_OFFSETS = np.array(
    [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1) if (dx, dy, dz) > (0, 0, 0)],
    dtype=np.int64,
)
"""The 13 neighbour cells "after" a cell; with the cell itself they cover each pair once."""

_MAX_CELLS_PER_AXIS = 1 << 20


def _empty_pairs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0, dtype=float)


def expand_ranges(owners: np.ndarray, starts: np.ndarray, stops: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(owner, k)`` for every ``k`` in ``range(start, stop)`` of each row."""
    counts = np.maximum(stops - starts, 0)
    total = int(counts.sum())
    first = np.repeat(owners, counts)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return first, np.repeat(starts, counts) + offsets


NEIGHBOUR_SEARCH_MIN_POINTS = 256
"""From this many points in one swarm, pair searches use :func:`neighbour_pairs` instead of all pairs."""


def all_pairs_within(positions_m: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pairs ``i < k`` within ``radius_m`` of each swarm of ``positions_m`` ``(..., N, 3)``, from all pairs.

    Returns ``(swarm, first, second)``: the swarm's flat index in the batch
    shape ``(...)`` (zeros for one swarm) and the agents' indices within it.
    For small swarms and batches of them; one large swarm wants
    :func:`neighbour_pairs`.
    """
    x = np.asarray(positions_m, dtype=float)
    n = x.shape[-2]
    squared = np.zeros(x.shape[:-1] + (n,))
    for axis in range(3):  # three coordinates, not agents
        coordinate = x[..., axis]
        difference = coordinate[..., :, None] - coordinate[..., None, :]
        squared += difference * difference
    upper = np.triu(np.ones((n, n), dtype=bool), k=1)
    found = np.nonzero((squared <= radius_m * radius_m) & upper)
    swarm = np.ravel_multi_index(found[:-2], x.shape[:-2]) if x.ndim > 2 else np.zeros(len(found[0]), dtype=np.intp)
    return swarm, found[-2], found[-1]


def neighbour_pairs(positions_m: np.ndarray, max_distance_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every pair ``(a, b)``, ``a < b``, with centres at most ``max_distance_m`` apart.

    Uniform-grid search: bodies are hashed into cubic cells of side
    ``max_distance_m`` (coarser if the spread would need more than 2**20
    cells per axis); only bodies in the same or adjacent cells are measured.
    Returns index arrays ``a``, ``b`` and their centre distances, shape (P,).
    """
    positions_m = np.asarray(positions_m, dtype=float)
    count = positions_m.shape[0]
    if count < 2 or not max_distance_m >= 0:
        return _empty_pairs()
    lowest = positions_m.min(axis=0)
    extent = float(np.max(positions_m.max(axis=0) - lowest))
    cell_m = max(float(max_distance_m), extent / _MAX_CELLS_PER_AXIS, 1e-12)
    cells = np.floor((positions_m - lowest) / cell_m).astype(np.int64) + 1
    dims = cells.max(axis=0) + 2
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    keys = cells @ strides
    order = np.argsort(keys, kind="stable")
    sorted_keys = keys[order]
    ranks = np.arange(count)
    same_stop = np.searchsorted(sorted_keys, sorted_keys, side="right")
    neighbour_keys = (sorted_keys[:, None] + (_FORWARD_OFFSETS @ strides)[None, :]).ravel()
    neighbour_start = np.searchsorted(sorted_keys, neighbour_keys, side="left")
    neighbour_stop = np.searchsorted(sorted_keys, neighbour_keys, side="right")
    owners = np.concatenate([ranks, np.repeat(ranks, len(_FORWARD_OFFSETS))])
    starts = np.concatenate([ranks + 1, neighbour_start])
    stops = np.concatenate([same_stop, neighbour_stop])
    first, second = expand_ranges(owners, starts, stops)
    if not first.size:
        return _empty_pairs()
    index_a, index_b = order[first], order[second]
    distances_m = np.linalg.norm(positions_m[index_a] - positions_m[index_b], axis=-1)
    keep = distances_m <= max_distance_m
    index_a, index_b, distances_m = index_a[keep], index_b[keep], distances_m[keep]
    return np.minimum(index_a, index_b), np.maximum(index_a, index_b), distances_m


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
        previous = self._previous_positions_m if self._previous_positions_m is not None and len(self._previous_positions_m) == len(positions_m) else positions_m
        moved_m = float(np.max(np.linalg.norm(positions_m - previous, axis=-1), initial=0.0))
        reach_m = max(self.watch_distance_m, 2.0 * float(radii_m.max(initial=0.0))) + 2.0 * moved_m
        index_a, index_b, _ = neighbour_pairs(positions_m, reach_m)
        keys = index_a * _PAIR_KEY_BASE + index_b
        onset, closest_m, self._contact_keys = contact_onsets(
            previous[index_a] - previous[index_b],
            positions_m[index_a] - positions_m[index_b],
            radii_m[index_a] + radii_m[index_b],
            keys,
            self._contact_keys,
        )
        self._previous_positions_m = positions_m.copy()
        if closest_m.size:
            self.min_separation_m = min(self.min_separation_m, float(closest_m.min()))
        self.collision_count += int(onset.sum())
        order = np.argsort(keys[onset])
        return index_a[onset][order], index_b[onset][order], closest_m[onset][order]
