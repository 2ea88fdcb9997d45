"""What obstacles cost one mission-loop tick: the algorithm's obstacle field and the supervisor's obstacle rule.

    .venv/bin/python bench/bench_obstacles.py [--sizes 5,100,1000] [--obstacles 0,4,32] [--ticks 21]

For each swarm size N the vehicles are spread at about one per 2 m^3 in a
square arena sized for N (heights 1.0-3.0 m), and M vertical cylinders of
0.3 m radius stand on a grid across it (full height; vehicles drawn inside
one are moved out along x). A tick is ``SwarmSearch.observe`` +
``desired_velocity`` (FFPSO-GRAV, the simulation preset, obstacle field on)
and ``Supervisor.filter`` (obstacle rule on); the swarm then moves by its
setpoints. The first tick is a warm-up; the median of the others is printed,
with the ratio to the same N without obstacles (M = 0 runs neither).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.obstacles import Cylinder, ObstacleSet
from gcs.safety import Supervisor, SwarmSnapshot
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.search import SwarmSearch

PERIOD_S = 0.1
VOLUME_PER_VEHICLE_M3 = 2.0
LOW_HEIGHT_M, HIGH_HEIGHT_M = 1.0, 3.0
PILLAR_RADIUS_M = 0.3
CLEARANCE_M = 0.2  # a 0.05 m vehicle plus the default margin


def pillars(count: int, side_m: float, height_m: float) -> ObstacleSet:
    """``count`` pillars on a square grid over the arena."""
    per_row = int(np.ceil(np.sqrt(count))) if count else 0
    spots = (np.arange(per_row) + 0.5) * side_m / max(per_row, 1)
    shapes = [
        Cylinder(f"p{index}", (float(spots[index % per_row]), float(spots[index // per_row])), PILLAR_RADIUS_M, 0.0, height_m)
        for index in range(count)
    ]
    return ObstacleSet.of(shapes)


def tick_ms(size: int, obstacle_count: int, ticks: int, seed: int) -> float:
    side_m = float(np.sqrt(size * VOLUME_PER_VEHICLE_M3 / (HIGH_HEIGHT_M - LOW_HEIGHT_M))) + 2.0
    arena = ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(side_m, side_m, 4.0))
    obstacles = pillars(obstacle_count, side_m, 4.0)
    rng = np.random.default_rng(seed)
    positions = np.column_stack([rng.uniform(1.0, side_m - 1.0, (size, 2)), rng.uniform(LOW_HEIGHT_M, HIGH_HEIGHT_M, size)])
    if obstacle_count:
        inside = np.flatnonzero(obstacles.inflated(CLEARANCE_M).inside(positions))
        positions[inside, 0] += 2.0 * (PILLAR_RADIUS_M + CLEARANCE_M)  # out of the pillar, along x
    velocities = rng.uniform(-0.5, 0.5, (size, 3))
    supervisor = Supervisor(
        SafetyConfig(), arena, PERIOD_S, SIMULATION_PRESET.safety_distance_m, obstacles=obstacles, vehicle_radii_m=np.full(size, 0.05)
    )
    field = obstacles.inflated(CLEARANCE_M) if obstacle_count else None
    search = SwarmSearch(AlgorithmName.FFPSO_GRAV, SIMULATION_PRESET, np.array([[side_m / 2, side_m / 2, 2.0]]), 0.05, rng, obstacles=field)
    state = supervisor.initial_state(size)
    ids = tuple(f"v{index}" for index in range(size))
    times = []
    for step in range(ticks):
        started = time.perf_counter()
        search.observe(step, positions)
        desired = search.desired_velocity(positions, velocities)
        snapshot = SwarmSnapshot(step * PERIOD_S, ids, positions, velocities, np.zeros(size), np.ones(size, bool), np.ones(size, bool))
        decision = supervisor.filter(snapshot, desired, state)
        times.append(time.perf_counter() - started)
        state, velocities = decision.state, decision.setpoints_mps
        positions = positions + velocities * PERIOD_S
    return 1e3 * float(np.median(times[1:]))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="5,100,1000")
    parser.add_argument("--obstacles", default="0,4,32")
    parser.add_argument("--ticks", type=int, default=21)
    args = parser.parse_args()
    sizes = [int(value) for value in args.sizes.split(",")]
    counts = [int(value) for value in args.obstacles.split(",")]
    print(f"{'N':>6} {'M':>4} {'tick ms':>9} {'x M=0':>7}")
    for size in sizes:
        plain = tick_ms(size, 0, args.ticks, seed=size)
        for count in counts:
            ms = plain if count == 0 else tick_ms(size, count, args.ticks, seed=size)
            print(f"{size:>6} {count:>4} {ms:>9.2f} {ms / plain:>7.2f}")


if __name__ == "__main__":
    main()
