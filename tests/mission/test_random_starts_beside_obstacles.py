"""Simulated vehicles without a start, beside obstacles: placed outside every zone, validated, flown (fast clock, few steps)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import MissionFileError
from gcs.config.obstacles import obstacle_set
from gcs.mission import Mission, Outcome

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-obstacles.yaml"
STEPS = 10


def without_starts(tmp_path: Path, vehicles: int = 5, **changes: object) -> Path:
    raw = yaml.safe_load(EXAMPLE.read_text())
    raw["vehicles"] = [{"id": f"sim{number}", "driver": "sim"} for number in range(1, vehicles + 1)]
    raw["loop"]["max_steps"] = STEPS
    raw.update(changes)
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


async def test_the_obstacle_example_without_starts_validates_and_flies_from_outside_every_zone(tmp_path):
    config = load_checked_mission(without_starts(tmp_path))
    mission = Mission(config, fast=True, log_path=False)
    assert mission.world is not None
    starts = np.array(mission.world.positions_m, dtype=float)
    takeoff_top = starts.copy()
    takeoff_top[:, 2] = config.arena.min_m[2] + config.takeoff.height_m
    zones = obstacle_set(config.obstacles, max(vehicle.radius_m for vehicle in config.vehicles) + config.safety.obstacle_margin_m)
    assert not zones.inside(starts).any() and not zones.inside(takeoff_top).any()
    summary = await mission.run()
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == STEPS, summary.notes


def test_a_floor_the_obstacles_fill_is_refused_naming_them(tmp_path):
    hangar = {"name": "hangar", "box": {"min_m": [0.0, 0.0, 0.0], "max_m": [10.0, 8.8, 2.0]}}
    path = without_starts(tmp_path, vehicles=20, obstacles=[hangar], goals={"positions_m": [[5.0, 9.5, 3.0]]})
    with pytest.raises(MissionFileError) as refused:
        load_checked_mission(path)
    (problem,) = [line for line in refused.value.problems if line.startswith("vehicles:")]
    assert "20 simulated vehicles without initial_position_m must be placed at random" in problem
    assert "outside the obstacles (obstacles[0] (hangar))" in problem
