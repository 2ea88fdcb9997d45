"""Benchmark: the setpoint stream of three Crazyflie drivers in a real-time mission over CRTP/UDP.

Three SITL Crazyflies (``sim.sitl.crazyflie``) on 127.0.0.1, the lab mission
(``examples/lab-crazyflie.yaml``) pointed at them on their own poses, a
simulated clock that follows real time (cflib's link threads run in real
time). Goals sit a short flight from the start points, as in the mission
test, so one run takes about as long as that test.

Reported, per vehicle: the setpoints the SITL received and the longest gap
within its low-level setpoint stream (the SITL's own measure). Goal: no gap
over 250 ms. The tests only check that every tick's setpoint arrived; how
steady the stream is on a given machine is measured here.

    .venv/bin/python bench/bench_crazyflie.py [--runs 1] [--max-steps 300]
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from pathlib import Path

import numpy as np

from gcs.config.loader import load_mission
from gcs.config.models import MissionConfig
from gcs.mission import Mission, RunSummary
from sim.kernel.clock import SimClock
from sim.sitl.crazyflie import CrazyflieSitlFleet
from sim.sitl.crazyflie.stats import CrazyflieStats
from sim.vehicle_model import MultirotorParams
from sim.world import SimWorld

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "lab-crazyflie.yaml"
ARENA_MIN_M, ARENA_MAX_M = (0.0, 0.0, 0.0), (4.0, 4.0, 2.5)
STARTS_M = np.array([[1.0, 0.9, 0.0], [1.95, 0.9, 0.0], [2.9, 0.9, 0.0]])
GOALS_M = [(1.4, 1.25, 1.0), (2.5, 0.55, 1.0)]
GAP_GOAL_S = 0.250


def mission_for(fleet: CrazyflieSitlFleet, cache_dir: Path, max_steps: int) -> MissionConfig:
    """The lab mission pointed at the SITL, on the Crazyflies' own poses, goals close by."""
    config = load_mission(EXAMPLE)
    vehicles = [
        vehicle.model_copy(update={"address": fleet.uri(index), "options": {"toc_cache_dir": str(cache_dir)}, "mocap_body": None})
        for index, vehicle in enumerate(config.vehicles)
    ]
    return config.model_copy(update={
        "vehicles": vehicles,
        "pose_source": "telemetry",
        "goals": config.goals.model_copy(update={"positions_m": GOALS_M, "detection_radius_m": 0.35}),
        "loop": config.loop.model_copy(update={"max_steps": max_steps}),
    })  # fmt: skip


async def fly_once(seed: int, max_steps: int, cache_dir: Path) -> tuple[RunSummary, list[CrazyflieStats]]:
    clock = SimClock(realtime=True)
    world = SimWorld(
        clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), params=MultirotorParams(landing_speed_mps=0.5), pose_noise_m=0.005
    )
    fleet = CrazyflieSitlFleet(world, STARTS_M, ports=[0, 0, 0])
    fleet.start()
    try:
        mission = Mission(mission_for(fleet, cache_dir, max_steps), clock=clock, log_path=False)
        summary = await mission.run()
    finally:
        fleet.close()
        world.close()
    return summary, list(fleet.stats().vehicles)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1, help="missions to fly (default 1)")
    parser.add_argument("--max-steps", type=int, default=300, help="search steps per mission at most (default 300)")
    args = parser.parse_args()
    worst_gap_s = 0.0
    with tempfile.TemporaryDirectory() as cache_dir:
        for run in range(args.runs):
            started = time.perf_counter()
            summary, vehicles = asyncio.run(fly_once(3 + run, args.max_steps, Path(cache_dir)))
            print(f"run {run + 1}: {summary.outcome.value} after {summary.steps} steps, {time.perf_counter() - started:.1f} s wall")
            for vehicle in vehicles:
                worst_gap_s = max(worst_gap_s, vehicle.setpoint_max_gap_s)
                print(f"  {vehicle.vehicle_id}: {vehicle.setpoints} setpoints, longest gap {vehicle.setpoint_max_gap_s * 1000:.0f} ms")
    verdict = "within" if worst_gap_s <= GAP_GOAL_S else "OVER"
    print(f"longest setpoint gap {worst_gap_s * 1000:.0f} ms: {verdict} the {GAP_GOAL_S * 1000:.0f} ms goal")


if __name__ == "__main__":
    main()
