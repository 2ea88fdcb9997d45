"""Candidate pairs: the vehicle pairs a pairwise rule has to look at.

Every pairwise rule of the supervisor (downdraft exclusion, separation
monitor) can only be triggered by pairs closer than some *reach* radius; the
rule's module says which radius and why it covers every pair that matters.
Pairs farther apart are never built, so the work follows the number of near
pairs, not N squared.

A pair is given by index arrays ``first < second``, sorted by the pair key
``first * N + second`` (so row-major, like ``numpy.nonzero`` of an upper
triangle). Vehicles with a non-finite position take part in no pair.

Search: for fewer than :data:`NEIGHBOUR_SEARCH_MIN_VEHICLES` vehicles all pairs
are measured at once; from that many on, the uniform-grid neighbour search of
:func:`sim.kernel.neighbours.neighbour_pairs` finds them. Both keep exactly the pairs
whose centres are at most ``radius_m`` apart (the same distance formula), so
the result does not depend on which search ran.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kernel.neighbours import NEIGHBOUR_SEARCH_MIN_POINTS, all_pairs_within, expand_ranges, neighbour_pairs

NEIGHBOUR_SEARCH_MIN_VEHICLES = NEIGHBOUR_SEARCH_MIN_POINTS
"""From this many vehicles on, pairs come from the neighbour search."""

_MAX_CELLS_PER_AXIS = 1 << 20
_NEIGHBOUR_CELL_OFFSETS = np.array(
    [(dx, dy, dz) for dx in (-1, 0, 1) for dy in (-1, 0, 1) for dz in (-1, 0, 1)], dtype=np.int64
)  # a cell and its 26 neighbours: 27 offsets, not vehicles


@dataclass(frozen=True)
class Pairs:
    """Unordered pairs ``(first[i], second[i])``, ``first < second``, of ``count`` vehicles, sorted by key."""

    first: np.ndarray  # (P,) int64
    second: np.ndarray  # (P,) int64
    count: int
    radius_m: float  # every pair of known vehicles at most this far apart is listed

    @property
    def size(self) -> int:
        return int(self.first.size)

    @property
    def keys(self) -> np.ndarray:
        """``first * count + second``, ascending."""
        return pair_keys(self.first, self.second, self.count)

    def select(self, mask: np.ndarray) -> Pairs:
        """The pairs where ``mask`` (``(P,)`` bool) is True, still sorted."""
        return Pairs(self.first[mask], self.second[mask], self.count, self.radius_m)


def pair_keys(first: np.ndarray, second: np.ndarray, count: int) -> np.ndarray:
    """The key ``first * count + second`` of each pair, int64."""
    return np.asarray(first, dtype=np.int64) * np.int64(count) + np.asarray(second, dtype=np.int64)


def pairs_of_keys(keys: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``(first, second)`` of pair keys made by :func:`pair_keys`."""
    keys = np.asarray(keys, dtype=np.int64)
    if count == 0:
        return keys.copy(), keys.copy()
    return keys // np.int64(count), keys % np.int64(count)


def empty_pairs(count: int, radius_m: float = 0.0) -> Pairs:
    return Pairs(np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), int(count), float(radius_m))


def pairs_within(positions_m: np.ndarray, radius_m: float, *, neighbour_search: bool | None = None) -> Pairs:
    """Every pair of vehicles with finite positions at most ``radius_m`` apart.

    ``neighbour_search`` forces the search (``None``: the neighbour search from
    :data:`NEIGHBOUR_SEARCH_MIN_VEHICLES` finite positions on).
    """
    positions_m = np.asarray(positions_m, dtype=float)
    count = positions_m.shape[0]
    radius_m = float(radius_m)
    if not radius_m >= 0.0:
        raise ValueError(f"radius_m must be >= 0, got {radius_m!r}")
    finite = np.flatnonzero(np.all(np.isfinite(positions_m), axis=-1))
    if finite.size < 2:
        return empty_pairs(count, radius_m)
    points = positions_m[finite]
    if neighbour_search is None:
        neighbour_search = finite.size >= NEIGHBOUR_SEARCH_MIN_VEHICLES
    if neighbour_search:
        local_first, local_second, _ = neighbour_pairs(points, radius_m)
    else:
        _, local_first, local_second = all_pairs_within(points, radius_m)
    first, second = finite[local_first], finite[local_second]  # finite is ascending: first < second still
    order = np.argsort(pair_keys(first, second, count), kind="stable")
    return Pairs(first[order].astype(np.int64), second[order].astype(np.int64), count, radius_m)


def cross_pairs(sources_m: np.ndarray, targets_m: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ``(i, j)`` with ``|sources_m[i] - targets_m[j]| <= radius_m``, and the distances.

    Uniform grid over the targets with cells of side ``radius_m``: each source
    measures only the targets in its own and the 26 adjacent cells, so pairs
    among the targets themselves are never built. Finite points only.
    """
    sources_m = np.asarray(sources_m, dtype=float).reshape(-1, 3)
    targets_m = np.asarray(targets_m, dtype=float).reshape(-1, 3)
    empty = (np.empty(0, dtype=np.int64), np.empty(0, dtype=np.int64), np.empty(0, dtype=float))
    if sources_m.shape[0] == 0 or targets_m.shape[0] == 0 or not radius_m >= 0.0:
        return empty
    both = np.concatenate([sources_m, targets_m])
    lowest = both.min(axis=0)
    extent = float(np.max(both.max(axis=0) - lowest))
    cell_m = max(float(radius_m), extent / _MAX_CELLS_PER_AXIS, 1e-12)
    source_cells = np.floor((sources_m - lowest) / cell_m).astype(np.int64) + 1
    target_cells = np.floor((targets_m - lowest) / cell_m).astype(np.int64) + 1
    dims = np.maximum(source_cells.max(axis=0), target_cells.max(axis=0)) + 2
    strides = np.array([dims[1] * dims[2], dims[2], 1], dtype=np.int64)
    target_keys = target_cells @ strides
    order = np.argsort(target_keys, kind="stable")
    sorted_keys = target_keys[order]
    neighbour_keys = ((source_cells @ strides)[:, None] + (_NEIGHBOUR_CELL_OFFSETS @ strides)[None, :]).ravel()
    starts = np.searchsorted(sorted_keys, neighbour_keys, side="left")
    stops = np.searchsorted(sorted_keys, neighbour_keys, side="right")
    owners = np.repeat(np.arange(sources_m.shape[0], dtype=np.int64), len(_NEIGHBOUR_CELL_OFFSETS))
    source_index, rank = expand_ranges(owners, starts, stops)
    if not source_index.size:
        return empty
    target_index = order[rank].astype(np.int64)
    distances_m = np.linalg.norm(sources_m[source_index] - targets_m[target_index], axis=-1)
    keep = distances_m <= radius_m
    return source_index[keep], target_index[keep], distances_m[keep]
