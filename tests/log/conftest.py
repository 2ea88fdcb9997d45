"""Shared builders for the flight-log tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gcs.config.loader import parse_mission
from gcs.config.models import MissionConfig
from gcs.log.records import TickRecord
from tests.log.flown import fly

MISSION_YAML = """\
name: log test
seed: 7
arena: {max_m: [10, 10, 5]}
vehicles:
  - {id: sim1, driver: sim}
  - {id: sim2, driver: sim}
  - {id: sim3, driver: sim}
goals: {positions_m: [[3, 5, 2.5], [7, 5, 2.5]]}
"""


@pytest.fixture(scope="session")
def flown_log_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real flight log, flown once per test session (a short fast-clock mission, see :mod:`tests.log.flown`)."""
    path = tmp_path_factory.mktemp("flown") / "log-tools.mcap"
    fly(path)
    return path


@pytest.fixture
def mission() -> MissionConfig:
    return parse_mission(MISSION_YAML)


def make_tick(step: int, rng: np.random.Generator, count: int = 3, nan_every: int = 4) -> TickRecord:
    """A tick with random numbers; every ``nan_every``-th tick holds NaN and infinity."""
    positions = rng.uniform(0.0, 10.0, (count, 3))
    fitness = -rng.uniform(0.0, 5.0, count)
    if step % nan_every == 0:
        positions[0, 1] = np.nan
        fitness[-1] = -np.inf
    return TickRecord(
        time_s=0.1 * step,
        step=step,
        phase="search",
        goal_index=step // 10,
        vehicle_ids=tuple(f"sim{index + 1}" for index in range(count)),
        positions_m=positions,
        velocities_mps=rng.normal(size=(count, 3)),
        setpoints_desired_mps=rng.normal(size=(count, 3)),
        setpoints_filtered_mps=rng.normal(size=(count, 3)),
        commands=rng.integers(0, 4, count),
        fitness=fitness,
        personal_best_positions_m=rng.uniform(0.0, 10.0, (count, 3)),
        personal_best_fitness=-rng.uniform(0.0, 5.0, count),
        global_best_position_m=np.array([np.nan, np.nan, np.nan]) if step == 0 else rng.uniform(0.0, 10.0, 3),
        global_best_fitness=np.nan if step == 0 else -1.5,
        tick_duration_s=0.001,
    )


def assert_same_tick(read: TickRecord, written: TickRecord) -> None:
    """Equal field by field; NaN equals NaN; infinity reads back as NaN (JSON null)."""
    assert (read.time_s, read.step, read.phase, read.goal_index, read.vehicle_ids) == (
        written.time_s,
        written.step,
        written.phase,
        written.goal_index,
        written.vehicle_ids,
    )
    for name in (
        "positions_m",
        "velocities_mps",
        "setpoints_desired_mps",
        "setpoints_filtered_mps",
        "fitness",
        "personal_best_positions_m",
        "personal_best_fitness",
        "global_best_position_m",
    ):
        expected = np.where(np.isfinite(getattr(written, name)), getattr(written, name), np.nan)
        np.testing.assert_array_equal(getattr(read, name), expected, err_msg=name)
    np.testing.assert_array_equal(read.commands, written.commands)
    assert read.global_best_fitness == written.global_best_fitness or (
        np.isnan(read.global_best_fitness) and not np.isfinite(written.global_best_fitness)
    )
    assert read.tick_duration_s == written.tick_duration_s
