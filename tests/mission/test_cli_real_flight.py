"""The commands an operator types: preflight, signals, a log that cannot be written."""

import asyncio
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from drivers.preflight import CheckName, CheckResult
from drivers.sim import SimDriver
from drivers.state import FlightState
from gcs.cli import main
from gcs.cli.signals import install_operator_signals
from gcs.config.loader import load_mission
from gcs.events import PhaseChanged
from gcs.log import read_flight_log
from gcs.mission import Mission
from gcs.outcome import Outcome, Phase
from gcs.safety.events import OperatorAction

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "sim-search.yaml"


def test_preflight_prints_a_pass_table_and_flies_nothing(capsys):
    assert main(["preflight", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert lines[0].split()[:2] == ["vehicle", "connected"]
    assert sum(line.startswith("sim") and line.rstrip().endswith("PASS") for line in lines) == 5
    assert "preflight passed" in out


def test_preflight_fails_with_exit_code_1_naming_vehicle_and_reason(monkeypatch, capsys):
    async def no_estimate(self):
        if self.vehicle_id == "sim4":
            return [CheckResult(CheckName.ESTIMATE, False, "estimator not converged (variance 0.4 m²)")]
        return await original(self)

    original = SimDriver.preflight
    monkeypatch.setattr(SimDriver, "preflight", no_estimate)
    assert main(["preflight", str(EXAMPLE)]) == 1
    out = capsys.readouterr().out
    assert "preflight FAILED: 1 of 5 vehicles" in out
    assert "sim4 estimate: estimator not converged" in out
    assert any(line.startswith("sim4") and line.rstrip().endswith("FAIL") for line in out.splitlines())


def test_an_unwritable_log_path_is_one_line_and_exit_code_2(capsys):
    assert main(["run", str(EXAMPLE), "--fast", "--log", "/proc/flysafe/x.mcap"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: /proc/flysafe/x.mcap: cannot create the flight log")


def _start_real_time_mission(log_path: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "-v", "run", str(EXAMPLE), "--log", str(log_path)],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _wait_for_search(process: subprocess.Popen) -> list[str]:
    """Read the mission's log lines (``-v``: one per phase) until the search has begun; the lines read."""
    lines = []
    for line in process.stderr:
        lines.append(line)
        if "phase search" in line:
            break
    return lines


def test_sigterm_lands_everything_and_writes_the_summary(tmp_path):
    log_path = tmp_path / "terminated.mcap"
    process = _start_real_time_mission(log_path)
    try:
        before = _wait_for_search(process)
        process.send_signal(signal.SIGTERM)
        out, err = process.communicate(timeout=90)
        err = "".join(before) + err
    finally:
        process.kill()
    assert process.returncode == 1, err
    assert "SIGTERM: landing all vehicles" in err
    assert "outcome      aborted" in out
    flight_log = read_flight_log(log_path)
    assert flight_log.complete and flight_log.summary["outcome"] == "aborted"
    assert flight_log.ticks[-1].phase == "land"


async def test_a_lone_second_ctrl_c_much_later_is_another_land_all_not_an_emergency_stop(capsys):
    """Two real SIGINTs to this process, 3.5 s apart on the handler's clock (past the 3 s window): two land-alls."""
    mission = Mission(load_mission(EXAMPLE), fast=True, log_path=False)
    now_s = [100.0]
    install_operator_signals(mission, clock=lambda: now_s[0])
    actions: list[str] = []

    def on_event(event) -> None:
        if isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH:
            os.kill(os.getpid(), signal.SIGINT)
        elif isinstance(event, OperatorAction):
            actions.append(event.action)
            if len(actions) == 1:
                now_s[0] += 3.5
                os.kill(os.getpid(), signal.SIGINT)

    mission.bus.subscribe_events(on_event)
    try:
        summary = await mission.run()
    finally:
        asyncio.get_running_loop().remove_signal_handler(signal.SIGINT)
    err = capsys.readouterr().err
    assert err.count("landing all vehicles (Ctrl-C again within 3 s") == 2, "each press is a first press: a land-all"
    assert "EMERGENCY STOP: cutting" not in err
    assert len(actions) >= 2 and set(actions) == {"land_all"}, actions
    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
