"""Closest approach of pairs moving in straight lines between two samples.

Used to count crashes without missing a pair that passes through contact
between samples: the minimum centre distance over the step is checked, not
only the distances at its ends.
"""

from __future__ import annotations

import numpy as np

from sim.kernel.neighbours import squared_norm


def closest_approach_m(offset_start_m: np.ndarray, offset_end_m: np.ndarray) -> np.ndarray:
    """Minimum of ``|d(s)|`` over ``s`` in [0, 1] for ``d(s) = d0 + s (d1 - d0)``.

    ``offset_start_m`` and ``offset_end_m`` are pair offsets ``(..., 3)`` at
    the start and end of the step; returns ``(...)``.
    """
    d0 = np.asarray(offset_start_m, dtype=float)
    d1 = np.asarray(offset_end_m, dtype=float)
    change = d1 - d0
    change_sq = squared_norm(change)
    along = d0[..., 0] * change[..., 0] + d0[..., 1] * change[..., 1] + d0[..., 2] * change[..., 2]
    s = np.minimum(np.maximum(-along / np.where(change_sq > 0, change_sq, 1.0), 0.0), 1.0)
    closest = np.where((s >= 1.0)[..., None], d1, d0 + s[..., None] * change)
    return np.sqrt(squared_norm(closest))


def contact_onsets(
    offset_start_m: np.ndarray,
    offset_end_m: np.ndarray,
    contact_distance_m: np.ndarray | float,
    pair_keys: np.ndarray,
    previous_contact_keys: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One step of crash counting for pairs ``(P,)``: the definition used everywhere.

    A crash is a *contact onset*: over the step the pair's centres come
    closer than ``contact_distance_m`` (the sum of the radii), checked along
    straight-line motion, and the pair was not in contact at the start.

    Returns ``(onset, closest_m, contact_keys)``: which pairs crashed this
    step, each pair's closest approach, and the sorted keys of the pairs in
    contact at the end of the step (the next call's ``previous_contact_keys``).
    """
    closest = closest_approach_m(offset_start_m, offset_end_m)
    end = np.asarray(offset_end_m, dtype=float)
    end_distance = np.sqrt(squared_norm(end))
    onset = (closest < contact_distance_m) & ~np.isin(pair_keys, previous_contact_keys)
    return onset, closest, np.sort(pair_keys[end_distance < contact_distance_m])
