"""The search state of one swarm: goals in turn, bests, and the next velocities.

:class:`SwarmSearch` is what the mission loop calls each tick. It holds no
I/O and no clock: positions in, desired velocities out.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from gcs.swarm.bests import Bests, goal_found, update_bests
from gcs.swarm.fitness import FitnessField, NegativeDistance
from gcs.swarm.params import AlgorithmName, SwarmParams
from gcs.swarm.update import next_velocity

FitnessFactory = Callable[[np.ndarray], FitnessField]
"""Builds the fitness field of a goal position."""


@dataclass
class GoalProgress:
    """Which goal is being searched for, and at which step each was found."""

    goal_count: int
    current_index: int = 0
    found_at_step: list[int] = field(default_factory=list)

    @property
    def finished(self) -> bool:
        return self.current_index >= self.goal_count


@dataclass(frozen=True)
class Observation:
    """What one tick's positions told the search."""

    fitness: np.ndarray
    bests: Bests
    goal_index: int
    found_goal_index: int | None


class SwarmSearch:
    """Personal and global bests over a sequence of goals, and the velocity update.

    Each new goal resets the bests: fitness values of an old goal mean
    nothing for the next. A goal counts as found when any agent (with a
    valid pose) is within ``detection_radius_m`` of it.
    """

    def __init__(
        self,
        algorithm: AlgorithmName,
        params: SwarmParams,
        goals_m: np.ndarray,
        detection_radius_m: float,
        rng: np.random.Generator,
        fitness_factory: FitnessFactory = NegativeDistance,
    ) -> None:
        self.algorithm = algorithm
        self.params = params
        self.goals_m = np.asarray(goals_m, dtype=float).reshape(-1, 3)
        self.detection_radius_m = detection_radius_m
        self.rng = rng
        self._fitness_factory = fitness_factory
        self.progress = GoalProgress(goal_count=len(self.goals_m))
        self._fitness: FitnessField | None = fitness_factory(self.goals_m[0])
        self._bests: Bests | None = None

    @property
    def bests(self) -> Bests | None:
        return self._bests

    @property
    def current_goal_m(self) -> np.ndarray | None:
        return None if self.progress.finished else self.goals_m[self.progress.current_index]

    def observe(self, step: int, position_m: np.ndarray, valid: np.ndarray | None = None) -> Observation:
        """Evaluate fitness, keep the bests and move on to the next goal if this one is found."""
        if self._bests is None:
            self._bests = Bests.empty(position_m)
        found_index: int | None = None
        goal = self.current_goal_m
        if goal is not None and bool(goal_found(position_m, goal, self.detection_radius_m, valid)):
            found_index = self.progress.current_index
            self.progress.found_at_step.append(step)
            self.progress.current_index += 1
            self._bests = Bests.empty(position_m)
            goal = self.current_goal_m
            self._fitness = None if goal is None else self._fitness_factory(goal)
        if self._fitness is None:
            fitness = np.full(np.shape(position_m)[:-1], np.nan)
        else:
            fitness = self._fitness.evaluate(position_m)
            self._bests = update_bests(self._bests, fitness, position_m, valid)
        return Observation(fitness=fitness, bests=self._bests, goal_index=self.progress.current_index, found_goal_index=found_index)

    def desired_velocity(self, position_m: np.ndarray, velocity_mps: np.ndarray) -> np.ndarray:
        """The algorithm's next velocities (call after :meth:`observe`)."""
        if self._bests is None:
            raise RuntimeError("observe() must run before desired_velocity()")
        return next_velocity(
            self.algorithm,
            velocity_mps,
            position_m,
            self._bests.personal_position_m,
            self._bests.global_position_m,
            self.params,
            self.rng,
        )
