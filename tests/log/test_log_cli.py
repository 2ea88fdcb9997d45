"""``flysafe log`` on a real flight log: show, plot, export, and logs cut short or damaged."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from gcs.cli import main
from gcs.cli.argv import with_default_log_action
from gcs.log import read_flight_log
from gcs.log.reader import FlightLog

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def flown(flown_log_path: Path) -> Path:
    return flown_log_path


@pytest.fixture(scope="module")
def flight_log(flown: Path) -> FlightLog:
    return read_flight_log(flown)


def cut(source: Path, target: Path, fraction: float) -> Path:
    data = source.read_bytes()
    target.write_bytes(data[: int(len(data) * fraction)])
    return target


def test_log_without_an_action_is_show() -> None:
    assert with_default_log_action(["log", "x.mcap"]) == ["log", "show", "x.mcap"]
    assert with_default_log_action(["-v", "log", "-q", "x.mcap"]) == ["-v", "log", "show", "-q", "x.mcap"]
    assert with_default_log_action(["log", "plot", "x.mcap"]) == ["log", "plot", "x.mcap"]
    assert with_default_log_action(["log", "--help"]) == ["log", "--help"]
    assert with_default_log_action(["run", "log"]) == ["run", "log"]


def test_show_prints_counts_events_and_the_summary(flown: Path, flight_log: FlightLog, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", str(flown)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith(f"{flown}: {len(flight_log.ticks)} ticks, {len(flight_log.events)} events\n")
    assert "mission      log-tools (3 vehicles: sim1, sim2, sim3)" in out
    assert f'"steps": {flight_log.summary["steps"]}' in out
    assert err == ""


def test_output_piped_into_a_reader_that_stops_early_ends_quietly(flown: Path) -> None:
    """`flysafe log LOG | head -3`: the reader goes away before the summary is printed; no traceback."""
    show = subprocess.Popen([sys.executable, "-m", "gcs.cli", "log", str(flown)], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert show.stdout is not None and show.stderr is not None
    show.stdout.close()  # the reader is gone before the first line is written
    stderr = show.stderr.read().decode()
    assert show.wait(timeout=60) == 1 and "Traceback" not in stderr and "BrokenPipeError" not in stderr, stderr


def test_a_truncated_log_is_reported_with_what_was_read(flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    short = cut(flown, tmp_path / "short.mcap", 0.6)
    partial = read_flight_log(short)
    assert partial.message_count > 0 and not partial.complete
    assert main(["log", "show", str(short)]) == 1
    out, err = capsys.readouterr()
    assert f"{short}: {len(partial.ticks)} ticks" in out
    expected = (
        f"{short} is truncated: read {partial.message_count:,} messages up to t={partial.last_time_s:.1f} s; the summary section is missing"
    )
    assert expected in err
    assert "no mission summary" in err
    assert "Traceback" not in err


def test_a_damaged_chunk_is_skipped_and_reported(flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with open(flown, "rb") as stream:
        summary = make_reader(stream).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 3
    chunk = summary.chunk_indexes[len(summary.chunk_indexes) // 2]
    middle = chunk.chunk_start_offset + chunk.chunk_length - 64  # inside the chunk's records, past its header
    data = bytearray(flown.read_bytes())
    data[middle : middle + 32] = bytes(32)
    damaged = tmp_path / "damaged.mcap"
    damaged.write_bytes(bytes(data))
    flight_log = read_flight_log(damaged)
    assert flight_log.damaged_chunks == 1 and flight_log.complete
    assert main(["log", str(damaged)]) == 1
    err = capsys.readouterr().err
    expected = (
        f"{damaged} is damaged: read {flight_log.message_count:,} messages up to t={flight_log.last_time_s:.1f} s; 1 damaged chunk skipped"
    )
    assert expected in err
    assert "Traceback" not in err


@pytest.mark.parametrize("content", [b"", b"not an mcap file at all", b"\x89MCAP0\r\n"])
def test_a_file_that_is_not_a_flight_log_exits_2(tmp_path: Path, content: bytes, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    assert main(["log", str(path)]) == 2
    assert capsys.readouterr().err.startswith(f"error: {path}: ")


def test_a_missing_log_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["log", "plot", str(tmp_path / "nope.mcap")]) == 2
    assert "file not found" in capsys.readouterr().err


def test_plot_writes_the_four_figures_and_prints_them(flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out_dir = tmp_path / "plots"
    assert main(["log", "plot", str(flown), "--out", str(out_dir)]) == 0
    printed = capsys.readouterr().out.split()
    names = ["paths.png", "distances.png", "goal_distance.png", "interventions.png"]
    assert printed == [str(out_dir / name) for name in names]
    for name in names:
        content = (out_dir / name).read_bytes()
        assert content.startswith(PNG_MAGIC) and len(content) > 10_000, name


def test_export_writes_one_csv_per_topic_with_the_logged_values(
    flown: Path, flight_log: FlightLog, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_dir = tmp_path / "csv"
    assert main(["log", "export", str(flown), "--csv", str(out_dir)]) == 0
    assert sorted(path.name for path in out_dir.iterdir()) == [
        "flysafe_event.csv",
        "flysafe_metrics.csv",  # the Foxglove channels (gcs.foxglove) are topics like any other
        "flysafe_mission.csv",
        "flysafe_poses.csv",
        "flysafe_scene.csv",
        "flysafe_summary.csv",
        "flysafe_tick.csv",
    ]
    assert f"{out_dir / 'flysafe_tick.csv'}  /flysafe/tick: {len(flight_log.ticks):,} rows" in capsys.readouterr().out
    with open(out_dir / "flysafe_tick.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(flight_log.ticks)
    column = np.array([float(row["vehicles.sim2.position_m.y"]) if row["vehicles.sim2.position_m.y"] else np.nan for row in rows])
    np.testing.assert_allclose(column, flight_log.positions_array()[:, 1, 1], equal_nan=True)
    assert [int(row["step"]) for row in rows] == [tick.step for tick in flight_log.ticks]
    with open(out_dir / "flysafe_event.csv", newline="") as handle:
        events = list(csv.DictReader(handle))
    assert [row["kind"] for row in events] == [event["kind"] for event in flight_log.events]
    assert events[0]["log_time_s"] == f"{flight_log.events[0]['time_s']:.9f}"


def test_export_of_a_truncated_log_writes_what_was_read_and_exits_1(
    flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    short = cut(flown, tmp_path / "short.mcap", 0.5)
    assert main(["log", "export", str(short), "--csv", str(tmp_path / "csv")]) == 1
    with open(tmp_path / "csv" / "flysafe_tick.csv", newline="") as handle:
        assert len(list(csv.DictReader(handle))) == len(read_flight_log(short).ticks)
    assert f"{short} is truncated" in capsys.readouterr().err


def test_several_logs_at_once_each_get_their_own_folder_and_the_worst_exit_code(
    flown: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    first = tmp_path / "logs" / "a.mcap"
    first.parent.mkdir()
    first.write_bytes(flown.read_bytes())
    short = cut(flown, tmp_path / "logs" / "b.mcap", 0.5)
    assert main(["log", "export", str(first), str(short), "--csv", str(tmp_path / "csv")]) == 1
    assert (tmp_path / "csv" / "a" / "flysafe_tick.csv").is_file() and (tmp_path / "csv" / "b" / "flysafe_tick.csv").is_file()
    assert main(["log", str(first), str(tmp_path / "nope.mcap")]) == 2
    out = capsys.readouterr().out
    assert f"{first}: " in out
