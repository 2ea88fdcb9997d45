"""Swarm algorithms of the paper: PSO, PSO-CA, FFPSO-LIN, FFPSO-GRAV (equations 1-8).

Pure numpy over arrays of shape ``(..., N, 3)``.
"""

from gcs.swarm.bests import Bests, goal_found, update_bests
from gcs.swarm.fitness import FitnessField, NegativeDistance
from gcs.swarm.params import (
    LAB_PRESET,
    PRESETS,
    SIMULATION_PRESET,
    AlgorithmName,
    SwarmParams,
)
from gcs.swarm.search import Observation, SwarmSearch
from gcs.swarm.update import (
    clip_speed,
    collision_avoidance,
    force_field,
    integrate_position,
    next_velocity,
    pso_velocity,
)

__all__ = [
    "LAB_PRESET",
    "PRESETS",
    "SIMULATION_PRESET",
    "AlgorithmName",
    "Bests",
    "FitnessField",
    "NegativeDistance",
    "Observation",
    "SwarmParams",
    "SwarmSearch",
    "clip_speed",
    "collision_avoidance",
    "force_field",
    "goal_found",
    "integrate_position",
    "next_velocity",
    "pso_velocity",
    "update_bests",
]
