"""Closed loop with the real vehicle dynamics: swarms sent head-on at each other never reach contact.

Vehicles follow their setpoints with :func:`sim.vehicle_model.step_velocity_first_order`
(first-order lag, bounded acceleration) at 100 Hz; the supervisor runs at 10 Hz on
the true positions and velocities. Every group of 2-5 vehicles is sent at full
speed toward one meeting point, every tick, for the whole flight. Many groups
fly at once in one arena, far enough apart not to meet each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.safety import Supervisor, SwarmSnapshot
from gcs.safety.rules import Rule
from gcs.swarm.params import SIMULATION_PRESET
from sim.kernel.neighbours import neighbour_pairs
from sim.vehicle_model import MultirotorParams, step_velocity_first_order

PHYSICS_DT_S = 0.01
PERIOD_S = 0.1
STEPS_PER_TICK = 10
FLIGHT_S = 5.0
VEHICLE = MultirotorParams()  # a Crazyflie-class vehicle: tau 0.2 s, 5 m/s^2, radius 0.05 m
CONTACT_M = 2.0 * VEHICLE.radius_m
GROUPS_PER_FLIGHT = 30
GROUP_SPACING_M = 6.0
START_SEPARATION_M = 0.6
SEEDS = range(4)


@dataclass(frozen=True)
class HeadOnFlight:
    positions_m: np.ndarray  # (N, 3)
    meeting_m: np.ndarray  # (N, 3): where each vehicle is sent
    group: np.ndarray  # (N,)
    arena: ArenaConfig


def head_on_flight(rng: np.random.Generator, vertical_spread: float, groups: int = GROUPS_PER_FLIGHT) -> HeadOnFlight:
    """Groups of 2-5 vehicles around meeting points on a grid; a pair starts exactly opposite.

    ``vertical_spread`` scales the vertical part of the directions to the
    meeting point (0: every vehicle at the meeting point's height).
    """
    side = int(np.ceil(np.sqrt(groups)))
    cells = np.arange(groups)
    centres = np.column_stack([(cells % side + 0.5) * GROUP_SPACING_M, (cells // side + 0.5) * GROUP_SPACING_M, np.full(groups, 2.0)])
    sizes = rng.integers(2, 6, groups)
    group = np.repeat(cells, sizes)
    count = group.size
    radius_m = np.repeat(rng.uniform(0.8, 2.0, groups), sizes) * rng.uniform(0.7, 1.0, count)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    pair_firsts = starts[sizes == 2]
    redraw = np.ones(count, dtype=bool)
    directions = np.zeros((count, 3))
    while redraw.any():  # redraw the groups that start too close together (a few rounds)
        drawn = rng.normal(size=(count, 3)) * np.array([1.0, 1.0, vertical_spread])
        directions = np.where(redraw[:, None], drawn / np.linalg.norm(drawn, axis=1, keepdims=True), directions)
        directions[pair_firsts + 1] = -directions[pair_firsts]  # a pair starts exactly head-on
        positions = centres[group] + directions * radius_m[:, None]
        first, _, _ = neighbour_pairs(positions, START_SEPARATION_M)
        redraw = np.isin(group, group[first])
    meeting = centres[group] + np.repeat(rng.normal(0.0, 0.05, (groups, 3)) * np.array([1.0, 1.0, vertical_spread]), sizes, axis=0)
    arena = ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(side * GROUP_SPACING_M, side * GROUP_SPACING_M, 4.0))
    return HeadOnFlight(positions, meeting, group, arena)


def closest_per_group(flight: HeadOnFlight, separation_guard: bool) -> tuple[np.ndarray, dict[str, int]]:
    """Fly it; the closest centre distance within each group over every physics step, and the interventions."""
    safety = SafetyConfig()  # max_speed_mps 1.0: a pair closes at up to 2 m/s
    supervisor = Supervisor(safety, flight.arena, PERIOD_S, SIMULATION_PRESET.safety_distance_m, separation_guard=separation_guard)
    positions = flight.positions_m.copy()
    count = positions.shape[0]
    velocities = np.zeros((count, 3))
    ids = tuple(f"v{index}" for index in range(count))
    state = supervisor.initial_state(count)
    closest = np.full(flight.group.max() + 1, np.inf)
    for tick in range(round(FLIGHT_S / PERIOD_S)):
        to_meeting = flight.meeting_m - positions
        desired = safety.max_speed_mps * to_meeting / np.maximum(np.linalg.norm(to_meeting, axis=1, keepdims=True), 1e-9)
        shot = SwarmSnapshot(
            tick * PERIOD_S, ids, positions, velocities, np.zeros(count), np.ones(count, dtype=bool), np.ones(count, dtype=bool)
        )
        decision = supervisor.filter(shot, desired, state)
        state = decision.state
        for _ in range(STEPS_PER_TICK):
            new_velocities = step_velocity_first_order(velocities, decision.setpoints_mps, PHYSICS_DT_S, VEHICLE)
            positions = positions + 0.5 * (velocities + new_velocities) * PHYSICS_DT_S
            velocities = new_velocities
            first, second, distances = neighbour_pairs(positions, 1.0)
            assert np.all(flight.group[first] == flight.group[second]), "groups stay apart"
            np.minimum.at(closest, flight.group[first], distances)
    return closest, dict(state.intervention_counts)


@pytest.fixture(
    scope="module", params=[(seed, shape) for shape in ("level", "3d") for seed in SEEDS], ids=lambda param: f"{param[1]}-{param[0]}"
)
def flight(request) -> tuple[str, HeadOnFlight]:
    seed, shape = request.param
    spread = 0.0 if shape == "level" else 0.15
    return shape, head_on_flight(np.random.default_rng([seed, 31]), spread)


def test_with_the_guard_no_head_on_swarm_reaches_contact(flight):
    _, head_on = flight
    closest, counts = closest_per_group(head_on, separation_guard=True)
    assert np.all(np.isfinite(closest)), "every group came within 1 m"
    assert closest.min() > CONTACT_M, f"closest approach {closest.min():.3f} m, contact below {CONTACT_M} m"
    assert counts[Rule.SEPARATION_GUARD] > 0


def test_without_the_guard_the_same_swarms_reach_contact(flight):
    """The same flights with ``separation_guard=False``: the supervisor's other rules do not prevent contact.

    Groups at one height all reach contact; at different heights the downdraft
    rule keeps some vehicles apart, but every head-on pair still collides.
    """
    shape, head_on = flight
    closest, _ = closest_per_group(head_on, separation_guard=False)
    in_contact = closest < CONTACT_M
    pairs_only = np.bincount(head_on.group) == 2
    assert pairs_only.any() and np.all(in_contact[pairs_only])
    assert in_contact.mean() > (0.9 if shape == "level" else 0.3), f"only {in_contact.sum()} of {in_contact.size} groups reached contact"
