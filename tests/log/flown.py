"""One short mission flown on the simulated clock, fast, to give the log tests a real flight log."""

from __future__ import annotations

import asyncio
from pathlib import Path

from gcs.config.loader import parse_mission
from gcs.mission import Mission
from gcs.mission.summary import RunSummary

FLOWN_YAML = """\
name: log-tools
seed: 3
arena: {max_m: [6, 6, 3]}
vehicles:
  - {id: sim1, driver: sim}
  - {id: sim2, driver: sim}
  - {id: sim3, driver: sim}
goals: {positions_m: [[2, 3, 1.5], [4, 3, 1.5]]}
loop: {rate_hz: 10, max_steps: 60}
takeoff: {height_m: 1.0, duration_s: 1.0}
"""


def fly(log_path: Path) -> RunSummary:
    """Fly :data:`FLOWN_YAML` with ``--fast`` and write its flight log at ``log_path``."""
    mission = Mission(parse_mission(FLOWN_YAML), fast=True, log_path=log_path)
    return asyncio.run(mission.run())
