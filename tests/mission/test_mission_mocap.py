"""Missions flown on motion-capture poses that crossed Zenoh from another process."""

import asyncio

import pytest

from drivers.state import FlightState
from gcs.config import MissionConfig
from gcs.mission import Mission, MissionSetupError


def mocap_mission(**simulate) -> MissionConfig:
    """A small two-goal search (real time) on simulated mocap with imperfections."""
    return MissionConfig.model_validate(
        {
            "name": "mocap-test",
            "seed": 4,
            "arena": {"min_m": [0, 0, 0], "max_m": [6, 6, 3]},
            "vehicles": [{"id": f"sim{k}", "driver": "sim", "mocap_body": f"cf{k}"} for k in range(1, 4)],
            "goals": {"positions_m": [[2.0, 3.0, 1.5], [4.0, 3.0, 1.5]], "detection_radius_m": 0.3},
            "algorithm": {"name": "ffpso-grav", "preset": "simulation"},
            "loop": {"rate_hz": 10, "max_steps": 400},
            "takeoff": {"height_m": 1.0, "duration_s": 1.5},
            "pose_source": "mocap",
            "mocap": {
                "zenoh": {"listen": ["tcp/127.0.0.1:0"]},
                "forward_to_vehicles": True,
                "simulate": {"enabled": True, "noise_m": 0.003, "latency_ms": 8, "dropout": 0.02, **simulate},
            },
            "log": {"enabled": False},
        }
    )


@pytest.mark.timeout(120)
async def test_search_on_poses_from_another_process_finds_both_goals():
    mission = Mission(mocap_mission(), log_path=False)
    summary = await mission.run()
    assert summary.outcome == "success", summary.format()
    assert summary.goals_found == 2
    assert summary.crashes == 0
    stats = summary.mocap
    assert stats["accepted"] > 500  # 3 bodies at 100 Hz for several seconds, less 2 % dropouts
    assert sum(stats["rejected"].values()) == 0
    assert mission.mocap.process is None  # stopped at the end
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


@pytest.mark.timeout(120)
async def test_stale_poses_hold_then_land():
    config = mocap_mission()
    config = config.model_copy(update={"safety": config.safety.model_copy(update={"pose_timeout_s": 0.3, "pose_loss_land_s": 1.0})})
    mission = Mission(config, log_path=False)
    kinds = []

    def on_event(event):
        kinds.append(event.kind)
        if event.kind == "phase" and event.phase == "search":
            asyncio.get_running_loop().call_later(1.0, mission.mocap.process.terminate)

    mission.bus.subscribe_events(on_event)
    summary = await mission.run()
    assert "pose_stale" in kinds
    assert summary.interventions_by_rule.get("pose_stale", 0) + summary.events_by_kind.get("pose_stale", 0) > 0
    assert summary.outcome == "timeout" or summary.goals_found < 2
    assert all(not driver.state.flight_state.airborne for driver in mission.drivers)


def test_mocap_poses_are_not_flown_fast():
    with pytest.raises(MissionSetupError, match="real time"):
        Mission(mocap_mission(), fast=True)


def _free_port() -> int:
    import socket

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.mark.timeout(120)
async def test_mocap_sim_command_feeds_a_mission_started_apart(tmp_path):
    import subprocess
    import sys

    import yaml

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    config = mocap_mission(spawn=False)
    config = config.model_copy(update={"mocap": config.mocap.model_copy(update={"zenoh": config.mocap.zenoh.model_copy(update={"listen": [endpoint]})})})
    mission_file = tmp_path / "mission.yaml"
    mission_file.write_text(yaml.safe_dump(config.model_dump(mode="json")))
    mission = Mission(config, log_path=False)
    command = [sys.executable, "-m", "gcs.cli", "mocap", "sim", str(mission_file), "--seconds", "90"]

    async def start_the_mocap_process_when_searching():
        while mission.phase.value == "idle":
            await asyncio.sleep(0.01)
        return subprocess.Popen(command, stdin=subprocess.DEVNULL)

    starter = asyncio.ensure_future(start_the_mocap_process_when_searching())
    try:
        summary = await mission.run()
    finally:
        process = await starter
        process.terminate()
        process.wait(timeout=10)
    assert summary.goals_found == 2, summary.format()
    assert summary.mocap["accepted"] > 500
