"""Decentralised FFPSO: every agent steers itself from what it has heard.

Each agent keeps its own *view* of the global best (:class:`BestView`,
fitness ``(..., N)`` and position ``(..., N, 3)``), spread by gossip: at each
step it takes the best of its own view, its own personal best and the bests
it heard this step (:func:`gossip`). Its velocity comes from the same
equations 1-8 as the centralised search (:func:`gcs.swarm.update.next_velocity`,
not a copy): each agent is run as a swarm of one whose global best is its
own view, and its force field (or PSO-CA's move-apart) is computed only from
the neighbours it has heard, at the positions it last heard
(:func:`heard_pairs`, :func:`agent_velocities`).

Shapes are ``(..., N, 3)`` as everywhere in :mod:`gcs.swarm`: the same
functions serve one agent in its own process (``N = 1`` row, ``K`` heard
neighbours) and a whole batch of simulated runs (``(R, N)`` agents, ``K = N``).
No Python loop runs over agents or pairs.

:class:`DecentralSwarm` runs the model for a batch of runs with the network
model of :mod:`gcs.swarm.network` (range, loss, latency as a delay line on
the step clock, partitions, staleness bound). With an infinite range, no loss
and no latency every agent hears every other at once, so every view equals
the centralised global best and the velocities equal the centralised ones for
the same random draws.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from gcs.swarm.fields import COINCIDENT_DISTANCE_M, ClosePairs
from gcs.swarm.mix import AlgorithmMix
from gcs.swarm.network import NetworkModel, Staleness
from gcs.swarm.params import AlgorithmName, SwarmParams
from gcs.swarm.streams import UniformSource
from gcs.swarm.update import SwarmShapeError, next_velocity
from sim.kernel.neighbours import squared_norm


@dataclass(frozen=True)
class BestView:
    """Each agent's view of the global best: fitness ``(..., N)`` (``-inf``: none yet) and position ``(..., N, 3)``."""

    fitness: np.ndarray
    position_m: np.ndarray

    @classmethod
    def empty(cls, position_m: np.ndarray) -> BestView:
        """No best heard yet; the positions start at the agents' own."""
        position = np.array(position_m, dtype=float)
        return cls(np.full(position.shape[:-1], -np.inf), position)

    def reset_where(self, runs: np.ndarray, position_m: np.ndarray) -> BestView:
        """Forget the views of the runs ``runs`` (a mask over the batch shape): a new goal makes them meaningless."""
        return BestView(
            np.where(runs[..., None], -np.inf, self.fitness),
            np.where(runs[..., None, None], np.asarray(position_m, dtype=float), self.position_m),
        )

    def select(self, runs: np.ndarray) -> BestView:
        return BestView(self.fitness[runs], self.position_m[runs])


def gossip(
    view: BestView,
    personal_fitness: np.ndarray,
    personal_position_m: np.ndarray,
    heard_fitness: np.ndarray,
    heard_position_m: np.ndarray,
    heard: np.ndarray,
) -> BestView:
    """Each agent's new view: the best of its own view, its personal best and what it heard.

    ``personal_*`` ``(..., N)`` / ``(..., N, 3)``; ``heard_*`` ``(..., N, K)`` /
    ``(..., N, K, 3)``: the best each agent heard from each of ``K`` senders,
    used where ``heard`` ``(..., N, K)`` is True. A candidate replaces the view
    only when strictly better (ties keep the view, as the centralised global
    best does).
    """
    fitness = np.where(heard, heard_fitness, -np.inf)
    if fitness.shape[-1] == 0:  # nobody heard
        best_fitness, best_position = np.full(fitness.shape[:-1], -np.inf), np.asarray(personal_position_m, dtype=float)
    else:
        best = np.argmax(fitness, axis=-1)[..., None]
        best_fitness = np.take_along_axis(fitness, best, axis=-1)[..., 0]
        best_position = np.take_along_axis(np.asarray(heard_position_m, dtype=float), best[..., None], axis=-2)[..., 0, :]
    own_better = personal_fitness >= best_fitness
    candidate_fitness = np.where(own_better, personal_fitness, best_fitness)
    candidate_position = np.where(own_better[..., None], personal_position_m, best_position)
    better = candidate_fitness > view.fitness
    return BestView(
        np.where(better, candidate_fitness, view.fitness),
        np.where(better[..., None], candidate_position, view.position_m),
    )


def heard_pairs(
    position_m: np.ndarray,
    neighbour_position_m: np.ndarray,
    usable: np.ndarray,
    self_index: np.ndarray,
    neighbour_index: np.ndarray,
    radius_m: float,
) -> ClosePairs:
    """The close pairs each agent knows of: itself and each usable heard neighbour within ``radius_m``.

    ``position_m`` ``(..., N, 3)`` (each agent's own position);
    ``neighbour_position_m`` ``(..., N, K, 3)`` (where it last heard each of K
    neighbours); ``usable`` ``(..., N, K)``; ``self_index`` ``(N,)`` and
    ``neighbour_index`` ``(K,)`` or ``(N, K)`` the vehicles' numbers in the swarm (for the
    direction of coincident pairs, ``sign(k - i) e_x`` as in
    :mod:`gcs.swarm.fields`). The pairs are numbered over the agent shape
    ``(..., N, 1)``: each agent a swarm of one, as :func:`agent_velocities` runs it.
    """
    position = np.asarray(position_m, dtype=float)
    neighbours = np.asarray(neighbour_position_m, dtype=float)
    agent_shape = (*position.shape[:-1], 1)
    k_count = neighbours.shape[-2]
    offset = position[..., :, None, :] - neighbours
    squared = squared_norm(offset)
    chosen = np.asarray(usable, dtype=bool) & (squared <= radius_m * radius_m)
    row, column = np.nonzero(chosen.reshape(-1, k_count)) if k_count else (np.empty(0, dtype=np.intp), np.empty(0, dtype=np.intp))
    if not len(row):
        empty = np.empty(0, dtype=np.intp)
        return ClosePairs(agent_shape, empty, empty, np.empty(0), np.empty((0, 3)))
    pair_offset = offset.reshape(-1, k_count, 3)[row, column]
    distance = np.sqrt(squared.reshape(-1, k_count)[row, column])
    coincident = distance < COINCIDENT_DISTANCE_M
    unit = pair_offset / np.where(coincident, 1.0, distance)[:, None]
    agents = position.shape[-2]
    other = np.broadcast_to(np.asarray(neighbour_index), (agents, k_count))[row % agents, column]
    if coincident.any():
        own = np.asarray(self_index)[row % agents]
        unit[coincident] = np.sign(other - own)[coincident][:, None] * np.array([1.0, 0.0, 0.0])
    second = (row // agents) * agents + other
    return ClosePairs(agent_shape, row.astype(np.intp), second.astype(np.intp), distance, unit)


def agent_velocities(
    algorithm: AlgorithmName,
    velocity_mps: np.ndarray,
    position_m: np.ndarray,
    personal_best_m: np.ndarray,
    view: BestView,
    pairs: ClosePairs,
    params: SwarmParams,
    rng: UniformSource,
) -> np.ndarray:
    """Every agent's velocity ``(..., N, 3)`` from :func:`next_velocity`, each agent a swarm of one.

    Its global best is its own view, its field comes from ``pairs``
    (:func:`heard_pairs`). The random draws are those of the centralised update
    (the same count, in the same order).
    """
    if isinstance(algorithm, AlgorithmMix):
        raise SwarmShapeError("the decentralised model runs one algorithm for every run, not an AlgorithmMix")
    velocity = next_velocity(
        algorithm,
        np.asarray(velocity_mps, dtype=float)[..., None, :],
        np.asarray(position_m, dtype=float)[..., None, :],
        np.asarray(personal_best_m, dtype=float)[..., None, :],
        view.position_m,
        params,
        rng,
        pairs,
    )
    return velocity[..., 0, :]


@dataclass(frozen=True)
class StateRound:
    """One step's state messages of every agent of every run (what each agent published)."""

    time_s: float
    position_m: np.ndarray  # (R, N, 3)
    best_fitness: np.ndarray  # (R, N): the better of the sender's personal best and its view
    best_position_m: np.ndarray  # (R, N, 3)
    goal_index: np.ndarray  # (R,)

    def select(self, runs: np.ndarray) -> StateRound:
        return StateRound(self.time_s, self.position_m[runs], self.best_fitness[runs], self.best_position_m[runs], self.goal_index[runs])


@dataclass
class NetworkCounters:
    """What the network carried: messages sent and delivered, and the staleness of the data used."""

    sent: int = 0
    delivered: int = 0
    agent_steps: int = 0
    max_staleness_s: float = 0.0
    staleness_sum_s: float = 0.0
    staleness_count: int = 0
    dropped_stale: int = 0

    def add_staleness(self, staleness: Staleness) -> None:
        self.max_staleness_s = max(self.max_staleness_s, staleness.max_s)
        self.staleness_sum_s += staleness.mean_s * staleness.used
        self.staleness_count += staleness.used
        self.dropped_stale += staleness.dropped

    @property
    def mean_staleness_s(self) -> float:
        return self.staleness_sum_s / self.staleness_count if self.staleness_count else 0.0


class DecentralSwarm:
    """The decentralised model of a batch of runs ``(R, N)``: views, heard neighbours, the delay line.

    Call :meth:`velocities` once per step after :meth:`SwarmSearch.observe`
    (whose personal bests are each agent's own). ``network_rng`` draws the
    losses; ``rng`` is the algorithm's (the centralised search's) source.
    """

    def __init__(
        self,
        algorithm: AlgorithmName,
        params: SwarmParams,
        network: NetworkModel,
        dt_s: float,
        network_rng: np.random.Generator,
        watch_radius_m: float | None = None,
    ) -> None:
        self.algorithm = algorithm
        self.params = params
        self.network = network
        self.dt_s = dt_s
        self.network_rng = network_rng
        self.watch_radius_m = params.safety_distance_m if watch_radius_m is None else watch_radius_m
        self.delay_steps = network.delay_steps(dt_s)
        self.counters = NetworkCounters()
        self.view: BestView | None = None
        self._goal_index: np.ndarray | None = None
        self._known_position: np.ndarray | None = None  # (R, N, N, 3): where i last heard k
        self._heard_time: np.ndarray | None = None  # (R, N, N): when that message was sent (-inf: never)
        self._line: deque[StateRound] = deque(maxlen=self.delay_steps + 1)

    def select(self, runs: np.ndarray) -> None:
        """Keep only the runs ``runs`` (an index or mask over the batch)."""
        if self.view is None or self._known_position is None or self._heard_time is None or self._goal_index is None:
            return
        self.view = self.view.select(runs)
        self._goal_index = self._goal_index[runs]
        self._known_position = self._known_position[runs]
        self._heard_time = self._heard_time[runs]
        self._line = deque((message.select(runs) for message in self._line), maxlen=self._line.maxlen)

    def velocities(
        self,
        step: int,
        position_m: np.ndarray,
        velocity_mps: np.ndarray,
        personal_fitness: np.ndarray,
        personal_position_m: np.ndarray,
        goal_index: np.ndarray,
        rng: UniformSource,
    ) -> np.ndarray:
        """One step: publish, deliver what is due, gossip, and every agent's velocity ``(R, N, 3)``."""
        position = np.asarray(position_m, dtype=float)
        runs, agents = position.shape[:2]
        now_s = step * self.dt_s
        goal = np.asarray(goal_index)
        if self.view is None or self._goal_index is None or self._known_position is None or self._heard_time is None:
            self.view = BestView.empty(position)
            self._goal_index = goal.copy()
            self._known_position = np.zeros((runs, agents, agents, 3))
            self._heard_time = np.full((runs, agents, agents), -np.inf)
        new_goal = goal != self._goal_index
        if new_goal.any():
            self.view = self.view.reset_where(new_goal, position)
            self._goal_index = goal.copy()
        view = self.view
        own_better = personal_fitness >= view.fitness
        self._line.append(
            StateRound(
                now_s,
                position.copy(),
                np.where(own_better, personal_fitness, view.fitness),
                np.where(own_better[..., None], personal_position_m, view.position_m),
                goal.copy(),
            )
        )
        self.counters.sent += runs * agents
        self.counters.agent_steps += runs * agents
        heard = np.zeros((runs, agents, agents), dtype=bool)
        if len(self._line) > self.delay_steps:
            message = self._line[0]
            heard = self.network.reception(self.network_rng, message.position_m, message.position_m)
            self.counters.delivered += int(heard.sum())
            self._known_position = np.where(heard[..., None], message.position_m[:, None, :, :], self._known_position)
            self._heard_time = np.where(heard, message.time_s, self._heard_time)
            same_goal = (message.goal_index == goal)[:, None, None]
            self.view = gossip(
                view,
                personal_fitness,
                personal_position_m,
                np.broadcast_to(message.best_fitness[:, None, :], heard.shape),
                np.broadcast_to(message.best_position_m[:, None, :, :], (*heard.shape, 3)),
                heard & same_goal,
            )
        else:
            nobody = np.zeros((runs, agents, 0), dtype=bool)
            self.view = gossip(view, personal_fitness, personal_position_m, nobody.astype(float), np.zeros((runs, agents, 0, 3)), nobody)
        age_s = now_s - self._heard_time
        known = np.isfinite(self._heard_time)
        self.counters.add_staleness(Staleness.of(age_s, known, self.network.staleness_bound_s))
        usable = known & (age_s <= self.network.staleness_bound_s)
        index = np.arange(agents)
        pairs = heard_pairs(position, self._known_position, usable, index, index, self.watch_radius_m)
        return agent_velocities(self.algorithm, velocity_mps, position, personal_position_m, self.view, pairs, self.params, rng)
