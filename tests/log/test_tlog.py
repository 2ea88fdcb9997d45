"""``flysafe log FILE.tlog``: a summary of a telemetry log written by the GCS's own tlog writer."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drivers.mavlink.tlog import TlogWriter
from gcs.cli import main
from gcs.log.tlog import read_tlog, tlog_condition

START_S = 1_760_000_000.0
PX4_OFFBOARD = 6 << 16  # PX4 custom mode: main mode 6 (offboard)
PX4_POSCTL = 3 << 16
CUSTOM = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


def _encoder(system_id: int, component_id: int) -> mavlink.MAVLink:
    return mavlink.MAVLink(None, srcSystem=system_id, srcComponent=component_id)


def _vehicle_heartbeat(encoder: mavlink.MAVLink, custom_mode: int, armed: bool) -> bytes:
    message = encoder.heartbeat_encode(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, CUSTOM | (ARMED if armed else 0), custom_mode, mavlink.MAV_STATE_ACTIVE
    )
    return bytes(message.pack(encoder))


def write_tlog(path: Path) -> None:
    """Ten seconds of one PX4 vehicle and the GCS: position control, then armed offboard, then disarmed."""
    vehicle = _encoder(1, 1)
    gcs = _encoder(255, 190)
    writer = TlogWriter(path)
    for second in range(10):
        time_s = START_S + second
        armed = 2 <= second < 8
        mode = PX4_OFFBOARD if 3 <= second < 8 else PX4_POSCTL
        writer.write(_vehicle_heartbeat(vehicle, mode, armed), time_s)
        writer.write(bytes(vehicle.attitude_encode(second * 1000, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0).pack(vehicle)), time_s + 0.5)
        heartbeat = gcs.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE)
        writer.write(bytes(heartbeat.pack(gcs)), time_s + 0.1)
    writer.close()


@pytest.fixture
def tlog(tmp_path: Path) -> Path:
    path = tmp_path / "flight-udpin_127.0.0.1_14540.tlog"
    write_tlog(path)
    return path


def test_the_summary_has_systems_counts_span_modes_and_arming(tlog: Path) -> None:
    summary = read_tlog(tlog)
    assert summary.whole and summary.messages == 30
    assert summary.by_type == {"HEARTBEAT": 20, "ATTITUDE": 10}
    assert summary.span_s == pytest.approx(9.5, abs=1e-5)
    vehicle, ground = summary.systems[(1, 1)], summary.systems[(255, 190)]
    assert (vehicle.autopilot, vehicle.vehicle_type, vehicle.messages) == ("PX4", "QUADROTOR", 20)
    assert ground.is_gcs and ground.messages == 10
    assert summary.modes == {1: ["POSCTL", "OFFBOARD", "POSCTL"]}
    assert summary.arming == {1: [(0.0, False), (2.0, True), (8.0, False)]}


def test_the_command_prints_the_summary(tlog: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", str(tlog)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{tlog}: MAVLink telemetry log, 30 messages over 9.5 s\n")
    assert "system       1 component 1: PX4 QUADROTOR, 20 messages" in out
    assert "messages     HEARTBEAT 20, ATTITUDE 10" in out
    assert "modes        system 1: POSCTL -> OFFBOARD -> POSCTL" in out
    assert "arming       system 1: disarmed at +0.0 s, armed at +2.0 s, disarmed at +8.0 s" in out


def test_a_cut_off_tlog_is_truncated_and_keeps_what_it_read(tlog: Path, capsys: pytest.CaptureFixture[str]) -> None:
    data = tlog.read_bytes()
    tlog.write_bytes(data[:-5])
    summary = read_tlog(tlog)
    assert summary.truncated and summary.messages == 29
    assert main(["log", str(tlog)]) == 1
    assert f"{tlog} is truncated: read 29 messages over 9.5 s; the last record is cut off" in capsys.readouterr().err


def test_garbage_between_records_is_counted_and_reading_goes_on(tlog: Path) -> None:
    data = tlog.read_bytes()
    third = len(data) // 3
    tlog.write_bytes(data[:third] + b"\x00garbage\x13" * 3 + data[third:])
    summary = read_tlog(tlog)
    assert summary.malformed >= 1 and not summary.whole
    assert summary.messages >= 28
    assert "is damaged" in tlog_condition(summary)


def test_a_file_with_no_mavlink_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "noise.tlog"
    path.write_bytes(bytes(range(256)) * 4)
    assert main(["log", str(path)]) == 2
    assert "not a MAVLink telemetry log" in capsys.readouterr().err


def test_export_writes_one_csv_per_message_type(tlog: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "csv"
    assert main(["log", "export", str(tlog), "--csv", str(out_dir)]) == 0
    assert sorted(path.name for path in out_dir.iterdir()) == ["ATTITUDE.csv", "HEARTBEAT.csv"]
    with open(out_dir / "HEARTBEAT.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    vehicle = [row for row in rows if row["system_id"] == "1"]
    assert len(rows) == 20 and len(vehicle) == 10
    assert [int(row["base_mode"]) & ARMED != 0 for row in vehicle] == [2 <= second < 8 for second in range(10)]
    assert float(vehicle[3]["log_time_s"]) == pytest.approx(START_S + 3, abs=1e-5)
    assert "HEARTBEAT: 20 rows" in capsys.readouterr().out
