"""Missions flown on motion-capture poses that crossed Zenoh from another process."""

import asyncio
import socket
import subprocess
import sys

import pytest
import yaml

from drivers.state import FlightState
from gcs.cli import main
from gcs.config import MissionConfig
from gcs.mission import Mission, MissionSetupError, Outcome
from gcs.mission.mocap_poses import zenoh_settings
from gcs.outcome import Phase
from mocap.errors import SettingsError
from mocap.meeting import simulated_mocap_meeting_point
from mocap.transport import DEFAULT_ENDPOINT, ENDPOINT_ENV, ZenohFields

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def _free_port() -> int:
    # A number, not a bound socket: the endpoint is bound later by another process (the simulated mocap
    # the mission spawns, or `flysafe mocap sim`), and Zenoh cannot be handed a socket this process holds.
    # The other layout, with the GCS listening on tcp/127.0.0.1:0, needs no number (test_stale_poses_hold_then_land).
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def free_endpoint() -> str:
    return f"tcp/127.0.0.1:{_free_port()}"


def mocap_mission(zenoh: dict | None = None, **simulate) -> MissionConfig:
    """A small two-goal search (real time) on simulated mocap with imperfections.

    By default the GCS connects to a free loopback port, where the simulated
    mocap process listens: the layout of the default mocap endpoint, on a
    port no other test uses.
    """
    return MissionConfig.model_validate(
        {
            "name": "mocap-test",
            "seed": 4,
            "arena": {"min_m": [0, 0, 0], "max_m": [6, 6, 3]},
            "vehicles": [{"id": f"sim{k}", "driver": "sim", "mocap_body": f"cf{k}"} for k in range(1, 4)],
            "goals": {"positions_m": [[2.0, 3.0, 1.5], [4.0, 3.0, 1.5]], "detection_radius_m": 0.5},
            "algorithm": {"name": "ffpso-grav", "preset": "simulation"},
            "loop": {"rate_hz": 10, "max_steps": 400},
            "takeoff": {"height_m": 1.0, "duration_s": 1.5},
            "pose_source": "mocap",
            "mocap": {
                "zenoh": zenoh if zenoh is not None else {"connect": [free_endpoint()]},
                "forward_to_vehicles": True,
                "simulate": {"enabled": True, "noise_m": 0.003, "latency_ms": 8, "dropout": 0.02, **simulate},
            },
            "log": {"enabled": False},
        }
    )


def _easy_goals(config: MissionConfig) -> MissionConfig:
    """Goals found within seconds: these tests are about the poses' way between processes, in real time.

    The search on noisy poses from another process varies from run to run, so it gets room to finish
    (a found pair of goals ends it early).
    """
    goals = config.goals.model_copy(update={"detection_radius_m": 1.0})
    return config.model_copy(update={"goals": goals, "loop": config.loop.model_copy(update={"max_steps": 700})})


@pytest.mark.timeout(180)
async def test_search_on_poses_from_another_process_finds_both_goals():
    config = _easy_goals(mocap_mission())
    mission = Mission(config, log_path=False)
    summary = await mission.run()
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert summary.goals_found == 2
    assert summary.crashes == 0
    stats = summary.mocap
    assert stats["accepted"] > 500  # 3 bodies at 100 Hz for several seconds, less 2 % dropouts
    assert sum(stats["rejected"].values()) == 0
    assert mission.mocap.process is None  # stopped at the end
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


@pytest.mark.timeout(120)
async def test_stale_poses_hold_then_land():
    config = mocap_mission(zenoh={"listen": ["tcp/127.0.0.1:0"]})  # the other layout: the GCS listens, the process connects
    config = config.model_copy(update={"safety": config.safety.model_copy(update={"pose_timeout_s": 0.3, "pose_loss_land_s": 1.0})})
    mission = Mission(config, log_path=False)
    kinds = []

    def on_event(event):
        kinds.append(event.kind)
        if event.kind == "phase" and event.phase is Phase.SEARCH:
            asyncio.get_running_loop().call_later(1.0, mission.mocap.process.terminate)

    mission.bus.subscribe_events(on_event)
    summary = await mission.run()
    assert "pose_stale" in kinds
    assert summary.events_by_kind["pose_stale"] > 0
    assert summary.outcome is Outcome.FAILED, summary.format()
    assert any(note.startswith("no vehicle left searching") for note in summary.notes), summary.notes
    assert all(not driver.state.flight_state.airborne for driver in mission.drivers)


def test_mocap_poses_are_not_flown_fast():
    with pytest.raises(MissionSetupError, match="real time"):
        Mission(mocap_mission(), fast=True)


@pytest.mark.timeout(120)
async def test_mocap_sim_command_feeds_a_mission_started_apart(tmp_path):

    config = _easy_goals(mocap_mission(spawn=False))  # the GCS connects to a free port; `mocap sim` listens there, started later
    mission_file = tmp_path / "mission.yaml"
    mission_file.write_text(yaml.safe_dump(config.model_dump(mode="json")))
    mission = Mission(config, log_path=False)
    command = [sys.executable, "-m", "gcs.cli", "mocap", "sim", str(mission_file), "--duration-s", "90"]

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


def test_the_gcs_connects_to_the_mocap_endpoint_by_default(monkeypatch):
    monkeypatch.delenv(ENDPOINT_ENV, raising=False)
    settings = zenoh_settings(ZenohFields())
    assert settings.connect == (DEFAULT_ENDPOINT,) == ("tcp/127.0.0.1:7447",) and settings.listen == ()
    assert zenoh_settings(ZenohFields(listen=("tcp/127.0.0.1:0",))).connect == ()  # any endpoint replaces the default
    assert zenoh_settings(ZenohFields(connect=("tcp/10.0.0.5:7447",))).connect == ("tcp/10.0.0.5:7447",)
    monkeypatch.setenv(ENDPOINT_ENV, "tcp/127.0.0.1:17447")
    assert zenoh_settings(ZenohFields()).connect == ("tcp/127.0.0.1:17447",)
    monkeypatch.setenv(ENDPOINT_ENV, "127.0.0.1:7447")
    with pytest.raises(ValueError, match=ENDPOINT_ENV):
        zenoh_settings(ZenohFields())


def test_the_simulated_mocap_system_takes_the_bridges_place():
    default = simulated_mocap_meeting_point(zenoh_settings(ZenohFields(connect=(DEFAULT_ENDPOINT,))))
    assert default.listen == (DEFAULT_ENDPOINT,) and default.connect == ()
    assert default.arguments() == ["--listen", DEFAULT_ENDPOINT]
    listening = zenoh_settings(ZenohFields(listen=("tcp/127.0.0.1:0", "tcp/127.0.0.1:7500")))
    assert simulated_mocap_meeting_point(listening).connect == ("tcp/127.0.0.1:7500",)  # port 0 is not known yet
    assert simulated_mocap_meeting_point(listening, ["tcp/127.0.0.1:41234"]).connect == ("tcp/127.0.0.1:41234",)
    assert simulated_mocap_meeting_point(zenoh_settings(ZenohFields(listen=("tcp/127.0.0.1:0",))), port_known=True).connect == (
        "tcp/127.0.0.1:0",
    )
    with pytest.raises(SettingsError, match=r"listen: .*tcp/127.0.0.1:PORT endpoint"):
        simulated_mocap_meeting_point(zenoh_settings(ZenohFields(connect=("tcp/10.0.0.5:7447",))))
    with pytest.raises(SettingsError, match=r"tcp/127\.0\.0\.1:PORT"):
        simulated_mocap_meeting_point(zenoh_settings(ZenohFields(listen=("tcp/127.0.0.2:7447",))))


@pytest.mark.timeout(120)
async def test_a_taken_mocap_port_fails_the_mission_naming_the_endpoint():
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", 0))
        squatter.listen()
        endpoint = f"tcp/127.0.0.1:{squatter.getsockname()[1]}"
        mission = Mission(mocap_mission(zenoh={"connect": [endpoint]}), log_path=False)
        summary = await mission.run()
    assert summary.outcome is Outcome.FAILED
    notes = " ".join(summary.notes)
    assert f"{endpoint} is already taken by another process" in notes, notes
    assert summary.mocap["accepted"] == 0


async def test_a_spawned_simulated_mocap_refuses_credentials_it_cannot_carry():
    mission = Mission(mocap_mission(zenoh={"connect": [free_endpoint()], "user": "gcs", "password": "secret"}), log_path=False)
    summary = await mission.run()
    assert summary.outcome is Outcome.FAILED
    assert any("spawn: false" in note and "flysafe mocap sim" in note for note in summary.notes), summary.notes


def test_validate_reports_what_a_spawned_simulated_mocap_could_not_do(tmp_path, capsys):

    for zenoh, expected in (
        (
            {"user": "gcs", "password": "secret"},
            "mocap.zenoh.user: mocap.simulate.spawn starts the simulated mocap system without credentials",
        ),
        ({"connect": ["tcp/10.0.0.5:7447"]}, "mocap.zenoh.listen: the simulated mocap system needs a tcp/127.0.0.1:PORT endpoint"),
    ):
        config = mocap_mission(zenoh=zenoh).model_dump(mode="json")
        path = tmp_path / "mission.yaml"
        path.write_text(yaml.safe_dump(config))
        assert main(["validate", str(path)]) == 2
        assert expected in capsys.readouterr().err
    path.write_text(yaml.safe_dump(mocap_mission().model_dump(mode="json")))
    assert main(["validate", str(path)]) == 0
