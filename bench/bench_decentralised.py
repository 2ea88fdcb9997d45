"""Decentralised FFPSO: what the agent processes cost the live loop, and how fast the batched study runs.

    .venv/bin/python bench/bench_decentralised.py [--mission examples/sim-decentralised.yaml] [--runs 100]

Flies the mission with ``--fast`` twice, centralised and decentralised (one
agent process per vehicle over Zenoh on 127.0.0.1), and prints the wall time,
the GCS's tick-time distribution (in decentralised mode a tick waits for
every agent's setpoint) and the CPU of the GCS and of the agent processes.
Then times ``flysafe experiment decentralised`` 's study (nine network
conditions, each centralised and decentralised) in the batched engine.
"""

from __future__ import annotations

import argparse
import asyncio
import resource
import time

from gcs.config.loader import load_mission
from gcs.config.models import AlgorithmMode, MissionConfig
from gcs.experiments.decentralised import StudySettings, conditions_of, run_study
from gcs.experiments.protocol import StudyProtocol
from gcs.mission import Mission


def with_mode(config: MissionConfig, mode: AlgorithmMode) -> MissionConfig:
    return config.model_copy(update={"algorithm": config.algorithm.model_copy(update={"mode": mode})})


def fly(config: MissionConfig) -> None:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    summary = asyncio.run(Mission(config, fast=True, log_path=False).run())
    wall_s = time.perf_counter() - started
    own_after = resource.getrusage(resource.RUSAGE_SELF)
    children_after = resource.getrusage(resource.RUSAGE_CHILDREN)
    gcs_cpu_s = own_after.ru_utime + own_after.ru_stime - own.ru_utime - own.ru_stime
    agents_cpu_s = children_after.ru_utime + children_after.ru_stime - children.ru_utime - children.ru_stime
    tick = summary.tick
    print(
        f"{config.algorithm.mode.value:>13}: {summary.outcome.value}, {summary.steps} steps, crashes {summary.crashes}, "
        f"wall {wall_s:.1f} s; tick mean {tick.mean_ms:.1f} ms, p99 {tick.p99_ms:.1f} ms; "
        f"CPU: GCS {gcs_cpu_s:.1f} s, agents {agents_cpu_s:.1f} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="examples/sim-decentralised.yaml")
    parser.add_argument("--runs", type=int, default=100, help="runs per row of the batched study (default 100)")
    args = parser.parse_args()
    config = load_mission(args.mission)
    print(f"{args.mission}: {len(config.vehicles)} vehicles, --fast")
    for mode in (AlgorithmMode.CENTRALISED, AlgorithmMode.DECENTRALISED):
        fly(with_mode(config, mode))
    started, cpu = time.perf_counter(), time.process_time()
    rows = run_study(StudyProtocol(), StudySettings(runs=args.runs), conditions_of([0.0, 0.05, 0.2], [0.0, 50.0, 200.0]))
    print(
        f"batched study: {len(rows)} rows x {args.runs} runs of 5 vehicles in {time.perf_counter() - started:.2f} s wall, "
        f"{time.process_time() - cpu:.2f} s CPU"
    )


if __name__ == "__main__":
    main()
