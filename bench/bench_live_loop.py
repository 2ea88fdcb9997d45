"""The live mission loop with many simulated vehicles, in real time.

    .venv/bin/python bench/bench_live_loop.py [--vehicles 1000] [--steps 100] [--fast]

Flies an FFPSO-GRAV search with N simulated vehicles in a 40 x 40 x 6 m arena
at 10 Hz for a number of steps, paced by the wall clock (like a real flight),
and prints the tick-time distribution and how many ticks started late.
"""

from __future__ import annotations

import argparse
import asyncio
import time

from gcs.config import MissionConfig
from gcs.mission import Mission


def build(vehicles: int, steps: int) -> MissionConfig:
    side_m = max(10.0, 1.25 * vehicles**0.5)
    return MissionConfig.model_validate(
        {
            "name": f"live-loop-{vehicles}",
            "seed": 1,
            "arena": {"min_m": [0, 0, 0], "max_m": [side_m, side_m, 6]},
            "vehicles": [{"id": f"v{index}", "driver": "sim"} for index in range(vehicles)],
            "goals": {"positions_m": [[side_m / 4, side_m / 2, 3], [3 * side_m / 4, side_m / 2, 3]]},
            "loop": {"rate_hz": 10, "max_steps": steps},
            "log": {"enabled": False},
        }
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--fast", action="store_true", help="as fast as possible instead of real time")
    args = parser.parse_args()
    started = time.perf_counter()
    summary = asyncio.run(Mission(build(args.vehicles, args.steps), fast=args.fast, log_path=False).run())
    tick = summary.tick
    print(f"{args.vehicles} simulated vehicles, {tick.ticks} ticks at 10 Hz ({'fast' if args.fast else 'real time'}), {time.perf_counter() - started:.1f} s wall")
    print(f"  tick time: mean {tick.mean_ms:.1f} ms, p50 {tick.p50_ms:.1f}, p95 {tick.p95_ms:.1f}, p99 {tick.p99_ms:.1f}, max {tick.max_ms:.1f} ms (budget 100 ms)")
    print(f"  overruns: {tick.overruns}; late ticks: {tick.late_ticks}, at most {tick.max_lag_ms:.1f} ms behind the wall clock")


if __name__ == "__main__":
    main()
