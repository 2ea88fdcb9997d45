"""Fly the paper's two-goal search from Python instead of a YAML file.

    .venv/bin/python examples/scripted_search.py

Builds the mission with the typed config objects, watches goal events on the
telemetry bus while it flies, and prints the summary.
"""

from __future__ import annotations

import asyncio

from gcs.config import ArenaConfig, GoalsConfig, MissionConfig, VehicleConfig
from gcs.events import GoalFound
from gcs.mission import Mission


def build_config(vehicle_count: int = 5, seed: int = 3) -> MissionConfig:
    return MissionConfig(
        name="scripted-search",
        seed=seed,
        arena=ArenaConfig(min_m=(0, 0, 0), max_m=(10, 10, 5)),
        vehicles=[VehicleConfig(id=f"sim{index + 1}", driver="sim") for index in range(vehicle_count)],
        goals=GoalsConfig(positions_m=[(3, 5, 2.5), (7, 5, 2.5)], detection_radius_m=0.25),
        algorithm={"name": "ffpso-grav", "preset": "simulation"},
        log={"enabled": False},
    )


async def main() -> None:
    mission = Mission(build_config(), fast=True)
    mission.bus.subscribe_events(lambda event: print(f"t={event.time_s:6.1f} s  {event.reason}") if isinstance(event, GoalFound) else None)
    summary = await mission.run()
    print(summary.format())


if __name__ == "__main__":
    asyncio.run(main())
