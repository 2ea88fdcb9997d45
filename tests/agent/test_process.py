"""A real agent process over real Zenoh on 127.0.0.1: it answers ticks, and lands its vehicle when the GCS goes quiet."""

from __future__ import annotations

import asyncio
import json
import socket
from pathlib import Path

import numpy as np
import pytest

from gcs.agent.fleet import AgentFleet
from gcs.agent.process import EXIT_GCS_LOST
from gcs.config.loader import load_mission
from gcs.config.models import MissionConfig
from gcs.mission import Mission, Outcome
from mocap.transport import import_zenoh
from sim.ports import free_port_range

pytestmark = pytest.mark.wall_clock

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-decentralised.yaml"


def _one_vehicle(gcs_timeout_s: float) -> MissionConfig:
    config = load_mission(EXAMPLE)
    settings = config.algorithm.decentralised.model_copy(update={"gcs_timeout_s": gcs_timeout_s, "reply_timeout_s": 5.0})
    return config.model_copy(
        update={"vehicles": config.vehicles[:1], "algorithm": config.algorithm.model_copy(update={"decentralised": settings})}
    )


def test_an_agent_answers_its_ticks_then_requests_a_landing_when_the_gcs_goes_quiet() -> None:
    async def scenario() -> tuple[list[bool], bool, int | None]:
        fleet = await AgentFleet.start(_one_vehicle(gcs_timeout_s=0.5))
        try:
            answered = []
            for step in range(3):
                position = np.array([[1.0, 1.0, 1.0 + 0.1 * step]])
                replies = await fleet.exchange(step, 0.1 * step, 0, position, np.zeros((1, 3)), np.array([-2.0]))
                answered.append(bool(replies.replied[0]) and not replies.land_requested[0])
            process = fleet.processes[0]
            code = await asyncio.to_thread(process.wait, 10.0)  # no more ticks: the agent's GCS timeout runs out
            await asyncio.sleep(0.2)  # its land request is on its way to the loop
            return answered, bool(fleet.land_requests[0]), code
        finally:
            await fleet.close()

    answered, land_requested, code = asyncio.run(scenario())
    assert answered == [True, True, True]
    assert code == EXIT_GCS_LOST and land_requested


def test_agents_that_do_not_connect_in_time_fail_the_mission_and_are_ended() -> None:
    config = _one_vehicle(gcs_timeout_s=5.0)
    settings = config.algorithm.decentralised.model_copy(update={"start_timeout_s": 0.01})
    config = config.model_copy(update={"algorithm": config.algorithm.model_copy(update={"decentralised": settings})})
    started: list[AgentFleet] = []
    original = AgentFleet.wait_ready

    async def recording_wait(fleet: AgentFleet, timeout_s: float) -> None:
        started.append(fleet)
        await original(fleet, timeout_s)

    mission = Mission(config, fast=True, log_path=False)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(AgentFleet, "wait_ready", recording_wait)
        summary = asyncio.run(mission.run())
    assert summary.outcome is Outcome.FAILED
    assert any("agents: agents not connected within 0.01 s: sim1" in note for note in summary.notes), summary.notes
    assert [process.poll() is not None for process in started[0].processes] == [True]


def _router_on_loopback() -> tuple[object, str]:
    """A Zenoh router session listening on a free 127.0.0.1 port (what `zenohd` is on the ground network)."""
    zenoh = import_zenoh()
    endpoint = f"tcp/127.0.0.1:{free_port_range(1, socket.SOCK_STREAM)}"
    config = zenoh.Config()
    config.insert_json5("mode", '"router"')
    config.insert_json5("listen/endpoints", json.dumps([endpoint]))
    config.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(config), endpoint


def test_agents_and_the_gcs_meet_through_a_router() -> None:
    router, endpoint = _router_on_loopback()
    config = load_mission(EXAMPLE)
    settings = config.algorithm.decentralised.model_copy(update={"router": endpoint, "reply_timeout_s": 5.0})
    config = config.model_copy(
        update={"vehicles": config.vehicles[:2], "algorithm": config.algorithm.model_copy(update={"decentralised": settings})}
    )

    async def scenario() -> tuple[list[bool], dict[int, int]]:
        fleet = await AgentFleet.start(config)
        try:
            positions = np.array([[1.0, 1.0, 1.0], [2.0, 1.0, 1.0]])
            answered = []
            for step in range(3):
                replies = await fleet.exchange(step, 0.1 * step, 0, positions, np.zeros((2, 3)), np.array([-2.0, -1.0]))
                answered.append(bool(replies.replied.all()))
            return answered, dict(fleet.stats.received)
        finally:
            await fleet.close()

    try:
        answered, received = asyncio.run(scenario())
    finally:
        router.close()  # type: ignore[attr-defined]
    assert answered == [True, True, True]
    assert set(received) == {0, 1} and min(received.values()) >= 2  # each heard the other's states of steps 0 and 1 by step 2
