"""One mission-loop tick (algorithm + safety supervisor) for large simulated swarms.

    .venv/bin/python bench/bench_large_swarm.py [--sizes 10,100,1000,10000] [--ticks 21] [--dense-up-to 1000] [--no-unguarded]

For each swarm size N the vehicles are spread at about one vehicle per 2 m^3
(a square box sized for N, heights 1.0-3.0 m) with random velocities. A tick
is ``SwarmSearch.observe`` + ``desired_velocity`` (FFPSO-GRAV, the simulation
preset) and ``Supervisor.filter``; the swarm then moves by its setpoints, so
every tick sees a new configuration. The first tick is a warm-up; the median
of the others is printed per N, with the ratio to the previous N and the
growth exponent (slope of log time over log N; all-pairs work would be 2).
The supervisor runs with its separation guard (the default); the same ticks
are also timed through a supervisor built with ``separation_guard=False``
("no guard" column; ``--no-unguarded`` skips it), which shows what the guard
costs. With ``--dense-up-to`` the frozen dense ``(N, N)`` supervisor of the
tests (which predates the guard) is timed on the same ticks for comparison,
up to that N.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.config.models import ArenaConfig, SafetyConfig
from gcs.safety import Supervisor, SwarmSnapshot
from gcs.swarm.params import SIMULATION_PRESET, AlgorithmName
from gcs.swarm.search import SwarmSearch

PERIOD_S = 0.1
VOLUME_PER_VEHICLE_M3 = 2.0
LOW_HEIGHT_M, HIGH_HEIGHT_M = 1.0, 3.0
EDGE_M = 0.5  # between the spread and the fence


@dataclass(frozen=True)
class TickTimes:
    algorithm_ms: float
    supervisor_ms: float
    unguarded_supervisor_ms: float | None
    dense_supervisor_ms: float | None

    @property
    def total_ms(self) -> float:
        return self.algorithm_ms + self.supervisor_ms


def parse_sizes(text: str) -> list[int]:
    sizes = [int(part) for part in text.split(",") if part.strip()]
    if not sizes or min(sizes) < 2:
        raise argparse.ArgumentTypeError(f"sizes must be integers >= 2, got {text!r}")
    return sizes


def arena_for(count: int, safety: SafetyConfig) -> tuple[ArenaConfig, float]:
    """An arena whose fence holds a square spread of ``count`` vehicles at the bench density."""
    side_m = float(np.sqrt(VOLUME_PER_VEHICLE_M3 * count / (HIGH_HEIGHT_M - LOW_HEIGHT_M)))
    margin_m = safety.geofence_margin_m + EDGE_M
    arena = ArenaConfig(min_m=(0.0, 0.0, 0.0), max_m=(side_m + 2.0 * margin_m, side_m + 2.0 * margin_m, HIGH_HEIGHT_M + margin_m))
    return arena, side_m


def load_dense_supervisor():
    """The dense reference supervisor kept by the safety tests, or None outside a source checkout."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    try:
        from tests.safety.dense_reference import Supervisor as DenseSupervisor
    except ImportError:
        return None
    return DenseSupervisor


def time_ticks(count: int, ticks: int, rng: np.random.Generator, dense_class, unguarded: bool) -> list[TickTimes]:
    safety = SafetyConfig()
    params = SIMULATION_PRESET
    arena, side_m = arena_for(count, safety)
    supervisor = Supervisor(safety, arena, PERIOD_S, params.safety_distance_m)
    unguarded_supervisor = Supervisor(safety, arena, PERIOD_S, params.safety_distance_m, separation_guard=False) if unguarded else None
    dense = dense_class(safety, arena, PERIOD_S, params.safety_distance_m) if dense_class is not None else None
    margin_m = safety.geofence_margin_m + EDGE_M
    positions = np.column_stack([margin_m + rng.random((count, 2)) * side_m, rng.uniform(LOW_HEIGHT_M, HIGH_HEIGHT_M, count)])
    velocities = rng.normal(0.0, 0.4, (count, 3))
    goals = np.array([[margin_m + 0.2 * side_m, margin_m + 0.8 * side_m, 2.0], [margin_m + 0.8 * side_m, margin_m + 0.2 * side_m, 2.0]])
    search = SwarmSearch(AlgorithmName.FFPSO_GRAV, params, goals, 0.05, rng)
    ids = tuple(f"v{index}" for index in range(count))
    state = supervisor.initial_state(count)
    dense_state = dense.initial_state(count) if dense is not None else None
    unguarded_state = unguarded_supervisor.initial_state(count) if unguarded_supervisor is not None else None
    times: list[TickTimes] = []
    for step in range(ticks):
        started = time.perf_counter()
        search.observe(step, positions)
        desired = search.desired_velocity(positions, velocities)
        algorithm_s = time.perf_counter() - started
        snapshot = SwarmSnapshot(
            time_s=step * PERIOD_S,
            vehicle_ids=ids,
            positions_m=positions,
            velocities_mps=velocities,
            pose_age_s=np.zeros(count),
            link_ok=np.ones(count, dtype=bool),
            airborne=np.ones(count, dtype=bool),
        )
        started = time.perf_counter()
        decision = supervisor.filter(snapshot, desired, state)
        supervisor_s = time.perf_counter() - started
        unguarded_s = None
        if unguarded_supervisor is not None:
            started = time.perf_counter()
            unguarded_state = unguarded_supervisor.filter(snapshot, desired, unguarded_state).state
            unguarded_s = time.perf_counter() - started
        dense_s = None
        if dense is not None:
            started = time.perf_counter()
            dense_state = dense.filter(snapshot, desired, dense_state).state
            dense_s = time.perf_counter() - started
        state = decision.state
        velocities = decision.setpoints_mps + rng.normal(0.0, 0.02, (count, 3))
        positions = positions + velocities * PERIOD_S
        times.append(
            TickTimes(
                1e3 * algorithm_s,
                1e3 * supervisor_s,
                None if unguarded_s is None else 1e3 * unguarded_s,
                None if dense_s is None else 1e3 * dense_s,
            )
        )
    return times[1:]  # the first tick warms up


def growth_exponent(sizes: list[int], times_ms: list[float]) -> float:
    slope, _ = np.polyfit(np.log(sizes), np.log(times_ms), 1)
    return float(slope)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=parse_sizes, default=parse_sizes("10,100,1000,10000"))
    parser.add_argument("--ticks", type=int, default=21, help="ticks per size (the first one is a warm-up)")
    parser.add_argument("--dense-up-to", type=int, default=1000, help="also time the dense reference up to this N (0: never)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--no-unguarded", action="store_true", help="do not time the supervisor without its separation guard")
    args = parser.parse_args()
    dense_class = load_dense_supervisor() if args.dense_up_to > 0 else None
    rng = np.random.default_rng(args.seed)

    print("one tick = SwarmSearch.observe + desired_velocity (FFPSO-GRAV, simulation preset) + Supervisor.filter")
    print(
        f"density 1 vehicle / {VOLUME_PER_VEHICLE_M3:g} m^3, heights {LOW_HEIGHT_M}-{HIGH_HEIGHT_M} m, period {PERIOD_S} s; median of {args.ticks - 1} ticks"
    )
    print(f"{'N':>7} {'algorithm':>11} {'supervisor':>11} {'tick':>10} {'ratio':>7} {'no guard':>11} {'dense sup.':>11}")
    totals: list[float] = []
    supervisors: list[float] = []
    previous: float | None = None
    for count in args.sizes:
        dense = dense_class if dense_class is not None and count <= args.dense_up_to else None
        times = time_ticks(count, max(args.ticks, 2), rng, dense, not args.no_unguarded)
        algorithm_ms = float(np.median([tick.algorithm_ms for tick in times]))
        supervisor_ms = float(np.median([tick.supervisor_ms for tick in times]))
        total_ms = float(np.median([tick.total_ms for tick in times]))
        ratio = "" if previous is None else f"{total_ms / previous:6.1f}x"
        dense_text = f"{np.median([tick.dense_supervisor_ms for tick in times]):8.1f} ms" if dense is not None else ""
        unguarded_text = "" if args.no_unguarded else f"{np.median([tick.unguarded_supervisor_ms for tick in times]):8.2f} ms"
        print(
            f"{count:>7} {algorithm_ms:8.2f} ms {supervisor_ms:8.2f} ms {total_ms:7.2f} ms {ratio:>7} {unguarded_text:>11} {dense_text:>11}"
        )
        totals.append(total_ms)
        supervisors.append(supervisor_ms)
        previous = total_ms
    sizes = args.sizes
    if len(sizes) >= 2:
        print(
            f"growth exponent (log-log slope over all N): tick {growth_exponent(sizes, totals):.2f}, supervisor {growth_exponent(sizes, supervisors):.2f}"
        )
        print(f"growth exponent between the two largest N: tick {growth_exponent(sizes[-2:], totals[-2:]):.2f} (N^2 would be 2.00)")
        factor = sizes[-1] / sizes[-2]
        print(f"from N={sizes[-2]} to N={sizes[-1]}: time x{totals[-1] / totals[-2]:.1f} where N^2 work would be x{factor**2:.0f}")


if __name__ == "__main__":
    main()
