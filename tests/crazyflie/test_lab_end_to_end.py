"""examples/lab-crazyflie.yaml flown end to end: SITL Crazyflies and a motion-capture system in
processes of their own, the GCS connecting to them as it would in the lab.

``flysafe sim crazyflie --truth-listen`` publishes the SITL world's true poses over Zenoh;
``python -m mocap.simulated`` turns them into mocap poses (noise, latency) and listens where the
lab file's ``mocap.zenoh.connect`` looks for the bridge. The lab file is flown as it is (Kalman
estimator, estimator reset, poses forwarded, preflight), only its radio addresses are pointed
at the SITL and its goals placed a short flight from where the SITL's Crazyflies stand.
"""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from drivers.preflight import CheckName
from drivers.state import FlightState
from gcs.config.loader import load_mission
from gcs.mission import Mission, Phase
from gcs.outcome import Outcome
from sim.ports import free_port_range

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

ROOT = Path(__file__).resolve().parents[2]
LAB_FILE = ROOT / "examples" / "lab-crazyflie.yaml"
GOALS_M = [(1.3, 0.9, 1.0), (2.5, 1.0, 1.0)]  # the SITL's grid starts are (1.65, 0.6), (2.25, 0.6), (1.65, 1.2)


def _start(*command: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, *command], cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_for_line(process: subprocess.Popen, marker: str) -> list[str]:
    """The process's output up to the line containing ``marker`` (it says it is serving)."""
    lines = []
    assert process.stdout is not None
    for line in process.stdout:
        lines.append(line)
        if marker in line:
            return lines
    raise AssertionError("".join(lines) or f"exited with {process.wait()}")


def _stop(process: subprocess.Popen) -> str:
    process.terminate()
    try:
        out, _ = process.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        process.kill()
        out, _ = process.communicate()
    return out


def _lab_mission(base_port: int, mocap_endpoint: str, cache_dir: Path):
    config = load_mission(LAB_FILE)
    vehicles = [
        vehicle.model_copy(update={
            "address": f"udp://127.0.0.1:{base_port + index}",
            "options": {**vehicle.options, "toc_cache_dir": str(cache_dir)},
        })
        for index, vehicle in enumerate(config.vehicles)
    ]  # fmt: skip
    zenoh = dataclasses.replace(config.mocap.zenoh, connect=(mocap_endpoint,))
    return config.model_copy(update={
        "vehicles": vehicles,
        "mocap": config.mocap.model_copy(update={"zenoh": zenoh}),
        "goals": config.goals.model_copy(update={"positions_m": GOALS_M, "detection_radius_m": 0.3}),
        "loop": config.loop.model_copy(update={"max_steps": 400}),
    })  # fmt: skip


async def test_the_lab_file_flies_sitl_crazyflies_on_forwarded_mocap_poses(toc_cache_dir, tmp_path) -> None:
    base_port = free_port_range(3)
    truth_port = free_port_range(2, socket.SOCK_STREAM)
    mocap_port = truth_port + 1
    sitl = _start("-m", "gcs.cli", "sim", "crazyflie", "--count", "3", "--base-port", str(base_port),
                  "--truth-listen", f"tcp/127.0.0.1:{truth_port}", "--duration", "240")  # fmt: skip
    mocap = _start("-m", "mocap.simulated", "--connect", f"tcp/127.0.0.1:{truth_port}", "--listen", f"tcp/127.0.0.1:{mocap_port}",
                   "--noise-m", "0.0005", "--latency-ms", "5", "--seed", "3")  # fmt: skip
    gaps_m: list[float] = []
    try:
        _wait_for_line(sitl, "true poses on Zenoh")
        mission = Mission(_lab_mission(base_port, f"tcp/127.0.0.1:{mocap_port}", toc_cache_dir), log_path=tmp_path / "lab.mcap")

        def estimate_against_mocap(progress) -> None:
            poses_m, _ = mission.mocap.snapshot(mission.vehicle_ids)
            estimates_m = np.array([driver.state.position_m for driver in mission.drivers])
            gaps_m.extend(np.linalg.norm(poses_m - estimates_m, axis=-1).tolist())

        mission.subscribe_progress(estimate_against_mocap)
        summary = await mission.run()
    finally:
        sitl_out = _stop(sitl)
        _stop(mocap)
    assert mission.preflight_report is not None, summary.format()
    assert mission.preflight_report.passed, mission.preflight_report.format()
    assert all(vehicle.result_of(CheckName.MOCAP).passed for vehicle in mission.preflight_report.vehicles)
    assert summary.outcome is Outcome.SUCCESS, summary.format()
    assert summary.mocap is not None and summary.mocap["accepted"] > 1000
    assert gaps_m and float(np.median(gaps_m)) < 0.03, "the Crazyflies' estimates follow the forwarded mocap poses"
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert mission.phase is Phase.DONE
    assert "collisions: 0" in sitl_out, sitl_out
