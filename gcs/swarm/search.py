"""The search state: goals in turn, bests, and the next velocities.

:class:`SwarmSearch` is what the mission loop calls each tick for one live
swarm, and what the batched experiment engine calls for many simulated runs
at once: the agent arrays are ``(..., N, 3)`` with a batch shape ``(...)`` of
independent runs (``()`` for one swarm). It holds no I/O and no clock:
positions in, desired velocities out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.swarm.bests import Bests, goal_found, restart_personal_bests, update_bests
from gcs.swarm.fields import ClosePairs
from gcs.swarm.fitness import FitnessField, NegativeDistance
from gcs.swarm.mix import AlgorithmMix
from gcs.swarm.params import AlgorithmName, SwarmParams
from gcs.swarm.streams import UniformSource
from gcs.swarm.update import next_velocity

FitnessFactory = Callable[[np.ndarray], FitnessField]
"""Builds the fitness field of goal positions ``(..., 3)`` (one goal per run)."""

NOT_FOUND = -1


@dataclass(frozen=True)
class Observation:
    """What one tick's positions told the search.

    ``found`` is True (per run) where the goal searched for until this tick
    was found at this tick; ``goal_index`` is the goal searched for from now on.
    """

    fitness: np.ndarray
    bests: Bests
    goal_index: np.ndarray
    found: np.ndarray

    @property
    def found_goal_index(self) -> int | None:
        """For one swarm: the index of the goal found this tick, if any."""
        return int(self.goal_index) - 1 if bool(self.found) else None


class SwarmSearch:
    """Personal and global bests over a sequence of goals, and the velocity update.

    Each new goal resets the bests of that run: fitness values of an old goal
    mean nothing for the next. A goal counts as found when any agent (with a
    valid pose) is within ``detection_radius_m`` of it. ``algorithm`` is one
    algorithm for every run, or an :class:`AlgorithmMix` (one per run).
    ``obstacles`` (grown to the surface the vehicles keep out of) adds the
    obstacle field of :mod:`gcs.swarm.obstacle_field` to FFPSO's update.
    """

    def __init__(
        self,
        algorithm: AlgorithmName | AlgorithmMix,
        params: SwarmParams,
        goals_m: np.ndarray,
        detection_radius_m: float,
        rng: UniformSource,
        fitness_factory: FitnessFactory = NegativeDistance,
        batch_shape: tuple[int, ...] = (),
        obstacles: ObstacleSet | None = None,
    ) -> None:
        self.algorithm = algorithm
        self.obstacles = obstacles
        self.params = params
        self.goals_m = np.asarray(goals_m, dtype=float).reshape(-1, 3)
        self.detection_radius_m = detection_radius_m
        self.rng = rng
        self._fitness_factory = fitness_factory
        self.goal_index = np.zeros(batch_shape, dtype=int)
        self.found_at_step = np.full((*batch_shape, len(self.goals_m)), NOT_FOUND, dtype=int)
        self._bests: Bests | None = None
        self._forget: np.ndarray = np.zeros(batch_shape, dtype=bool)  # runs whose bests the next observe() forgets

    @property
    def bests(self) -> Bests | None:
        return self._bests

    @property
    def goal_count(self) -> int:
        return len(self.goals_m)

    @property
    def finished(self) -> np.ndarray:
        """Per run: every goal found."""
        return self.goal_index >= self.goal_count

    def found_steps(self) -> list[int]:
        """For one swarm: the step at which each goal found so far was found."""
        return [int(step) for step in np.ravel(self.found_at_step) if step != NOT_FOUND]

    def current_goal_m(self) -> np.ndarray:
        """Per run, the goal searched for (the last goal once all are found)."""
        return self.goals_m.take(np.minimum(self.goal_index, self.goal_count - 1), axis=0)

    def set_goal(self, index: int, goal_m: np.ndarray) -> None:
        """Move goal ``index`` to ``goal_m`` ``(3,)``, or add one (``index == goal_count``).

        The runs searching for that goal forget their bests at the next
        :meth:`observe` (fitness of the old place means nothing for the new).
        """
        goal = np.asarray(goal_m, dtype=float).reshape(3)
        if not 0 <= index <= self.goal_count:
            raise IndexError(f"goal index {index} is not in 0..{self.goal_count}")
        if index == self.goal_count:
            self.goals_m = np.concatenate([self.goals_m, goal[None]])
            column = np.full((*self.found_at_step.shape[:-1], 1), NOT_FOUND, dtype=int)
            self.found_at_step = np.concatenate([self.found_at_step, column], axis=-1)
        else:
            self.goals_m = self.goals_m.copy()
            self.goals_m[index] = goal
        self._forget = self._forget | (self.goal_index == index)

    def restart_agents(self, agents: np.ndarray, position_m: np.ndarray) -> None:
        """Agents ``agents`` (a mask ``(..., N)``) join afresh: their personal bests start from ``position_m``; the global best is kept."""
        if self._bests is not None:
            self._bests = restart_personal_bests(self._bests, agents, position_m)

    def select(self, runs: np.ndarray) -> None:
        """Keep only the runs ``runs`` (an index or mask over a 1-D batch)."""
        if isinstance(self.algorithm, AlgorithmMix):
            self.algorithm = self.algorithm.select(runs)
        self.goal_index = self.goal_index[runs]
        self.found_at_step = self.found_at_step[runs]
        self._forget = self._forget[runs]
        if self._bests is not None:
            bests = self._bests
            self._bests = Bests(
                bests.personal_fitness[runs], bests.personal_position_m[runs], bests.global_fitness[runs], bests.global_position_m[runs]
            )

    def observe(self, step: int, position_m: np.ndarray, valid: np.ndarray | None = None) -> Observation:
        """Evaluate fitness, keep the bests, and move each run that found its goal to the next."""
        if self._bests is None:
            self._bests = Bests.empty(position_m)
        if np.any(self._forget):
            self._bests = _reset_where(self._bests, self._forget, position_m)
            self._forget = np.zeros_like(self._forget)
        searching = ~self.finished
        goal_m = self.current_goal_m()
        found = searching & goal_found(position_m, goal_m, self.detection_radius_m, valid)
        if np.any(found):
            # found_at_step[run, goal searched for] = step, for the runs that found theirs.
            table = self.found_at_step.reshape(-1, self.goal_count)
            rows = np.flatnonzero(found)
            table[rows, np.ravel(np.minimum(self.goal_index, self.goal_count - 1))[rows]] = step
            self.found_at_step = table.reshape(self.found_at_step.shape)
            self.goal_index = self.goal_index + found
            self._bests = _reset_where(self._bests, found, position_m)
            goal_m = self.current_goal_m()
        fitness = self._fitness_factory(goal_m).evaluate(position_m)
        self._bests = update_bests(self._bests, fitness, position_m, valid)
        return Observation(fitness=fitness, bests=self._bests, goal_index=self.goal_index.copy(), found=found)

    def desired_velocity(self, position_m: np.ndarray, velocity_mps: np.ndarray, pairs: ClosePairs | None = None) -> np.ndarray:
        """The algorithm's next velocities (call after :meth:`observe`); ``pairs`` as for :func:`next_velocity`."""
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
            pairs,
            self.obstacles,
        )


def _reset_where(bests: Bests, runs: np.ndarray, position_m: np.ndarray) -> Bests:
    """Forget the bests of the runs ``runs`` (a mask over the batch shape), as :meth:`Bests.empty` would start them.

    Only the runs that reset are recomputed (the swarm's mean position of
    :meth:`Bests.empty` is taken over those alone).
    """
    position = np.asarray(position_m, dtype=float)
    # Copies with the resetting runs overwritten (the old arrays may be held by an earlier Observation).
    global_position = np.array(bests.global_position_m, dtype=float)
    global_position[runs] = position[runs].mean(axis=-2)
    personal_fitness = np.array(bests.personal_fitness, dtype=float)
    personal_fitness[runs] = -np.inf
    personal_position = np.array(bests.personal_position_m, dtype=float)
    personal_position[runs] = position[runs]
    global_fitness = np.array(bests.global_fitness, dtype=float)
    global_fitness[runs] = -np.inf
    return Bests(
        personal_fitness=personal_fitness,
        personal_position_m=personal_position,
        global_fitness=global_fitness,
        global_position_m=global_position,
    )
