"""Repeating per-swarm and per-agent values to the full ``(..., N, 3)`` shape.

numpy broadcasts an operand such as ``(R, 1, 3)`` or ``(R, N, 1)`` against
``(R, N, 3)`` with an inner loop three elements long, several times slower
than the same operation on arrays of equal shape. Repeating the small operand
first (a copy) and then operating on equal shapes gives the same numbers,
bit for bit, in a fraction of the time for a batch of runs.
"""

from __future__ import annotations

import numpy as np


def per_agent(vectors: np.ndarray, agents: int) -> np.ndarray:
    """One vector per swarm ``(..., 3)`` repeated for each of ``agents`` agents -> ``(..., agents, 3)``."""
    return np.asarray(vectors)[..., None, :].repeat(agents, axis=-2)


def per_component(values: np.ndarray) -> np.ndarray:
    """One value per agent ``(...)`` repeated for each of the three components -> ``(..., 3)``."""
    return np.asarray(values)[..., None].repeat(3, axis=-1)
