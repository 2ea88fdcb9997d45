"""The batched engine: many independent simulated runs stepped together as arrays.

Arrays are ``(runs, agents, 3)``. Each step calls the same functions as the
live mission loop (:class:`gcs.swarm.search.SwarmSearch`: fitness, bests,
goals and the velocity update of :mod:`gcs.swarm.update`) and flies the
commands through a velocity model of :mod:`sim.vehicle_model`, the one the
simulator uses, selected by name. Runs that have found both goals leave the
arrays at once, so they stop costing work. Each run draws from its own
random stream (:mod:`gcs.swarm.streams`), so run ``k`` gives the same result
alone (``first_run=k``) as in a batch of any size. The velocity remembered
for equation 1 is the command with what a wall blocked reversed
(:func:`gcs.swarm.update.wall_velocity_memory`, ``StudyProtocol.walls``). The protocol's choices are
in :mod:`gcs.experiments.protocol`; with obstacles, :mod:`gcs.experiments.obstacle_course`
places the starts, filters the commands and counts entries.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from gcs.experiments.allocator import keep_freed_memory
from gcs.experiments.obstacle_course import ObstacleCourse
from gcs.experiments.protocol import StudyProtocol, WallRule
from gcs.swarm.fields import close_pairs
from gcs.swarm.mix import AlgorithmMix
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import NOT_FOUND, SwarmSearch
from gcs.swarm.streams import RunStreams, run_keys
from gcs.swarm.update import wall_velocity_memory
from sim.swept import contact_onsets
from sim.vehicle_model import MultirotorParams, velocity_model

StepCallback = Callable[[int], None]

EXIT_SPEED_MPS = 0.3
"""How fast a vehicle found inside an obstacle's zone is sent out (the supervisor's default return speed)."""


class Steering(Protocol):
    """Where a batch's velocities come from instead of :meth:`SwarmSearch.desired_velocity` (the decentralised model)."""

    def steer(self, step: int, search: SwarmSearch, position_m: np.ndarray, memory_mps: np.ndarray) -> np.ndarray:
        """The commanded velocities ``(R, N, 3)`` of the active runs (after ``search.observe``)."""
        ...

    def select(self, runs: np.ndarray) -> None:
        """Keep only the runs ``runs`` (indices into the active runs, in order), as finished runs leave the batch."""
        ...


WALL_TOLERANCE_M = 1e-9
"""A vehicle this close to a wall of the box is at it (positions are clamped to the box exactly)."""


@dataclass(frozen=True)
class BatchResult:
    """Per-run outcomes of one (algorithm, swarm size) batch.

    ``steps_to_goal[:, g]`` is the step at which goal ``g`` was found, or -1;
    ``min_separation_m`` is the closest approach of any pair, capped at
    ``watch_radius_m`` (the contact distance plus two steps' travel: pairs
    starting a step farther apart cannot touch within it and are not measured).
    """

    algorithm: AlgorithmName
    swarm_size: int
    seed: int
    steps_to_goal: np.ndarray  # (R, G) int
    crashes: np.ndarray  # (R,) int
    min_separation_m: np.ndarray  # (R,) float
    steps_run: np.ndarray  # (R,) int
    watch_radius_m: float
    wall_crashes: np.ndarray | None = None  # (R,) int: crashes with a vehicle of the pair at a wall
    stranded: np.ndarray | None = None  # (R,) bool: ended unfinished with the whole swarm on one face of the box
    obstacle_entries: np.ndarray | None = None  # (R,) int: a body touching an obstacle, having been clear (with obstacles)
    obstacle_would_enter: np.ndarray | None = None  # (R,) int: vehicle-steps the algorithm's command flew into a zone

    @property
    def runs(self) -> int:
        return len(self.crashes)

    @property
    def found_all(self) -> np.ndarray:
        return np.all(self.steps_to_goal != NOT_FOUND, axis=-1)

    def steps_to_all(self, max_steps: int) -> np.ndarray:
        """Steps to find every goal; runs that did not count as ``max_steps`` (censored)."""
        return np.where(self.found_all, self.steps_to_goal[:, -1], max_steps)


def _initial_state(
    protocol: StudyProtocol, agents: int, streams: RunStreams, course: ObstacleCourse | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Positions uniform in the inset arena (outside the obstacles); velocities of uniform direction and speed in [0, limit]."""
    runs = streams.runs
    low = np.asarray(protocol.arena_min_m) + protocol.collision_radius_m
    high = np.asarray(protocol.arena_max_m) - protocol.collision_radius_m
    position = streams.uniform(low, high, (runs, agents, 3)) if course is None else course.starts(streams, low, high, agents)
    direction = streams.normal((runs, agents, 3))
    direction /= np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-12)
    speed = streams.uniform(0.0, protocol.params.speed_limit_mps, (runs, agents, 1))
    return position, direction * speed


@dataclass(frozen=True)
class BatchPart:
    """Runs ``first_run .. first_run + runs - 1`` of ``algorithm`` with the cell seed ``seed``."""

    algorithm: AlgorithmName
    runs: int
    seed: int
    first_run: int = 0


def run_batch(
    protocol: StudyProtocol,
    algorithm: AlgorithmName,
    swarm_size: int,
    runs: int,
    seed: int,
    on_step: StepCallback | None = None,
    first_run: int = 0,
    steering: Steering | None = None,
) -> BatchResult:
    """Simulate runs ``first_run .. first_run + runs - 1`` of ``algorithm`` with ``swarm_size`` vehicles.

    Each run draws from its own random stream (:mod:`gcs.swarm.streams`), so
    run ``k`` of a cell gives the same result however many runs share its batch.
    """
    return run_mixed_batch(protocol, swarm_size, [BatchPart(algorithm, runs, seed, first_run)], on_step, steering)[0]


def run_mixed_batch(
    protocol: StudyProtocol,
    swarm_size: int,
    parts: Sequence[BatchPart],
    on_step: StepCallback | None = None,
    steering: Steering | None = None,
) -> list[BatchResult]:
    """Simulate the runs of every part (any algorithms, one swarm size) as one batch; one result per part.

    Runs of different algorithms step together (:class:`gcs.swarm.mix.AlgorithmMix`),
    so numpy's per-call cost is paid once per step for all of them. Each run
    keeps its own random stream and its own algorithm, so every part's result
    equals what :func:`run_batch` gives for it alone. ``steering`` replaces
    the centralised velocity update (:class:`Steering`).
    """
    if swarm_size < 1:
        raise ValueError(f"run_batch: swarm_size must be >= 1, got {swarm_size}")
    if not parts:
        raise ValueError("run_mixed_batch: at least one part is needed")
    for part in parts:
        if part.runs < 1:
            raise ValueError(f"run_batch: runs must be >= 1, got {part.runs} ({part.algorithm.value})")
    keep_freed_memory()  # the step's temporaries reuse the heap instead of faulting in fresh pages
    streams = RunStreams(np.concatenate([run_keys(part.seed, part.first_run, part.runs) for part in parts]))
    runs = streams.runs
    algorithms = {part.algorithm for part in parts}
    algorithm: AlgorithmName | AlgorithmMix = (
        parts[0].algorithm if len(algorithms) == 1 else AlgorithmMix.of([part.algorithm for part in parts], [part.runs for part in parts])
    )
    params = protocol.algorithm_params
    dt_s = protocol.dt_s
    course = _course(protocol)
    position, command = _initial_state(protocol, swarm_size, streams, course)
    velocity = command.copy()
    model = velocity_model(protocol.vehicle_model)
    model_params = MultirotorParams(model=protocol.vehicle_model, max_speed_mps=params.speed_limit_mps)
    kinematic = protocol.vehicle_model == "kinematic"
    substeps = 1 if kinematic else max(1, round(protocol.physics_rate_hz / protocol.rate_hz))
    substep_s = dt_s / substeps
    low = np.asarray(protocol.arena_min_m) + protocol.collision_radius_m
    high = np.asarray(protocol.arena_max_m) - protocol.collision_radius_m
    # The bounds repeated for every agent: numpy is several times slower broadcasting a (3,) operand over (R, N, 3).
    # The active runs are always a prefix of these rows.
    low_per_agent = np.ascontiguousarray(np.broadcast_to(low, position.shape))
    high_per_agent = np.ascontiguousarray(np.broadcast_to(high, position.shape))
    contact_m = 2.0 * protocol.collision_radius_m
    # A pair can touch within one step only if it starts within reach: contact plus both vehicles' travel.
    reach_m = contact_m + 2.0 * params.speed_limit_mps * dt_s
    watch_m = max(params.safety_distance_m, reach_m)
    reflect = protocol.walls is WallRule.REFLECT

    search = SwarmSearch(
        algorithm,
        params,
        np.array(protocol.goals_m),
        protocol.detection_radius_m,
        streams,
        batch_shape=(runs,),
        obstacles=course.zones if course is not None else None,
    )
    steps_to_goal = np.full((runs, len(protocol.goals_m)), NOT_FOUND)
    steps_run = np.full(runs, protocol.max_steps)
    crashes = np.zeros(runs, dtype=np.int64)
    wall_crashes = np.zeros(runs, dtype=np.int64)
    min_separation = np.full(runs, reach_m)
    active = np.arange(runs)
    contact_keys = _initial_contacts(position, contact_m)
    memory = command
    obstacle_entries = np.zeros(runs, dtype=np.int64)
    obstacle_would_enter = np.zeros(runs, dtype=np.int64)
    touching = course.touching(position) if course is not None else None

    for step in range(protocol.max_steps):
        search.observe(step, position)
        finished = search.finished
        if finished.any():
            done = active[finished]
            steps_to_goal[done] = search.found_at_step[finished]
            steps_run[done] = step
            keep = np.flatnonzero(~finished)  # indices: a dozen arrays are cut with it
            active, position, velocity, memory = active[keep], position[keep], velocity[keep], memory[keep]
            touching = touching[keep] if touching is not None else None
            search.select(keep)
            streams.select(keep)
            if steering is not None:
                steering.select(keep)
            if len(active) == 0:
                break
        pairs = close_pairs(position, watch_m)
        command = search.desired_velocity(position, memory, pairs) if steering is None else steering.steer(step, search, position, memory)
        if course is not None:
            obstacle_would_enter[active] += course.would_enter(position, command, dt_s)
            command = course.filter(position, command)
        start = position
        low_now, high_now = low_per_agent[: len(active)], high_per_agent[: len(active)]
        if kinematic:
            # The kinematic model flies the (already speed-limited) command: one clamp, no substeps.
            position = np.minimum(np.maximum(position + command * dt_s, low_now), high_now)
        else:
            for _ in range(substeps):
                velocity = model(velocity, command, substep_s, model_params)
                moved = position + velocity * substep_s
                position = np.minimum(np.maximum(moved, low_now), high_now)
                velocity = np.where(position != moved, 0.0, velocity)
        memory = (
            command if protocol.walls is WallRule.COMMAND else wall_velocity_memory(command, position, low_now, high_now, reflect=reflect)
        )
        if course is not None and touching is not None:
            now_touching = course.touching(position)
            obstacle_entries[active] += np.sum(now_touching & ~touching, axis=-1)
            touching = now_touching
        half = len(pairs.first) // 2  # close_pairs lists each pair with i < k first
        near = pairs.distance_m[:half] <= reach_m
        if len(contact_keys) or near.any():
            contact_keys = _count_contacts(
                pairs.first[:half][near],
                pairs.second[:half][near],
                start,
                position,
                active,
                swarm_size,
                contact_m,
                contact_keys,
                crashes,
                min_separation,
                walls=(low, high, wall_crashes),
            )
        if on_step is not None:
            on_step(step)
    stranded = np.zeros(runs, dtype=bool)
    if len(active):
        steps_to_goal[active] = search.found_at_step
        stranded[active] = swarm_on_one_face(position, low, high)
    results = []
    bounds = np.cumsum([0] + [part.runs for part in parts])
    for part, begin, stop in zip(parts, bounds[:-1], bounds[1:], strict=True):
        mine = slice(begin, stop)
        results.append(
            BatchResult(
                part.algorithm,
                swarm_size,
                part.seed,
                steps_to_goal[mine],
                crashes[mine],
                min_separation[mine],
                steps_run[mine],
                reach_m,
                wall_crashes[mine],
                stranded[mine],
                obstacle_entries[mine] if course is not None else None,
                obstacle_would_enter[mine] if course is not None else None,
            )
        )
    return results


def _course(protocol: StudyProtocol) -> ObstacleCourse | None:
    """The protocol's obstacles as the engine uses them; ``None`` without obstacles (the paper's study)."""
    if not protocol.obstacles:
        return None
    return ObstacleCourse.of(
        protocol.obstacle_set,
        protocol.collision_radius_m,
        protocol.obstacle_margin_m,
        protocol.dt_s,
        protocol.obstacle_rule,
        exit_speed_mps=min(EXIT_SPEED_MPS, protocol.params.speed_limit_mps),
    )


def swarm_on_one_face(position_m: np.ndarray, low_m: np.ndarray, high_m: np.ndarray) -> np.ndarray:
    """Per run ``(R,)``: every agent of ``position_m`` ``(R, N, 3)`` at the same face of the box ``[low_m, high_m]``.

    Such a swarm is stranded: the goal and every best it has found lie off
    or on that face, the wall stops each component pointing through it, and
    nothing in equation 1 then points back into the room.
    """
    at_low = np.all(position_m <= low_m + WALL_TOLERANCE_M, axis=-2)
    at_high = np.all(position_m >= high_m - WALL_TOLERANCE_M, axis=-2)
    return np.any(at_low | at_high, axis=-1)


def _initial_contacts(position_m: np.ndarray, contact_m: float) -> np.ndarray:
    """Keys of the pairs already in contact at the start (not crashes until they have separated)."""
    agents = position_m.shape[1]
    pairs = close_pairs(position_m, contact_m)
    half = len(pairs.first) // 2
    first, second = pairs.first[:half], pairs.second[:half]
    inside = pairs.distance_m[:half] < contact_m
    first, second = first[inside], second[inside]
    run = first // agents
    return np.sort((run * agents + first % agents) * agents + second % agents)


def _count_contacts(
    first: np.ndarray,
    second: np.ndarray,
    start_m: np.ndarray,
    end_m: np.ndarray,
    active: np.ndarray,
    agents: int,
    contact_m: float,
    contact_keys: np.ndarray,
    crashes: np.ndarray,
    min_separation: np.ndarray,
    walls: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Count contact onsets over one step (in place) and return the pairs in contact at its end.

    ``walls`` = ``(low_m, high_m, wall_crashes)``: onsets with either vehicle
    at a wall of that box at the end of the step are also counted in
    ``wall_crashes`` (in place).

    Pairs are those found within the watch radius at the start of the step,
    which every pair that can touch within the step is; each unordered pair
    is taken once (``first < second``).
    """
    upper = first < second
    first, second = first[upper], second[upper]
    start = start_m.reshape(-1, 3)
    end = end_m.reshape(-1, 3)
    run = np.take(active, first // agents)
    keys = (run * agents + first % agents) * agents + second % agents
    offset_start = np.take(start, first, axis=0) - np.take(start, second, axis=0)
    offset_end = np.take(end, first, axis=0) - np.take(end, second, axis=0)
    onset, closest, in_contact = contact_onsets(offset_start, offset_end, contact_m, keys, contact_keys)
    if onset.any():
        crashes += np.bincount(run[onset], minlength=len(crashes))
        if walls is not None:
            low, high, wall_crashes = walls
            # Only the vehicles of this step's onsets are looked at (first's, then second's).
            ends = np.take(end, np.concatenate([first[onset], second[onset]]), axis=0)
            at_wall = np.any((ends <= low + WALL_TOLERANCE_M) | (ends >= high - WALL_TOLERANCE_M), axis=-1)
            count = int(onset.sum())
            both = at_wall[:count] | at_wall[count:]
            wall_crashes += np.bincount(run[onset][both], minlength=len(wall_crashes))
    if len(run):
        # Pairs come grouped by run (close_pairs orders them swarm by swarm): one minimum per group.
        boundaries = np.flatnonzero(np.concatenate(([True], run[1:] != run[:-1])))
        groups = run[boundaries]
        min_separation[groups] = np.minimum(min_separation[groups], np.minimum.reduceat(closest, boundaries))
    return in_contact
