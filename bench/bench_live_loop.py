"""The live mission loop with many simulated vehicles, in real time.

    .venv/bin/python bench/bench_live_loop.py [--vehicles 1000] [--steps 100] [--fast] [--tui]

Flies an FFPSO-GRAV search with N simulated vehicles in a 40 x 40 x 6 m arena
at 10 Hz for a number of steps, paced by the wall clock (like a real flight),
and prints the tick-time distribution and how many ticks started late.
``--tui`` flies it with the operator UI attached (headless, 120 x 40, redrawing
as on a terminal), which shares the loop with the mission: its figures say
what the UI costs the control loop.
"""

from __future__ import annotations

import argparse
import asyncio
import time

from gcs.config import MissionConfig
from gcs.mission import Mission, RunSummary


def build(vehicles: int, steps: int, name: str = "live-loop") -> MissionConfig:
    """A two-goal search of ``vehicles`` simulated vehicles in an arena that grows with the swarm (other benches use it too)."""
    side_m = max(10.0, 1.25 * vehicles**0.5)
    return MissionConfig.model_validate(
        {
            "name": f"{name}-{vehicles}",
            "seed": 1,
            "arena": {"min_m": [0, 0, 0], "max_m": [side_m, side_m, 6]},
            "vehicles": [{"id": f"v{index}", "driver": "sim"} for index in range(vehicles)],
            "goals": {"positions_m": [[side_m / 4, side_m / 2, 3], [3 * side_m / 4, side_m / 2, 3]]},
            "loop": {"rate_hz": 10, "max_steps": steps},
            "log": {"enabled": False},
        }
    )


async def fly_with_headless_ui(mission: Mission) -> RunSummary:
    from gcs.tui.app import OperatorApp

    app = OperatorApp.for_mission(mission)
    app.mission_task.add_done_callback(lambda _task: app.exit())
    await app.run_async(headless=True, size=(120, 40))
    return await app.finish()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicles", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--fast", action="store_true", help="as fast as possible instead of real time")
    parser.add_argument("--tui", action="store_true", help="with the operator UI attached (headless)")
    args = parser.parse_args()
    started = time.perf_counter()
    mission = Mission(build(args.vehicles, args.steps), fast=args.fast, log_path=False)
    summary = asyncio.run(fly_with_headless_ui(mission) if args.tui else mission.run())
    tick = summary.tick
    mode = ("fast" if args.fast else "real time") + (", operator UI attached" if args.tui else "")
    print(f"{args.vehicles} simulated vehicles, {tick.ticks} ticks at 10 Hz ({mode}), {time.perf_counter() - started:.1f} s wall")
    print(
        f"  tick time: mean {tick.mean_ms:.1f} ms, p50 {tick.p50_ms:.1f}, p95 {tick.p95_ms:.1f}, p99 {tick.p99_ms:.1f}, max {tick.max_ms:.1f} ms (budget 100 ms)"
    )
    print(f"  overruns: {tick.overruns}; late ticks: {tick.late_ticks}, at most {tick.max_lag_ms:.1f} ms behind the wall clock")


if __name__ == "__main__":
    main()
