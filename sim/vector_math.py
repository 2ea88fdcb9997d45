"""Small vectorised helpers over arrays of 3-vectors, shapes (..., 3)."""

from __future__ import annotations

import numpy as np


def clip_norm(vectors: np.ndarray, max_norm: float | np.ndarray) -> np.ndarray:
    """Scale every vector of ``vectors`` (..., 3) whose norm exceeds ``max_norm`` down to ``max_norm``.

    ``max_norm`` is a scalar or broadcasts against ``vectors[..., 0]``.
    Returns a new array; vectors with a NaN norm pass through unchanged.
    """
    vectors = np.asarray(vectors, dtype=float)
    squared = np.einsum("...i,...i->...", vectors, vectors)[..., None]
    limit = np.asarray(max_norm, dtype=float)
    if limit.ndim:
        limit = limit[..., None]
    over = squared > limit * limit
    # Only the vectors over the limit are divided, so a zero vector never is.
    return vectors * np.where(over, limit / np.sqrt(np.where(over, squared, 1.0)), 1.0)
