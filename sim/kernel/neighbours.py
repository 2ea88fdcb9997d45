"""Neighbour search over point sets: which pairs lie within a distance.

Shared by the physics (collisions), the safety guard and the swarm fields.
The search is a uniform grid, vectorised: points are hashed into cells as
large as the distance of interest and only points in the same or adjacent
cells are measured, O(N log N + N k) for k points near one point; the worst
case (every point in one cell) degrades to all pairs, O(N^2).
"""

from __future__ import annotations

import numpy as np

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


def squared_norm(vectors: np.ndarray) -> np.ndarray:
    """``|v|^2`` of every 3-vector of ``vectors`` ``(..., 3)`` -> ``(...)``.

    Squared in one pass, then summed component by component (x, then y,
    then z) with elementwise ufuncs, which is several times faster than
    ``einsum`` for short rows and gives each row the same bits whatever the
    array's length.
    """
    squares = vectors * vectors
    total = squares[..., 0] + squares[..., 1]
    total += squares[..., 2]
    return total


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
    squared = np.zeros((*x.shape[:-1], n))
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
