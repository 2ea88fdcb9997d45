"""The flight log's Foxglove channels: a fast mission's MCAP replays as a 3D scene."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from gcs.config.models import MissionConfig
from gcs.foxglove.topics import METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC, VEHICLE_IDS_METADATA
from gcs.log import FlightLogWriter, read_flight_log
from gcs.log.schemas import FOXGLOVE_TOPICS, TICK_TOPIC
from gcs.mission import Mission
from tests.foxglove.client import protobuf_class
from tests.foxglove.conftest import VEHICLE_IDS
from tests.log.conftest import make_tick


def _messages(path: Path) -> tuple[dict[str, tuple[str, str, str, dict[str, str]]], dict[str, list[tuple[int, object]]]]:
    """Every channel (schema name and encoding, message encoding, metadata) and its decoded messages, by topic."""
    channels: dict[str, tuple[str, str, str, dict[str, str]]] = {}
    decoded: dict[str, list[tuple[int, object]]] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        classes = {}
        for schema, channel, message in reader.iter_messages():
            assert schema is not None
            channels[channel.topic] = (schema.name, schema.encoding, channel.message_encoding, dict(channel.metadata))
            if channel.message_encoding == "protobuf":
                message_class = classes.setdefault(channel.topic, protobuf_class(schema.name, schema.data))
                value: object = message_class.FromString(message.data)
            else:
                value = json.loads(message.data)
            decoded.setdefault(channel.topic, []).append((message.log_time, value))
    return channels, decoded


async def test_the_log_of_a_fast_mission_has_the_vehicles_poses_in_foxglove_schemas(tmp_path: Path, mission_config: MissionConfig) -> None:
    path = tmp_path / "flight.mcap"
    await Mission(mission_config, fast=True, log_path=path).run()
    channels, decoded = _messages(path)
    assert channels[SCENE_TOPIC][:3] == ("foxglove.SceneUpdate", "protobuf", "protobuf")
    assert channels[POSES_TOPIC][:3] == ("foxglove.PosesInFrame", "protobuf", "protobuf")
    assert channels[POSES_TOPIC][3] == {VEHICLE_IDS_METADATA: ",".join(VEHICLE_IDS)}
    assert channels[METRICS_TOPIC][:3] == ("flysafe.Metrics", "jsonschema", "json")

    flight_log = read_flight_log(path)  # the FlySafe reader still reads it, and skips the Foxglove topics
    assert flight_log.complete and flight_log.dropped_messages == 0
    ticks = flight_log.ticks
    assert len(decoded[TICK_TOPIC]) == len(ticks) == len(decoded[SCENE_TOPIC]) == len(decoded[POSES_TOPIC]) == len(decoded[METRICS_TOPIC])

    positions_m = flight_log.positions_array()  # (T, N, 3)
    poses_m = np.array([[[p.position.x, p.position.y, p.position.z] for p in message.poses] for _, message in decoded[POSES_TOPIC]])
    np.testing.assert_array_equal(poses_m, positions_m)  # NaN (before the first pose) stays NaN
    times_ns = [round(tick.time_s * 1e9) for tick in ticks]
    assert [time_ns for time_ns, _ in decoded[POSES_TOPIC]] == times_ns == [time_ns for time_ns, _ in decoded[SCENE_TOPIC]]

    last_index = len(ticks) - 1
    _, scene = decoded[SCENE_TOPIC][last_index]
    entities = {entity.id: entity for entity in scene.entities}
    for row, vehicle_id in enumerate(VEHICLE_IDS):
        sphere = entities[vehicle_id].spheres[0]
        centre_m = [sphere.pose.position.x, sphere.pose.position.y, sphere.pose.position.z]
        np.testing.assert_allclose(centre_m, positions_m[last_index, row])
        column = entities[vehicle_id].cylinders[0]  # the downdraft column hangs below the vehicle
        assert column.size.z == mission_config.safety.downdraft.vertical_m
        assert column.pose.position.z == positions_m[last_index, row, 2] - column.size.z / 2
    assert len(entities["fence"].lines) == 2 and len(entities["fence"].lines[0].points) == 24

    search = [message for _, message in decoded[METRICS_TOPIC] if message["phase"] == "search"]
    first = next(index for index, tick in enumerate(ticks) if tick.phase == "search")
    pairs = positions_m[first, :, None, :] - positions_m[first, None, :, :]
    distances_m = np.linalg.norm(pairs, axis=-1)[np.triu_indices(len(VEHICLE_IDS), k=1)]
    assert search[0]["min_separation_m"] == pytest.approx(float(distances_m.min()), rel=1e-12)
    assert search[0]["global_best_fitness"] == ticks[first].global_best_fitness


def test_a_log_without_the_foxglove_channels_still_reads(tmp_path: Path, mission_config: MissionConfig) -> None:
    path = tmp_path / "plain.mcap"
    rng = np.random.default_rng(5)
    with FlightLogWriter(path, mission_config, foxglove=False) as writer:
        for step in range(5):
            writer.write_tick(dataclasses.replace(make_tick(step, rng), vehicle_ids=VEHICLE_IDS))
    channels, _ = _messages(path)
    assert not set(channels) & set(FOXGLOVE_TOPICS)
    assert len(read_flight_log(path).ticks) == 5


def test_a_tick_of_other_vehicles_is_logged_without_its_scene(tmp_path: Path, mission_config: MissionConfig) -> None:
    path = tmp_path / "other.mcap"
    rng = np.random.default_rng(6)
    with FlightLogWriter(path, mission_config) as writer:
        writer.write_tick(make_tick(1, rng))  # sim1..sim3, not the mission's vehicles
        assert writer.foxglove_errors == 1
    _, decoded = _messages(path)
    assert len(decoded[TICK_TOPIC]) == 1 and SCENE_TOPIC not in decoded
    assert read_flight_log(path).ticks[0].vehicle_ids == ("sim1", "sim2", "sim3")


def test_a_tick_with_a_bad_time_is_counted_once_and_its_scene_logged_beside_it(tmp_path: Path, mission_config: MissionConfig) -> None:
    path = tmp_path / "bad-time.mcap"
    rng = np.random.default_rng(7)
    with FlightLogWriter(path, mission_config) as writer:
        writer.write_tick(dataclasses.replace(make_tick(3, rng), vehicle_ids=VEHICLE_IDS))
        writer.write_tick(dataclasses.replace(make_tick(5, rng), vehicle_ids=VEHICLE_IDS, time_s=float("nan")))
        assert writer.bad_time_count == 1
    _, decoded = _messages(path)
    for topic in (TICK_TOPIC, *FOXGLOVE_TOPICS):
        assert [time_ns for time_ns, _ in decoded[topic]] == [300_000_000, 300_000_000], topic
