"""Decentralised missions: one real agent process per vehicle, real Zenoh peers on 127.0.0.1, the simulated clock.

Each mission starts three agent processes (about 0.4 s of CPU each) and
waits on them every tick, so the file is marked ``wall_clock``.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from gcs.config.loader import load_mission
from gcs.config.models import AlgorithmMode, MissionConfig
from gcs.events import AgentLost
from gcs.log.records import TickRecord
from gcs.mission import Mission, Outcome
from gcs.mission.progress import MissionProgress
from gcs.safety import Command

pytestmark = pytest.mark.wall_clock

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-decentralised.yaml"


def _small_mission(**network: object) -> MissionConfig:
    """The example with three vehicles in a small arena and near goals: few steps, few processes."""
    config = load_mission(EXAMPLE)
    settings = config.algorithm.decentralised.model_copy(update={"reply_timeout_s": 1.0, "lost_after_ticks": 2, **network})
    algorithm = config.algorithm.model_copy(update={"decentralised": settings})
    arena = config.arena.model_copy(update={"max_m": (4.0, 4.0, 2.5)})
    goals = config.goals.model_copy(update={"positions_m": [(1.5, 2.0, 1.2), (2.8, 2.0, 1.2)]})
    return config.model_copy(
        update={
            "vehicles": config.vehicles[:3],
            "algorithm": algorithm,
            "arena": arena,
            "goals": goals,
            "loop": config.loop.model_copy(update={"max_steps": 600}),
        }
    )


def test_the_example_is_decentralised() -> None:
    config = load_mission(EXAMPLE)
    assert config.algorithm.mode is AlgorithmMode.DECENTRALISED
    assert 3 <= len(config.vehicles) <= 5 and len(config.goals.positions_m) == 2


def test_a_decentralised_mission_finds_both_goals_without_a_crash() -> None:
    mission = Mission(_small_mission(), fast=True, log_path=False)
    summary = asyncio.run(mission.run())
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert len(summary.steps_to_goal) == 2 and summary.crashes == 0
    assert any(note.startswith("agents:") and "0 dropped by the injected network" in note for note in summary.notes), summary.notes
    assert mission.agents is None  # stopped with the search


def test_a_decentralised_mission_survives_20_percent_loss() -> None:
    mission = Mission(_small_mission(loss=0.2), fast=True, log_path=False)
    summary = asyncio.run(mission.run())
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert summary.crashes == 0
    stats = mission.agent_stats
    assert stats is not None
    received, dropped = sum(stats.received.values()), sum(stats.injected_drops.values())
    assert 0.1 < dropped / received < 0.3, (received, dropped)


def test_a_killed_agent_lands_its_vehicle_and_the_others_go_on() -> None:
    mission = Mission(_small_mission(), fast=True, log_path=False)
    lost: list[AgentLost] = []
    records: list[TickRecord] = []
    mission.bus.subscribe_events(lambda event: lost.append(event) if isinstance(event, AgentLost) else None)
    mission.subscribe_ticks(records.append)

    def kill_at_step_5(progress: MissionProgress) -> None:
        if progress.step == 5 and mission.agents is not None:
            process = mission.agents.processes[0]
            process.kill()  # the agent this mission started for sim1
            process.wait()

    mission.subscribe_progress(kill_at_step_5)
    summary = asyncio.run(mission.run())
    assert [event.vehicle_id for event in lost] == ["sim1"]
    assert lost[0].exit_code is not None
    search = [record for record in records if record.phase == "search"]
    after = [record for record in search if record.step > 6]
    assert after and all(record.commands[0] >= Command.LAND for record in after)
    assert all(np.all(record.commands[1:] == Command.FLY) for record in after[:5])
    assert after[-1].positions_m[0, 2] < after[0].positions_m[0, 2], "sim1 descends"
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert summary.crashes == 0
