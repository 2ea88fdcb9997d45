"""Missions that publish for remote consoles, held at the start of the search until the test lets them go.

A fast mission ends within seconds, sooner than a console process starts.
So the mission pauses its own search as the search begins (an operator
command; a paused search spends no step) and :func:`resume` lets it fly on.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
from pathlib import Path

from drivers.events import Event
from gcs.config.loader import load_mission
from gcs.config.models import ConsoleConfig, ConsoleOperatorsConfig
from gcs.console.commands import OperatorCommand
from gcs.events import PhaseChanged
from gcs.mission import Mission
from gcs.outcome import Phase
from mocap.transport import ZenohFields
from tests.mocap.conftest import wait_until

REPO_ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = REPO_ROOT / "examples" / "sim-search.yaml"
MAX_STEPS = 15


def held_mission(zenoh: ZenohFields, operators: ConsoleOperatorsConfig | None = None, log_path: Path | bool = False) -> Mission:
    """The example mission, fast, publishing for consoles on ``zenoh``; goals it cannot find, MAX_STEPS steps."""
    config = load_mission(EXAMPLE)
    console = ConsoleConfig(publish=True, zenoh=zenoh, operators=operators or ConsoleOperatorsConfig())
    config = config.model_copy(
        update={
            "console": console,
            "loop": config.loop.model_copy(update={"max_steps": MAX_STEPS}),
            "goals": config.goals.model_copy(update={"detection_radius_m": 1e-6}),
        }
    )
    mission = Mission(config, fast=True, log_path=log_path)

    def pause_at_search(event: Event) -> None:
        if isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH:
            mission.operator(OperatorCommand.pause_search(), "test")

    mission.bus.subscribe_events(pause_at_search)
    return mission


async def started(mission: Mission) -> tuple[asyncio.Task, list[str]]:
    """Fly ``mission`` as a task; returns it and the console endpoints once the search is held."""
    task = asyncio.get_running_loop().create_task(mission.run())
    assert await wait_until(lambda: task.done() or mission.phase is Phase.SEARCH, timeout_s=30.0)
    assert not task.done(), task.result()
    assert mission.console is not None
    return task, mission.console.endpoints


def resume(mission: Mission) -> bool:
    """Let a held search fly on; False when it cannot (the swarm is landing already)."""
    return mission.operator(OperatorCommand.resume_search(), "test").accepted


def events_of(mission: Mission, kind: str) -> list[Event]:
    return [event for event in mission.bus.events if event.kind == kind]


def flysafe(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    """``python -m gcs.cli ARGS`` as a child process (text pipes)."""
    return subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", *args],
        cwd=REPO_ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, **(env or {})},
    )
