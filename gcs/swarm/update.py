"""The velocity updates of PSO, PSO-CA, FFPSO-LIN and FFPSO-GRAV (equations 1-7).

Pure functions: arrays in, arrays out, randomness from an explicit
``numpy.random.Generator``. Shapes are ``(..., N, 3)``: the same code serves
one live swarm ``(N, 3)`` and a batch of runs ``(R, N, 3)``. There is exactly
one implementation of each equation, here.

Velocities are metres per second and the update runs once per control period
``dt_s``, so equation 2 is ``x(t+1) = x(t) + v(t+1) * dt_s``.
"""

from __future__ import annotations

import math

import numpy as np

from gcs.obstacles import ObstacleSet
from gcs.swarm.fields import (
    ClosePairs,
    close_pairs,
    grav_field_magnitude,
    linear_field_magnitude,
)
from gcs.swarm.mix import ALGORITHM_ORDER, AlgorithmMix
from gcs.swarm.obstacle_field import obstacle_field
from gcs.swarm.params import AlgorithmName, SwarmParams
from gcs.swarm.streams import UniformSource
from sim.kernel.arrays import per_agent, per_component
from sim.kernel.neighbours import squared_norm


class SwarmShapeError(ValueError):
    """Arrays of an update whose shapes do not fit together (they would broadcast into nonsense)."""


def check_agent_shapes(position_m: np.ndarray, velocity_mps: np.ndarray, personal_best_m: np.ndarray, global_best_m: np.ndarray) -> None:
    """Positions, velocities and personal bests ``(..., N, 3)`` alike, the global best ``(..., 3)``.

    Without this a per-agent array passed as the global best (``(N, 3)``
    for one swarm) broadcasts silently to ``(N, N, 3)``.
    """
    shape = np.shape(position_m)
    if len(shape) < 2 or shape[-1] != 3:
        raise SwarmShapeError(f"position_m must be (..., N, 3), got {shape}")
    for name, value in (("velocity_mps", velocity_mps), ("personal_best_m", personal_best_m)):
        if np.shape(value) != shape:
            raise SwarmShapeError(f"{name} must have the shape of position_m {shape}, got {np.shape(value)}")
    expected = (*shape[:-2], 3)
    if np.shape(global_best_m) != expected:
        raise SwarmShapeError(f"global_best_m must be one point per swarm {expected}, got {np.shape(global_best_m)}")


def draw_coefficients(rng: UniformSource, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray]:
    """``r1`` and ``r2`` of equation 1: uniform on [0, 1), per agent and component.

    Both come from one draw of shape ``(..., N, 6)`` (leading axes kept, as
    :class:`gcs.swarm.streams.RunStreams` needs), split in two.
    """
    both = rng.random((*tuple(shape[:-1]), 2 * shape[-1]))
    return both[..., : shape[-1]], both[..., shape[-1] :]


def pso_velocity(
    velocity_mps: np.ndarray,
    position_m: np.ndarray,
    personal_best_m: np.ndarray,
    global_best_m: np.ndarray,
    r1: np.ndarray,
    r2: np.ndarray,
    params: SwarmParams,
) -> np.ndarray:
    """Equation 1: ``w v + theta1 r1 (p - x) + theta2 r2 (g - x)``.

    ``global_best_m`` is ``(..., 3)`` (one per swarm) and broadcasts over
    agents; shapes are checked (:func:`check_agent_shapes`).
    """
    check_agent_shapes(position_m, velocity_mps, personal_best_m, global_best_m)
    # Summed in place, in the equation's order: (w v + theta1 r1 (p - x)) + theta2 r2 (g - x).
    cognitive = np.subtract(personal_best_m, position_m, dtype=float)
    cognitive *= params.theta1 * r1
    social = per_agent(np.asarray(global_best_m, dtype=float), np.shape(position_m)[-2])
    social -= position_m
    social *= params.theta2 * r2
    velocity = params.omega * np.asarray(velocity_mps, dtype=float)
    velocity += cognitive
    velocity += social
    return velocity


def integrate_position(position_m: np.ndarray, velocity_mps: np.ndarray, dt_s: float) -> np.ndarray:
    """Equation 2 for an ideal point mass: ``x(t+1) = x(t) + v(t+1) dt``."""
    return position_m + velocity_mps * dt_s


def _pairs_within_safety_distance(position_m: np.ndarray, params: SwarmParams, pairs: ClosePairs | None) -> ClosePairs:
    """The close pairs within S, from ``pairs`` (found with a radius >= S) when given."""
    if pairs is None:
        return close_pairs(position_m, params.safety_distance_m)
    return pairs.select(pairs.distance_m <= params.safety_distance_m)


def force_field(algorithm: AlgorithmName, position_m: np.ndarray, params: SwarmParams, pairs: ClosePairs | None = None) -> np.ndarray:
    """``ff_i`` of equation 4 with the field of equation 5 (LIN) or 7 (GRAV).

    ``pairs``: close pairs of ``position_m`` already found with a radius of
    at least the safety distance, to save finding them again.
    """
    pairs = _pairs_within_safety_distance(position_m, params, pairs)
    if algorithm is AlgorithmName.FFPSO_LIN:
        magnitude = linear_field_magnitude(pairs.distance_m, params.safety_distance_m)
    elif algorithm is AlgorithmName.FFPSO_GRAV:
        magnitude = grav_field_magnitude(
            pairs.distance_m, params.safety_distance_m, params.p, params.contact_distance_m, params.grav_min_gap_m
        )
    else:
        raise ValueError(f"{algorithm.value} has no force field")
    return pairs.sum_per_agent(magnitude)


def collision_avoidance(position_m: np.ndarray, params: SwarmParams, pairs: ClosePairs | None = None) -> tuple[np.ndarray, np.ndarray]:
    """PSO-CA's move-apart rule.

    An agent with any other agent within the safety distance suspends the
    PSO update and moves straight away from its close neighbours at
    ``avoidance_speed_mps``: along the sum of the unit vectors from each
    close neighbour to it (the nearest neighbour's alone if that sum
    cancels). It keeps doing so, tick by tick, until no neighbour is within
    the safety distance.

    Returns ``(avoiding, velocity_mps)``: a ``(..., N)`` mask and the
    move-apart velocity ``(..., N, 3)`` (zero where not avoiding).
    """
    pairs = _pairs_within_safety_distance(position_m, params, pairs)
    pairs = pairs.select(pairs.distance_m < params.safety_distance_m)
    size = math.prod(pairs.agent_shape)
    avoiding = (np.bincount(pairs.first, minlength=size) > 0).reshape(pairs.agent_shape)
    movers = np.flatnonzero(avoiding)  # only these agents' directions are worked out
    direction = pairs.sum_per_agent(np.ones_like(pairs.distance_m)).reshape(-1, 3)[movers]
    norm = np.sqrt(squared_norm(direction))
    cancelled = norm < 1e-9
    direction = direction / per_component(np.where(cancelled, 1.0, norm))
    if cancelled.any():
        # The unit vectors cancel (e.g. an agent midway between two): move away from the nearest alone.
        order = np.lexsort((pairs.distance_m, pairs.first))
        agents, first_of_agent = np.unique(pairs.first[order], return_index=True)
        nearest_unit = np.zeros((size, 3))
        nearest_unit[agents] = pairs.unit[order][first_of_agent]
        direction = np.where(per_component(cancelled), nearest_unit[movers], direction)
    velocity = np.zeros((size, 3))
    velocity[movers] = params.avoidance_speed_mps * direction
    return avoiding, velocity.reshape((*pairs.agent_shape, 3))


def wall_velocity_memory(
    command_mps: np.ndarray,
    position_m: np.ndarray,
    low_m: np.ndarray,
    high_m: np.ndarray,
    tolerance_m: float = 1e-9,
    *,
    reflect: bool = False,
) -> np.ndarray:
    """The velocity to remember as ``v_i(t)`` for equation 1: the command less what a wall stopped.

    A vehicle at a wall of the box ``[low_m, high_m]`` (within
    ``tolerance_m``) did not fly the component of its command that points
    out through that wall, so that component is zeroed; every other
    component is kept. Remembering the unclamped command instead makes the
    inertia term ``omega v`` push the agent into the wall again each step,
    so it stays pinned there.

    ``reflect``: the blocked component is reversed instead (PSO's
    reflecting boundary): the wall turns the vehicle back into the room.
    Dropping it strands a swarm whose every agent and best lie on one face
    of the box (all on the ceiling above the goal, say): no term of
    equation 1 then points off that face again.

    ``command_mps`` and ``position_m`` are ``(..., N, 3)``; the bounds ``(3,)``, or repeated per agent
    ``(..., N, 3)`` (the same result, several times faster for a large batch).
    """
    command = np.asarray(command_mps, dtype=float)
    position = np.asarray(position_m, dtype=float)
    if command.shape != position.shape:
        raise SwarmShapeError(f"command_mps {command.shape} and position_m {position.shape} must have the same shape")
    # The room left in the direction each component points (a zero component is zero either way).
    room = np.where(command < 0.0, position - np.asarray(low_m, dtype=float), np.asarray(high_m, dtype=float) - position)
    return np.where(room <= tolerance_m, -command if reflect else 0.0, command)


def clip_speed(velocity_mps: np.ndarray, speed_limit_mps: float) -> np.ndarray:
    """Scale each velocity down to at most ``speed_limit_mps``, keeping its direction."""
    speed = np.sqrt(squared_norm(velocity_mps))
    scale = np.minimum(1.0, speed_limit_mps / np.maximum(speed, 1e-12))
    return velocity_mps * per_component(scale)


def next_velocity(
    algorithm: AlgorithmName | AlgorithmMix,
    velocity_mps: np.ndarray,
    position_m: np.ndarray,
    personal_best_m: np.ndarray,
    global_best_m: np.ndarray,
    params: SwarmParams,
    rng: UniformSource,
    pairs: ClosePairs | None = None,
    obstacles: ObstacleSet | None = None,
) -> np.ndarray:
    """One velocity update of ``algorithm`` for every agent, speed-limited.

    PSO: equation 1. FFPSO-LIN / FFPSO-GRAV: equation 3 (equation 1 plus
    ``theta3 * ff_i``). PSO-CA: equation 1, replaced by the move-apart
    velocity for agents within the safety distance of another. ``pairs``
    as for :func:`force_field`. An :class:`AlgorithmMix` gives each swarm
    of a batch ``(R, N, 3)`` its own algorithm; every swarm then gets
    exactly the velocities its algorithm alone would give it.

    ``obstacles``: FFPSO-LIN and FFPSO-GRAV add the obstacle field of
    :mod:`gcs.swarm.obstacle_field` to their force field (``None`` or an
    empty set: nothing is added, the update is unchanged).
    """
    r1, r2 = draw_coefficients(rng, np.shape(position_m))
    velocity = pso_velocity(velocity_mps, position_m, personal_best_m, global_best_m, r1, r2, params)
    if obstacles is not None and not len(obstacles):
        obstacles = None
    if isinstance(algorithm, AlgorithmMix):
        return clip_speed(_mixed_terms(algorithm, velocity, position_m, params, pairs, obstacles), params.speed_limit_mps)
    if algorithm in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV):
        field = force_field(algorithm, position_m, params, pairs)
        if obstacles is not None:
            field = field + obstacle_field(position_m, obstacles, params, algorithm is AlgorithmName.FFPSO_GRAV)
        velocity = velocity + params.theta3 * field
    elif algorithm is AlgorithmName.PSO_CA:
        avoiding, avoid_velocity = collision_avoidance(position_m, params, pairs)
        velocity = np.where(per_component(avoiding), avoid_velocity, velocity)
    return clip_speed(velocity, params.speed_limit_mps)


def _mixed_terms(
    mix: AlgorithmMix,
    velocity_mps: np.ndarray,
    position_m: np.ndarray,
    params: SwarmParams,
    pairs: ClosePairs | None,
    obstacles: ObstacleSet | None = None,
) -> np.ndarray:
    """Equation 1's ``velocity_mps`` plus each swarm's own term: a force field (eq. 3) or PSO-CA's move-apart."""
    if np.ndim(position_m) != 3 or len(mix.codes) != np.shape(position_m)[0]:
        raise SwarmShapeError(
            f"an AlgorithmMix of {len(mix.codes)} swarms needs positions (R, N, 3) with R = {len(mix.codes)}, got {np.shape(position_m)}"
        )
    pairs = _pairs_within_safety_distance(position_m, params, pairs)
    pair_code = np.take(mix.codes, pairs.first // pairs.agent_shape[-1])
    lin, grav, ca = (ALGORITHM_ORDER.index(name) for name in (AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV, AlgorithmName.PSO_CA))
    field_swarms = mix.mask(AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV)
    if field_swarms.any():
        in_field = (pair_code == lin) | (pair_code == grav)
        field_pairs = pairs.select(in_field)
        field_pairs_code = pair_code if field_pairs is pairs else pair_code[in_field]
        magnitude = np.where(
            field_pairs_code == grav,
            grav_field_magnitude(
                field_pairs.distance_m, params.safety_distance_m, params.p, params.contact_distance_m, params.grav_min_gap_m
            ),
            linear_field_magnitude(field_pairs.distance_m, params.safety_distance_m),
        )
        field = field_pairs.sum_per_agent(magnitude)
        if obstacles is not None:
            field = field + obstacle_field(position_m, obstacles, params, (mix.codes == grav)[:, None])
        with_field = velocity_mps + params.theta3 * field
        in_field_swarm = np.repeat(field_swarms, with_field[0].size).reshape(with_field.shape)
        velocity_mps = np.where(in_field_swarm, with_field, velocity_mps)
    if (mix.codes == ca).any():
        avoiding, avoid_velocity = collision_avoidance(position_m, params, pairs.select(pair_code == ca))
        movers = np.flatnonzero(avoiding)  # a copy with the moving agents' velocities replaced
        velocity_mps = np.array(velocity_mps, dtype=float, order="C")
        velocity_mps.reshape(-1, 3)[movers] = avoid_velocity.reshape(-1, 3)[movers]
    return velocity_mps
