"""The live view: a real Foxglove WebSocket client against the server of a fast-clock mission."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest
import websockets

from gcs.config.models import MissionConfig
from gcs.foxglove.live import LiveView, LiveViewError, is_loopback
from gcs.foxglove.topics import METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC, VEHICLE_IDS_METADATA
from gcs.log.records import TickRecord
from gcs.log.schemas import EVENT_TOPIC
from gcs.mission import Mission, Outcome
from tests.foxglove.client import FoxgloveClient
from tests.foxglove.conftest import ARENA_HIGH_M, ARENA_LOW_M, VEHICLE_IDS


def _tick(vehicle_ids: tuple[str, ...], time_s: float, positions_m: np.ndarray) -> TickRecord:
    count = len(vehicle_ids)
    return TickRecord(
        time_s=time_s,
        step=0,
        phase="search",
        goal_index=0,
        vehicle_ids=vehicle_ids,
        positions_m=positions_m,
        velocities_mps=np.zeros((count, 3)),
        setpoints_desired_mps=np.zeros((count, 3)),
        setpoints_filtered_mps=np.zeros((count, 3)),
        commands=np.zeros(count, dtype=int),
        fitness=np.zeros(count),
        personal_best_positions_m=np.zeros((count, 3)),
        personal_best_fitness=np.zeros(count),
        global_best_position_m=np.zeros(3),
        global_best_fitness=-1.0,
        tick_duration_s=0.001,
    )


async def test_a_foxglove_client_sees_the_vehicles_of_a_fast_mission(mission_config: MissionConfig) -> None:
    mission = Mission(mission_config, fast=True, log_path=False)
    with LiveView(mission_config, port=0, max_rate_hz=200.0) as view:
        view.attach(mission)
        client = await FoxgloveClient.connect(view.url, expected_topics=4)
        assert client.server_info["name"] == "FlySafe foxglove test"
        advertised = {topic: (channel["schemaName"], channel["encoding"]) for topic, channel in client.channels.items()}
        assert advertised == {
            SCENE_TOPIC: ("foxglove.SceneUpdate", "protobuf"),
            POSES_TOPIC: ("foxglove.PosesInFrame", "protobuf"),
            METRICS_TOPIC: ("flysafe.Metrics", "json"),
            EVENT_TOPIC: ("flysafe.Event", "json"),
        }
        assert client.channels[POSES_TOPIC]["metadata"][VEHICLE_IDS_METADATA] == ",".join(VEHICLE_IDS)
        await client.subscribe_all()
        await asyncio.sleep(0.1)  # the server registers the subscription on its own threads
        flight = asyncio.ensure_future(mission.run())
        await client.receive_until(flight)
        summary = await flight
        await client.close()
        stats = view.stats()
    assert summary.outcome in (Outcome.SUCCESS, Outcome.TIMEOUT)
    assert client.malformed == 0
    assert stats.errors == 0 and stats.frames_sent >= 3 and stats.cpu_s > 0

    scenes = client.decoded(SCENE_TOPIC)
    assert len(scenes) == stats.frames_sent
    low, high = np.array(ARENA_LOW_M), np.array(ARENA_HIGH_M)
    airborne_frames = 0
    for _, scene in scenes:
        entities = {entity.id: entity for entity in scene.entities}
        assert set(VEHICLE_IDS) <= set(entities) and {"fence", "goal-1", "global-best"} <= set(entities)
        for vehicle_id in VEHICLE_IDS:
            assert [text.text for text in entities[vehicle_id].texts] == [vehicle_id]
        shown = [entities[vehicle_id].spheres[0] for vehicle_id in VEHICLE_IDS if entities[vehicle_id].spheres[0].color.a > 0]
        positions_m = np.array([[s.pose.position.x, s.pose.position.y, s.pose.position.z] for s in shown]).reshape(-1, 3)
        assert np.all((positions_m >= low - 0.01) & (positions_m <= high + 0.01))
        airborne_frames += len(shown) == len(VEHICLE_IDS) and bool(np.all(positions_m[:, 2] > 0.5))
    assert airborne_frames >= 1, "no frame showed the whole swarm in the air"

    poses = client.decoded(POSES_TOPIC)
    assert len(poses) == len(scenes)
    times_ns = [time_ns for time_ns, _ in poses]
    assert times_ns == sorted(times_ns)
    assert all(len(message.poses) == len(VEHICLE_IDS) and message.frame_id == "world" for _, message in poses)
    last_time_ns, last = poses[-1]
    assert last.timestamp.seconds * 10**9 + last.timestamp.nanos == pytest.approx(last_time_ns, abs=1000)

    metrics = [message for _, message in client.decoded(METRICS_TOPIC)]
    search = [message for message in metrics if message["phase"] == "search"]
    assert search, "no metrics of the search phase arrived"
    assert all(message["min_separation_m"] > 0.05 for message in search)
    assert all(message["global_best_fitness"] < 0 for message in search)

    events = [message for _, message in client.decoded(EVENT_TOPIC)]
    phases = [event["phase"] for event in events if event["kind"] == "phase"]
    assert phases[:3] == ["connect", "preflight", "arm"] and "search" in phases
    assert stats.events_sent == len(events) and stats.events_dropped == 0


async def test_the_server_stops_when_the_view_closes(mission_config: MissionConfig) -> None:
    view = LiveView(mission_config, port=0)
    url = view.url
    view.close()
    view.close()
    with pytest.raises((OSError, websockets.InvalidHandshake)):
        await websockets.connect(url, subprotocols=["foxglove.sdk.v1"], open_timeout=2)


async def test_a_bad_tick_is_counted_and_the_next_one_is_sent(mission_config: MissionConfig) -> None:
    with LiveView(mission_config, port=0, max_rate_hz=1000.0) as view:
        client = await FoxgloveClient.connect(view.url, expected_topics=4)
        await client.subscribe_all()
        await asyncio.sleep(0.1)
        view.offer(_tick(("someone", "else"), 1.0, np.ones((2, 3))))
        for _ in range(50):
            await asyncio.sleep(0.02)
            if view.stats().errors:
                break
        view.offer(_tick(VEHICLE_IDS, 2.0, np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 1.0], [np.nan, np.nan, np.nan]])))
        done = asyncio.get_running_loop().create_future()
        asyncio.get_running_loop().call_later(0.3, done.set_result, None)
        await client.receive_until(done, grace_s=0.0)
        await client.close()
        stats = view.stats()
    assert stats.errors == 1 and stats.frames_sent == 1
    [(time_ns, scene)] = client.decoded(SCENE_TOPIC)
    assert time_ns == 2_000_000_000
    entities = {entity.id: entity for entity in scene.entities}
    assert entities["bravo"].spheres[0].pose.position.x == 2.0
    assert entities["charlie"].spheres[0].color.a == 0.0  # position unknown: not drawn
    [(_, poses)] = client.decoded(POSES_TOPIC)
    assert np.isnan(poses.poses[2].position.x)


def test_a_port_in_use_is_a_clear_error(mission_config: MissionConfig) -> None:
    with LiveView(mission_config, port=0) as first, pytest.raises(LiveViewError, match=rf"127\.0\.0\.1:{first.port}"):
        LiveView(mission_config, port=first.port)


def test_bad_arguments_are_named(mission_config: MissionConfig) -> None:
    with pytest.raises(ValueError, match="port"):
        LiveView(mission_config, port=70000)
    with pytest.raises(ValueError, match="max_rate_hz"):
        LiveView(mission_config, port=0, max_rate_hz=0)


def test_loopback_hosts() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("127.3.2.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("example.org")
