"""Small vectorised helpers over arrays of 3-vectors, shapes (..., 3)."""

from __future__ import annotations

import numpy as np


def clip_norm(vectors: np.ndarray, max_norm: float | np.ndarray) -> np.ndarray:
    """Scale every vector of ``vectors`` (..., 3) down to at most ``max_norm``.

    ``max_norm`` is a scalar or broadcasts against ``vectors[..., 0]``.
    """
    norms = np.linalg.norm(vectors, axis=-1, keepdims=True)
    limit = np.asarray(max_norm, dtype=float)[..., None] if np.ndim(max_norm) else float(max_norm)
    scale = np.minimum(1.0, np.divide(limit, norms, out=np.ones_like(norms), where=norms > limit))
    return vectors * scale
