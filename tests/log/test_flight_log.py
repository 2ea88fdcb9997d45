"""Write a flight log, read it back with our reader and with the plain mcap package."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import Writer

from drivers.events import FailsafeTriggered, LinkChanged, Severity, VehicleMessage
from drivers.state import LinkState
from gcs.config.models import MissionConfig
from gcs.log import FlightLogError, FlightLogWriter, read_flight_log
from gcs.log.schemas import EVENT_TOPIC, FOXGLOVE_TOPICS, MISSION_TOPIC, SUMMARY_TOPIC, TICK_TOPIC
from tests.log.conftest import assert_same_tick, make_tick

TICK_COUNT = 40


def events() -> list:
    return [
        LinkChanged(time_s=0.05, vehicle_id="sim1", reason="connected", old=LinkState.CONNECTING, new=LinkState.CONNECTED),
        VehicleMessage(time_s=1.2, vehicle_id="sim2", reason="low battery", severity=Severity.WARNING),
        FailsafeTriggered(time_s=float("nan"), vehicle_id=None, reason="pose lost", action="land"),
    ]


def write_log(path: Path, mission: MissionConfig, ticks: int = TICK_COUNT) -> list:
    rng = np.random.default_rng(11)
    written = [make_tick(step, rng) for step in range(ticks)]
    with FlightLogWriter(path, mission) as writer:
        for tick in written:
            writer.write_tick(tick)
        for event in events():
            writer.write_event(event)
        writer.write_summary({"outcome": "success", "steps": ticks, "crashes": 0, "found_at_s": [1.5, float("nan")]}, 4.0)
    return written


def test_round_trip_of_ticks_events_and_summary(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "deep" / "dir" / "flight.mcap"
    written = write_log(path, mission)
    flight_log = read_flight_log(path)
    assert flight_log.complete and flight_log.dropped_messages == 0 and flight_log.warnings == []
    assert flight_log.mission == mission.model_dump(mode="json")
    assert flight_log.mission_config() == mission
    assert len(flight_log.ticks) == TICK_COUNT
    for read, tick in zip(flight_log.ticks, written, strict=True):
        assert_same_tick(read, tick)
    assert flight_log.events == [event.to_record() for event in events()[:2]] + [
        {"kind": "failsafe", "time_s": None, "vehicle_id": None, "reason": "pose lost", "action": "land"}
    ]
    assert flight_log.events[0]["new"] == "connected"
    assert flight_log.events[1]["severity"] == 4
    assert flight_log.summary == {"outcome": "success", "steps": TICK_COUNT, "crashes": 0, "found_at_s": [1.5, None]}


def test_positions_array_stacks_ticks(tmp_path: Path, mission: MissionConfig) -> None:
    written = write_log(tmp_path / "f.mcap", mission)
    flight_log = read_flight_log(tmp_path / "f.mcap")
    positions = flight_log.positions_array()
    assert positions.shape == (TICK_COUNT, 3, 3)
    np.testing.assert_array_equal(positions[7], written[7].positions_m)
    np.testing.assert_allclose(flight_log.times_s(), 0.1 * np.arange(TICK_COUNT))
    assert flight_log.vehicle_ids == ("sim1", "sim2", "sim3")


def test_log_without_ticks_has_an_empty_positions_array(tmp_path: Path, mission: MissionConfig) -> None:
    with FlightLogWriter(tmp_path / "f.mcap", mission):
        pass
    flight_log = read_flight_log(tmp_path / "f.mcap")
    assert flight_log.ticks == [] and flight_log.summary is None
    assert flight_log.positions_array().shape == (0, 3, 3)


def test_plain_mcap_reader_opens_the_log(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "f.mcap"
    write_log(path, mission)
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None
        all_topics = {channel.topic: channel for channel in summary.channels.values()}
        assert set(all_topics) == {MISSION_TOPIC, TICK_TOPIC, EVENT_TOPIC, SUMMARY_TOPIC, *FOXGLOVE_TOPICS}
        topics = {topic: channel for topic, channel in all_topics.items() if topic not in FOXGLOVE_TOPICS}
        for channel in topics.values():
            schema = summary.schemas[channel.schema_id]
            assert channel.message_encoding == "json"
            assert schema.encoding == "jsonschema"
            assert json.loads(schema.data)["type"] == "object"
        assert summary.statistics.channel_message_counts[topics[TICK_TOPIC].id] == TICK_COUNT
        messages = [
            (channel.topic, message.log_time, json.loads(message.data))
            for _, channel, message in reader.iter_messages()
            if channel.topic not in FOXGLOVE_TOPICS
        ]
    ticks = [(time_ns, data) for topic, time_ns, data in messages if topic == TICK_TOPIC]
    assert [time_ns for time_ns, _ in ticks] == [round(0.1 * step * 1e9) for step in range(TICK_COUNT)]
    assert ticks[3][1]["vehicles"][2]["id"] == "sim3"
    assert [data for topic, _, data in messages if topic == MISSION_TOPIC] == [mission.model_dump(mode="json")]
    assert [data["outcome"] for topic, _, data in messages if topic == SUMMARY_TOPIC] == ["success"]


def test_log_time_is_mission_time_in_nanoseconds(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "f.mcap"
    with FlightLogWriter(path, mission, start_time_s=100.0) as writer:
        writer.write_event(LinkChanged(time_s=101.25, vehicle_id="sim1", reason="lost"))
        writer.write_event(LinkChanged(time_s=float("nan"), vehicle_id="sim1", reason="time unknown"))
        writer.write_event(LinkChanged(time_s=-3.0, vehicle_id="sim1", reason="before the epoch"))
        assert writer.bad_time_count == 2
    with open(path, "rb") as stream:
        times = [(channel.topic, message.log_time) for _, channel, message in make_reader(stream).iter_messages(log_time_order=False)]
    assert times == [(MISSION_TOPIC, 100_000_000_000)] + [(EVENT_TOPIC, 101_250_000_000)] * 3


def test_a_log_cut_short_keeps_what_was_flushed(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "crash.mcap"
    rng = np.random.default_rng(12)
    writer = FlightLogWriter(path, mission, flush_interval_s=1.0)
    written = [make_tick(step, rng) for step in range(25)]
    for tick in written:
        writer.write_tick(tick)
    # The process dies here: no close(). Ticks up to the last flush (2.0 s) are on disk.
    flight_log = read_flight_log(path)
    assert not flight_log.complete
    assert 20 <= len(flight_log.ticks) < 25
    for read, tick in zip(flight_log.ticks, written[: len(flight_log.ticks)], strict=True):
        assert_same_tick(read, tick)
    assert any("ends early" in warning for warning in flight_log.warnings)
    writer.close()


def test_a_file_truncated_inside_a_chunk_reads_up_to_that_chunk(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "f.mcap"
    write_log(path, mission)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    flight_log = read_flight_log(cut)
    assert not flight_log.complete
    assert flight_log.mission == mission.model_dump(mode="json")
    assert len(flight_log.ticks) < TICK_COUNT


def test_malformed_messages_are_counted_and_dropped(tmp_path: Path, mission: MissionConfig) -> None:
    path = tmp_path / "odd.mcap"
    good = make_tick(1, np.random.default_rng(13)).to_json_dict()
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        channels = {topic: writer.register_channel(topic, "json", 0) for topic in (MISSION_TOPIC, TICK_TOPIC, EVENT_TOPIC, "/other")}
        payloads = [
            (MISSION_TOPIC, mission.model_dump(mode="json")),
            (TICK_TOPIC, good),
            (TICK_TOPIC, {"step": 2}),
            (TICK_TOPIC, [1, 2]),
            (EVENT_TOPIC, "not an object"),
            ("/other", {"ignored": True}),
        ]
        for index, (topic, payload) in enumerate(payloads):
            writer.add_message(channels[topic], index, json.dumps(payload).encode(), index)
        writer.add_message(channels[TICK_TOPIC], 9, b"{not json", 9)
        writer.finish()
    flight_log = read_flight_log(path)
    assert flight_log.dropped_messages == 4
    assert len(flight_log.ticks) == 1 and flight_log.ticks[0].step == 1
    assert flight_log.events == []


def test_missing_file_is_a_flight_log_error(tmp_path: Path) -> None:
    with pytest.raises(FlightLogError, match="file not found"):
        read_flight_log(tmp_path / "none.mcap")


def test_a_file_that_is_not_mcap(tmp_path: Path) -> None:
    path = tmp_path / "notes.mcap"
    path.write_text("name: not a log\n")
    with pytest.raises(FlightLogError, match=r"not an MCAP file"):
        read_flight_log(path)


def test_an_mcap_file_that_is_not_a_flysafe_log(tmp_path: Path) -> None:
    path = tmp_path / "other.mcap"
    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start()
        channel = writer.register_channel("/camera", "json", 0)
        writer.add_message(channel, 0, b"{}", 0)
        writer.finish()
    with pytest.raises(FlightLogError) as caught:
        read_flight_log(path)
    assert str(caught.value) == f"{path}: not a FlySafe flight log (no /flysafe/mission topic; topics found: /camera)"


def test_writing_after_close_is_an_error(tmp_path: Path, mission: MissionConfig) -> None:
    writer = FlightLogWriter(tmp_path / "f.mcap", mission)
    writer.close()
    writer.close()
    assert writer.closed
    with pytest.raises(FlightLogError, match="closed"):
        writer.write_tick(make_tick(1, np.random.default_rng(14)))


def test_an_unwritable_path_is_a_flight_log_error(tmp_path: Path, mission: MissionConfig) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(FlightLogError, match="cannot create the flight log"):
        FlightLogWriter(blocker / "f.mcap", mission)


def test_events_with_numpy_and_odd_values_are_written(tmp_path: Path, mission: MissionConfig) -> None:
    class OddEvent:
        time_s = np.float64(0.5)

        def to_record(self) -> dict:
            return {"kind": "odd", "where_m": np.array([1.0, np.nan, np.inf]), "count": np.int32(3), "path": tmp_path, 4: "four"}

    path = tmp_path / "f.mcap"
    with FlightLogWriter(path, mission) as writer:
        writer.write_event(OddEvent())
    assert read_flight_log(path).events == [{"kind": "odd", "where_m": [1.0, None, None], "count": 3, "path": str(tmp_path), "4": "four"}]


def test_the_documented_snippet_reads_a_log_in_a_fresh_interpreter(tmp_path: Path, mission: MissionConfig) -> None:
    doc = (Path(__file__).resolve().parents[2] / "docs" / "flight-log.md").read_text(encoding="utf-8")
    section = doc[doc.index("**Python with only the `mcap` package**") :]
    snippet = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    imports = re.findall(r"^(?:from|import) (\w+)", snippet, re.M)
    assert set(imports) == {"json", "sys", "mcap"}
    path = tmp_path / "f.mcap"
    written = write_log(path, mission, ticks=5)
    result = subprocess.run(
        [sys.executable, "-I", "-c", snippet, str(path)], capture_output=True, text=True, cwd=tmp_path, timeout=60, check=True
    )
    lines = result.stdout.splitlines()
    assert len(lines) == 5
    assert lines[2].split()[1:3] == ["2", "sim1"]
    assert str(written[2].positions_m[0, 2]) in lines[2]
