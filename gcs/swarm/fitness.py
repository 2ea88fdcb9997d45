"""Fitness fields: what the swarm maximises.

A field maps positions ``(..., N, 3)`` to fitness ``(..., N)``; higher is
better. The paper's field (equation 8) is the negative distance to the goal;
any other field (a sensor reading, a gas-plume model) plugs in by
implementing :class:`FitnessField`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sim.kernel.arrays import per_agent
from sim.kernel.neighbours import squared_norm


@runtime_checkable
class FitnessField(Protocol):
    def evaluate(self, positions_m: np.ndarray) -> np.ndarray:
        """Fitness of each position: ``(..., N, 3) -> (..., N)``."""


class NegativeDistance:
    """Equation 8: ``f = -||g - x||``.

    ``goal_m`` is ``(3,)`` for one swarm, or ``(..., 3)`` for a batch of
    runs with one goal each (broadcast against ``(..., N, 3)``).
    """

    def __init__(self, goal_m: np.ndarray) -> None:
        self.goal_m = np.asarray(goal_m, dtype=float)

    def evaluate(self, positions_m: np.ndarray) -> np.ndarray:
        offset = per_agent(self.goal_m, np.shape(positions_m)[-2]) - positions_m
        return -np.sqrt(squared_norm(offset))
