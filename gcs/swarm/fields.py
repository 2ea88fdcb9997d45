"""Force fields between agents: equations 4-7 of the paper, vectorised.

Every function takes positions of shape ``(..., N, 3)`` and works on all
pairs at once through ``(..., N, N)`` arrays, with no Python loop over agents
or pairs.

Conventions:
- ``r_ik = x_i - x_k`` points from agent k to agent i, so a field along
  ``r_hat_ik`` pushes i away from k (equation 6).
- Coincident agents (``|r_ik| == 0``) have no direction of their own; they get
  the fixed horizontal direction ``sign(k - i) * e_x``, which is
  antisymmetric (``r_hat_ik == -r_hat_ki``) so the pair is pushed apart and
  no NaN appears.
- The GRAV field (equation 7) diverges at contact. Here the gap
  ``|r_ik| - D_ik`` is taken as at least ``grav_min_gap_m``, so at and inside
  contact distance the field is finite, at most ``grav_min_gap_m ** -p``, and
  still points apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

COINCIDENT_DISTANCE_M = 1e-9
"""Pairs closer than this are treated as coincident."""


@dataclass(frozen=True)
class PairGeometry:
    """Offsets, distances and unit vectors of all pairs.

    Attributes:
        unit: ``(..., N, N, 3)`` r_hat_ik (equation 6), zero on the diagonal.
        distance_m: ``(..., N, N)`` |r_ik|, ``inf`` on the diagonal.
    """

    unit: np.ndarray
    distance_m: np.ndarray


def pair_geometry(positions_m: np.ndarray) -> PairGeometry:
    """All-pairs geometry of ``positions_m`` ``(..., N, 3)``."""
    x = np.asarray(positions_m, dtype=float)
    n = x.shape[-2]
    offset = x[..., :, None, :] - x[..., None, :, :]
    distance = np.sqrt(np.einsum("...i,...i->...", offset, offset))
    index = np.arange(n)
    diagonal = index[:, None] == index[None, :]
    coincident = (distance < COINCIDENT_DISTANCE_M) & ~diagonal
    safe_distance = np.where(coincident | diagonal, 1.0, distance)
    unit = offset / safe_distance[..., None]
    if np.any(coincident):
        fallback = np.sign(index[None, :] - index[:, None]).astype(float)
        unit[..., 0] = np.where(coincident, fallback, unit[..., 0])
        unit[..., 1:] = np.where(coincident[..., None], 0.0, unit[..., 1:])
    unit = np.where(diagonal[..., None], 0.0, unit)
    distance = np.where(diagonal, np.inf, distance)
    return PairGeometry(unit=unit, distance_m=distance)


def linear_field_magnitude(distance_m: np.ndarray, safety_distance_m: float) -> np.ndarray:
    """Equation 5's strength: ``S - |r|`` within S, else 0."""
    return np.where(distance_m <= safety_distance_m, safety_distance_m - distance_m, 0.0)


def grav_field_magnitude(
    distance_m: np.ndarray, safety_distance_m: float, p: float, contact_distance_m: float, min_gap_m: float
) -> np.ndarray:
    """Equation 7's strength: ``1 / (|r| - D)^p`` within S, capped at the minimum gap."""
    gap = np.maximum(distance_m - contact_distance_m, min_gap_m)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        strength = gap ** (-p)
    return np.where(distance_m <= safety_distance_m, strength, 0.0)


def field_from_magnitudes(geometry: PairGeometry, magnitude: np.ndarray) -> np.ndarray:
    """Equation 4: ``ff_i = sum_k magnitude_ik * r_hat_ik`` -> ``(..., N, 3)``."""
    return np.einsum("...ik,...ikj->...ij", magnitude, geometry.unit)


def linear_field(positions_m: np.ndarray, safety_distance_m: float) -> np.ndarray:
    """FFPSO-LIN force field per agent (equations 4-6)."""
    geometry = pair_geometry(positions_m)
    return field_from_magnitudes(geometry, linear_field_magnitude(geometry.distance_m, safety_distance_m))


def grav_field(
    positions_m: np.ndarray, safety_distance_m: float, p: float, contact_distance_m: float, min_gap_m: float
) -> np.ndarray:
    """FFPSO-GRAV force field per agent (equations 4, 6, 7)."""
    geometry = pair_geometry(positions_m)
    magnitude = grav_field_magnitude(geometry.distance_m, safety_distance_m, p, contact_distance_m, min_gap_m)
    return field_from_magnitudes(geometry, magnitude)
