"""A small fast-clock mission for the Foxglove tests."""

from __future__ import annotations

import pytest

from gcs.config.loader import parse_mission
from gcs.config.models import MissionConfig

MISSION_YAML = """\
name: foxglove test
seed: 3
arena: {max_m: [8, 8, 4]}
vehicles:
  - {id: alpha, driver: sim}
  - {id: bravo, driver: sim}
  - {id: charlie, driver: sim}
goals: {positions_m: [[6, 6, 2]]}
loop: {rate_hz: 10, max_steps: 40}
takeoff: {height_m: 1.0, duration_s: 1.0}
"""

ARENA_LOW_M = (0.0, 0.0, 0.0)
ARENA_HIGH_M = (8.0, 8.0, 4.0)
VEHICLE_IDS = ("alpha", "bravo", "charlie")


@pytest.fixture
def mission_config() -> MissionConfig:
    return parse_mission(MISSION_YAML)
