"""Force fields between agents: equations 4-7 of the paper, vectorised.

Fields act only within the safety distance S, so the work is done on the
list of *close pairs* (``|r_ik| <= S``), found either from all pairs at once
(small swarms, and batches of runs of shape ``(R, N, 3)``) or from a
neighbour search (one large swarm; :mod:`sim.kernel.neighbours` has both), and summed back per agent with
``numpy.bincount``. Both searches give the same pairs, so the fields are the
same whichever is used. No Python loop runs over agents or pairs.

Conventions:
- ``r_ik = x_i - x_k`` points from agent k to agent i, so a field along
  ``r_hat_ik`` pushes i away from k (equation 6).
- Coincident agents (``|r_ik| < COINCIDENT_DISTANCE_M``) have no direction of
  their own; they get the fixed horizontal direction ``sign(k - i) * e_x``,
  which is antisymmetric (``r_hat_ik == -r_hat_ki``), so the pair is pushed
  apart and no NaN appears.
- The GRAV field (equation 7) diverges at contact. Here the gap
  ``|r_ik| - D_ik`` is taken as at least ``grav_min_gap_m``, so at and inside
  contact distance the field is finite, at most ``grav_min_gap_m ** -p``, and
  still points apart.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from sim.kernel.arrays import per_component
from sim.kernel.neighbours import NEIGHBOUR_SEARCH_MIN_POINTS, neighbour_pairs, squared_norm

_AXES = np.arange(3)

COINCIDENT_DISTANCE_M = 1e-9
"""Pairs closer than this are treated as coincident."""


@dataclass(frozen=True)
class ClosePairs:
    """Ordered pairs (i, k), i != k, of agents within some radius of each other.

    Agents are numbered by their flat index in the ``(..., N)`` agent shape,
    so pairs of a batch of runs never mix runs. Each unordered pair appears
    twice, once as (i, k) and once as (k, i): the first half of the arrays
    holds the pairs with i < k, the second the same pairs reversed. From the
    all-pairs search (batches), each half is ordered swarm by swarm.

    Attributes:
        agent_shape: the ``(..., N)`` shape the flat indices refer to.
        first: flat index of agent i, shape ``(P,)``.
        second: flat index of agent k, shape ``(P,)``.
        distance_m: ``|r_ik|``, shape ``(P,)``.
        unit: ``r_hat_ik`` (equation 6), shape ``(P, 3)``.
    """

    agent_shape: tuple[int, ...]
    first: np.ndarray
    second: np.ndarray
    distance_m: np.ndarray
    unit: np.ndarray

    def select(self, mask: np.ndarray) -> ClosePairs:
        """The pairs where ``mask`` ``(P,)`` is True (these same pairs when it is True throughout)."""
        if mask.all():
            return self
        return ClosePairs(self.agent_shape, self.first[mask], self.second[mask], self.distance_m[mask], self.unit[mask])

    def sum_per_agent(self, magnitude: np.ndarray) -> np.ndarray:
        """Equation 4: ``sum_k magnitude_ik * r_hat_ik`` for every agent -> ``(..., N, 3)``."""
        size = math.prod(self.agent_shape)
        if not len(self.first):
            return np.zeros((*self.agent_shape, 3))
        slots = (self.first[:, None] * 3 + _AXES).ravel()
        weights = (per_component(np.asarray(magnitude, dtype=float)) * self.unit).ravel()
        return np.bincount(slots, weights=weights, minlength=3 * size).reshape((*self.agent_shape, 3))


@functools.lru_cache(maxsize=64)
def _upper_indices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Agent indices ``(i, k)``, ``i < k``, of every pair of an ``n``-swarm, row by row."""
    first, second = np.triu_indices(n, k=1)
    return first.astype(np.intp), second.astype(np.intp)


def _close_pairs_dense(x: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Flat indices (i < k within each swarm) and offsets ``x_i - x_k`` of pairs within ``radius_m``, from all pairs.

    The same pairs, in the same order (swarm, then i, then k), as
    :func:`sim.kernel.neighbours.all_pairs_within`; each pair's offset is computed
    once, over the ``N (N - 1) / 2`` pairs of each swarm only.
    """
    n = x.shape[-2]
    upper_i, upper_k = _upper_indices(n)
    flat = x.reshape(-1, n, 3)
    # np.take is several times faster than fancy indexing for these gathers.
    offset = flat.take(upper_i, axis=1) - flat.take(upper_k, axis=1)
    squared = squared_norm(offset)
    swarm, pair = np.nonzero(squared <= radius_m * radius_m)
    chosen = offset.reshape(-1, 3).take(swarm * len(upper_i) + pair, axis=0)
    return swarm * n + upper_i.take(pair), swarm * n + upper_k.take(pair), chosen


def _upper_pairs_neighbour_search(x: np.ndarray, radius_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs of one swarm ``(N, 3)`` within ``radius_m``, from the neighbour search."""
    first, second, _ = neighbour_pairs(x, radius_m)
    return first.astype(np.intp), second.astype(np.intp)


def close_pairs(positions_m: np.ndarray, radius_m: float, *, neighbour_search: bool | None = None) -> ClosePairs:
    """Every ordered pair of agents at most ``radius_m`` apart.

    ``neighbour_search`` forces the search method (``None`` chooses: a
    neighbour search for one swarm of at least
    :data:`NEIGHBOUR_SEARCH_MIN_POINTS`, all pairs otherwise).
    """
    x = np.asarray(positions_m, dtype=float)
    n = x.shape[-2]
    if neighbour_search is None:
        neighbour_search = x.ndim == 2 and n >= NEIGHBOUR_SEARCH_MIN_POINTS
    if neighbour_search and x.ndim != 2:
        raise ValueError("the neighbour search takes one swarm of shape (N, 3)")
    if neighbour_search:
        upper_first, upper_second = _upper_pairs_neighbour_search(x, radius_m)
        flat = x.reshape(-1, 3)
        upper_offset = np.take(flat, upper_first, axis=0) - np.take(flat, upper_second, axis=0)
    else:
        upper_first, upper_second, upper_offset = _close_pairs_dense(x, radius_m)
    if not len(upper_first):
        empty = np.empty(0, dtype=np.intp)
        return ClosePairs(x.shape[:-1], empty, empty, np.empty(0), np.empty((0, 3)))
    # Distances and unit vectors of the i < k pairs; the reversed pairs have the same distance and -unit.
    upper_distance = np.sqrt(squared_norm(upper_offset))
    coincident = upper_distance < COINCIDENT_DISTANCE_M
    upper_unit = upper_offset / per_component(np.where(coincident, 1.0, upper_distance))
    if coincident.any():
        # sign(k - i) e_x for (i, k) with i < k: +e_x, and -e_x for the reversed pair (antisymmetric).
        upper_unit[coincident] = (1.0, 0.0, 0.0)
    first = np.concatenate([upper_first, upper_second])
    second = np.concatenate([upper_second, upper_first])
    distance = np.concatenate([upper_distance, upper_distance])
    unit = np.concatenate([upper_unit, -upper_unit])
    return ClosePairs(x.shape[:-1], first, second, distance, unit)


def linear_field_magnitude(distance_m: np.ndarray, safety_distance_m: float) -> np.ndarray:
    """Equation 5's strength: ``S - |r|`` within S, else 0."""
    return np.where(distance_m <= safety_distance_m, safety_distance_m - distance_m, 0.0)


def inverse_power(base: np.ndarray, p: float) -> np.ndarray:
    """``base ** -p`` for positive ``base``, the same bits on every machine when ``2 p`` is a whole number.

    numpy computes a general ``power`` with whatever its CPU dispatch picks (on
    AVX-512 a vectorised approximation, elsewhere the C library's ``pow``), so
    the last bit of ``x ** -1.5`` depends on the machine, and a chaotic swarm
    turns that bit into another flight within a few hundred steps. For whole
    and half-whole ``p`` (the paper's 1.5) this uses only multiplications, one
    square root and one division, each correctly rounded by IEEE 754 on every
    machine; any other ``p`` falls back to ``power``.
    """
    twice = 2.0 * p
    if twice != round(twice) or not 0.0 <= p <= 16.0:
        return np.asarray(base, dtype=float) ** (-p)
    whole, half = divmod(round(twice), 2)
    base = np.asarray(base, dtype=float)
    product = np.sqrt(base) if half else np.ones_like(base)
    for _ in range(whole):  # at most 16 multiplications, over whole arrays
        product = product * base
    return 1.0 / product


def grav_field_magnitude(
    distance_m: np.ndarray, safety_distance_m: float, p: float, contact_distance_m: float, min_gap_m: float
) -> np.ndarray:
    """Equation 7's strength: ``1 / (|r| - D)^p`` within S, with the gap at least ``min_gap_m``."""
    gap = np.maximum(np.asarray(distance_m, dtype=float) - contact_distance_m, min_gap_m)
    return np.where(distance_m <= safety_distance_m, inverse_power(gap, p), 0.0)


def linear_field(positions_m: np.ndarray, safety_distance_m: float, *, neighbour_search: bool | None = None) -> np.ndarray:
    """FFPSO-LIN force field per agent (equations 4-6) -> ``(..., N, 3)``."""
    pairs = close_pairs(positions_m, safety_distance_m, neighbour_search=neighbour_search)
    return pairs.sum_per_agent(linear_field_magnitude(pairs.distance_m, safety_distance_m))


def grav_field(
    positions_m: np.ndarray,
    safety_distance_m: float,
    p: float,
    contact_distance_m: float,
    min_gap_m: float,
    *,
    neighbour_search: bool | None = None,
) -> np.ndarray:
    """FFPSO-GRAV force field per agent (equations 4, 6, 7) -> ``(..., N, 3)``."""
    pairs = close_pairs(positions_m, safety_distance_m, neighbour_search=neighbour_search)
    magnitude = grav_field_magnitude(pairs.distance_m, safety_distance_m, p, contact_distance_m, min_gap_m)
    return pairs.sum_per_agent(magnitude)
