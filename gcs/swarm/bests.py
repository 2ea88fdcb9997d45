"""Personal and global bests, and the sequence of goals that resets them."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.kernel.arrays import per_agent, per_component
from sim.kernel.neighbours import squared_norm


@dataclass(frozen=True)
class Bests:
    """Personal bests ``(..., N)`` / ``(..., N, 3)`` and the global best ``(...)`` / ``(..., 3)``.

    An agent with no measurement yet has fitness ``-inf``.
    """

    personal_fitness: np.ndarray
    personal_position_m: np.ndarray
    global_fitness: np.ndarray
    global_position_m: np.ndarray

    @classmethod
    def empty(cls, position_m: np.ndarray) -> Bests:
        """No best yet; positions start at the agents' own positions."""
        position = np.array(position_m, dtype=float)
        shape = position.shape[:-1]
        return cls(
            personal_fitness=np.full(shape, -np.inf),
            personal_position_m=position.copy(),
            global_fitness=np.full(shape[:-1], -np.inf),
            global_position_m=position.mean(axis=-2),
        )


def update_bests(bests: Bests, fitness: np.ndarray, position_m: np.ndarray, valid: np.ndarray | None = None) -> Bests:
    """Keep each agent's best and the swarm's best.

    ``valid`` ``(..., N)`` masks out agents whose fitness cannot be trusted
    this tick (no fresh pose); they keep their old bests.
    """
    improved = fitness > bests.personal_fitness
    if valid is not None:
        improved &= valid
    personal_fitness = np.where(improved, fitness, bests.personal_fitness)
    personal_position = np.where(per_component(improved), position_m, bests.personal_position_m)
    best_agent = np.argmax(personal_fitness, axis=-1)
    agents = personal_position.shape[-2]
    rows = np.arange(best_agent.size) * agents + best_agent.ravel()
    candidate_fitness = personal_fitness.reshape(-1).take(rows).reshape(best_agent.shape)
    candidate_position = personal_position.reshape(-1, 3).take(rows, axis=0).reshape((*personal_position.shape[:-2], 3))
    better = candidate_fitness > bests.global_fitness
    return Bests(
        personal_fitness=personal_fitness,
        personal_position_m=personal_position,
        global_fitness=np.where(better, candidate_fitness, bests.global_fitness),
        global_position_m=np.where(per_component(better), candidate_position, bests.global_position_m),
    )


def restart_personal_bests(bests: Bests, agents: np.ndarray, position_m: np.ndarray) -> Bests:
    """Forget the personal bests of ``agents`` (a mask ``(..., N)``): they start again from ``position_m``.

    For an agent that joins a search under way (a spare replacing a vehicle
    that left): its old best means nothing, the swarm's global best is kept.
    """
    mask = np.asarray(agents, dtype=bool)
    return Bests(
        personal_fitness=np.where(mask, -np.inf, bests.personal_fitness),
        personal_position_m=np.where(mask[..., None], np.asarray(position_m, dtype=float), bests.personal_position_m),
        global_fitness=bests.global_fitness,
        global_position_m=bests.global_position_m,
    )


def goal_found(position_m: np.ndarray, goal_m: np.ndarray, detection_radius_m: float, valid: np.ndarray | None = None) -> np.ndarray:
    """True (per swarm, ``(...)``) when any agent is within the detection radius of the goal."""
    offset = position_m - per_agent(np.asarray(goal_m, dtype=float), np.shape(position_m)[-2])
    within = squared_norm(offset) <= detection_radius_m**2
    if valid is not None:
        within &= valid
    return np.asarray(within.any(axis=-1))
