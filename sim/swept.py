"""Closest approach of pairs moving in straight lines between two samples.

Used to count crashes without missing a pair that passes through contact
between samples: the minimum centre distance over the step is checked, not
only the distances at its ends.
"""

from __future__ import annotations

import numpy as np


def closest_approach_m(offset_start_m: np.ndarray, offset_end_m: np.ndarray) -> np.ndarray:
    """Minimum of ``|d(s)|`` over ``s`` in [0, 1] for ``d(s) = d0 + s (d1 - d0)``.

    ``offset_start_m`` and ``offset_end_m`` are pair offsets ``(..., 3)`` at
    the start and end of the step; returns ``(...)``.
    """
    d0 = np.asarray(offset_start_m, dtype=float)
    change = np.asarray(offset_end_m, dtype=float) - d0
    change_sq = np.einsum("...i,...i->...", change, change)
    along = np.einsum("...i,...i->...", d0, change)
    s = np.clip(-along / np.where(change_sq > 0, change_sq, 1.0), 0.0, 1.0)
    closest = d0 + s[..., None] * change
    return np.sqrt(np.einsum("...i,...i->...", closest, closest))
