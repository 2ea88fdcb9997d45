"""The example search in a small arena, for tests whose point is not the length of the search.

``examples/sim-search.yaml`` flown in a 5 m x 5 m x 3 m arena with its two
goals 2 m apart: a whole two-goal search in about 150 steps instead of 450.
"""

from __future__ import annotations

from gcs.config.models import MissionConfig

SMALL_ARENA_M = ((0.0, 0.0, 0.0), (5.0, 5.0, 3.0))
SMALL_GOALS_M = [(1.5, 2.5, 1.5), (3.5, 2.5, 1.5)]


def in_small_arena(config: MissionConfig) -> MissionConfig:
    """``config`` with the small arena and its goals (vehicles without a start position are placed inside it)."""
    arena = config.arena.model_copy(update={"min_m": SMALL_ARENA_M[0], "max_m": SMALL_ARENA_M[1]})
    goals = config.goals.model_copy(update={"positions_m": SMALL_GOALS_M})
    return config.model_copy(update={"arena": arena, "goals": goals})
