"""The commands an operator types: preflight, signals, a log that cannot be written."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from drivers.preflight import CheckName, CheckResult
from drivers.sim import SimDriver
from gcs.cli import main
from gcs.log import read_flight_log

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


def test_a_lone_second_ctrl_c_much_later_is_another_land_all_not_an_emergency_stop(tmp_path):
    log_path = tmp_path / "interrupted.mcap"
    process = _start_real_time_mission(log_path)
    try:
        before = _wait_for_search(process)
        process.send_signal(signal.SIGINT)
        time.sleep(3.5)
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=90)
        err = "".join(before) + err
    finally:
        process.kill()
    assert "EMERGENCY STOP" not in err.replace("for EMERGENCY STOP", "")
    assert "outcome      aborted" in out
    flight_log = read_flight_log(log_path)
    assert flight_log.summary["interventions_by_rule"] is not None
    assert not any(event["kind"] == "operator_action" and event.get("action") == "emergency_stop" for event in flight_log.events)
