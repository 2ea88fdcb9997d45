"""What Foxglove costs the mission: the log's scene channels, and the live view with a client attached.

    .venv/bin/python bench/bench_foxglove.py [--sizes 10,100] [--steps 60] [--log-sizes 10,100,1000]

1. The flight log: median time of ``FlightLogWriter.write_tick`` per tick with
   and without the Foxglove channels (scene, poses, metrics), and the SDK's own
   object-by-object encoding of the same scene for comparison.
2. The live loop: the same real-time mission (10 Hz, N simulated vehicles, no
   log) flown without and with ``--foxglove``; with it, a Foxglove WebSocket
   client in another process (this script with ``--client URL``, subscribed to
   every channel, as the Foxglove app would be) receives the stream. Prints
   tick times, late ticks and the frames the client got.
Ratios are of figures measured in this one run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import websockets
from bench_live_loop import build as live_loop_mission  # bench/ is the script's own folder, first on sys.path
from foxglove.messages import Color, CylinderPrimitive, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Vector3

from gcs.config import MissionConfig
from gcs.foxglove.live import LiveView
from gcs.foxglove.ticks import TickEncoder
from gcs.foxglove.topics import SCENE_TOPIC
from gcs.log.records import TickRecord
from gcs.log.writer import FlightLogWriter
from gcs.mission import Mission


def build(vehicles: int, steps: int) -> MissionConfig:
    return live_loop_mission(vehicles, steps, name="foxglove")


def random_tick(config: MissionConfig, step: int, rng: np.random.Generator) -> TickRecord:
    count = len(config.vehicles)
    high = np.array(config.arena.max_m)
    return TickRecord(
        time_s=0.1 * step,
        step=step,
        phase="search",
        goal_index=0,
        vehicle_ids=tuple(vehicle.id for vehicle in config.vehicles),
        positions_m=rng.uniform(0.0, 1.0, (count, 3)) * high,
        velocities_mps=rng.normal(size=(count, 3)),
        setpoints_desired_mps=rng.normal(size=(count, 3)),
        setpoints_filtered_mps=rng.normal(size=(count, 3)),
        commands=rng.integers(0, 4, count),
        fitness=-rng.uniform(0.0, 5.0, count),
        personal_best_positions_m=rng.uniform(0.0, 1.0, (count, 3)) * high,
        personal_best_fitness=-rng.uniform(0.0, 5.0, count),
        global_best_position_m=rng.uniform(0.0, 1.0, 3) * high,
        global_best_fitness=-1.0,
        tick_duration_s=0.001,
    )


def sdk_scene(record: TickRecord) -> bytes:
    """The vehicles' entities (sphere, label, downdraft column) built object by object through the SDK."""
    entities = []
    for vehicle_id, position in zip(record.vehicle_ids, record.positions_m.tolist(), strict=True):
        x, y, z = position
        pose = Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(w=1.0))
        column = Pose(position=Vector3(x=x, y=y, z=z - 0.5), orientation=Quaternion(w=1.0))
        entities.append(
            SceneEntity(
                frame_id="world",
                id=vehicle_id,
                spheres=[SpherePrimitive(pose=pose, size=Vector3(x=0.12, y=0.12, z=0.12), color=Color(r=0.2, g=0.6, b=1.0, a=1.0))],
                cylinders=[
                    CylinderPrimitive(
                        pose=column, size=Vector3(x=0.6, y=0.6, z=1.0), bottom_scale=1.0, top_scale=1.0, color=Color(r=1.0, g=0.55, a=0.18)
                    )
                ],
                texts=[TextPrimitive(pose=pose, billboard=True, font_size=14.0, scale_invariant=True, text=vehicle_id)],
            )
        )
    return SceneUpdate(entities=entities).encode()


def timed_ms(call, record: TickRecord) -> float:
    started = time.perf_counter()
    call(record)
    return 1e3 * (time.perf_counter() - started)


def log_costs(sizes: list[int], ticks: int = 61) -> None:
    """Per size: the same ticks through every candidate, interleaved tick by tick (the machine's drift hits all alike)."""
    print(
        "flight log, median per tick: write_tick without and with the Foxglove channels; the scene encoded patched and through SDK objects"
    )
    print(f"{'N':>6} {'JSON only':>11} {'+ Foxglove':>11} {'difference':>11} {'scene':>10} {'SDK scene':>10} {'bytes/tick':>11}")
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as folder:
        for count in sizes:
            config = build(count, 10)
            records = [random_tick(config, step, rng) for step in range(ticks)]
            encoder = TickEncoder(config)
            times: dict[str, list[float]] = {"plain": [], "foxglove": [], "scene": [], "sdk": []}
            with (
                FlightLogWriter(Path(folder) / f"{count}-plain.mcap", config, foxglove=False) as plain,
                FlightLogWriter(Path(folder) / f"{count}-foxglove.mcap", config) as with_foxglove,
            ):
                for record in records:
                    times["plain"].append(timed_ms(plain.write_tick, record))
                    times["foxglove"].append(timed_ms(with_foxglove.write_tick, record))
                    times["scene"].append(timed_ms(encoder.scene.encode_tick, record))
                    times["sdk"].append(timed_ms(sdk_scene, record))
            medians = {name: statistics.median(values[1:]) for name, values in times.items()}  # the first tick warms up
            messages = encoder.encode(records[0])
            size = len(messages.scene) + len(messages.poses) + len(messages.metrics)
            print(
                f"{count:>6} {medians['plain']:>8.3f} ms {medians['foxglove']:>8.3f} ms {medians['foxglove'] - medians['plain']:>8.3f} ms "
                f"{medians['scene']:>7.3f} ms {medians['sdk']:>7.3f} ms {size:>11}"
            )


async def client(url: str) -> None:
    """The client process: subscribe to every channel, count message frames until the server goes, print the counts."""
    scenes = size = 0
    async with websockets.connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None) as socket:
        channels: list[dict] = []
        while len(channels) < 4:
            message = json.loads(await socket.recv())
            if message["op"] == "advertise":
                channels.extend(message["channels"])
        subscriptions = [{"id": number, "channelId": channel["id"]} for number, channel in enumerate(channels, start=1)]
        scene_subscription = next(number for number, channel in enumerate(channels, start=1) if channel["topic"] == SCENE_TOPIC)
        await socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
        print("subscribed", flush=True)
        try:
            async for frame in socket:
                if isinstance(frame, bytes):
                    size += len(frame)
                    scenes += int.from_bytes(frame[1:5], "little") == scene_subscription
        except websockets.ConnectionClosed:
            pass
    print(json.dumps({"frames": scenes, "bytes": size}), flush=True)


def fly(count: int, steps: int, live: bool) -> str:
    config = build(count, steps)
    mission = Mission(config, log_path=False)
    process = None
    view = None
    if live:
        view = LiveView(config, port=0)
        view.attach(mission)
        process = subprocess.Popen([sys.executable, __file__, "--client", view.url], stdout=subprocess.PIPE, text=True)
        assert process.stdout is not None
        if process.stdout.readline().strip() != "subscribed":
            raise RuntimeError("the client process did not subscribe")
        time.sleep(0.2)
    started = time.perf_counter()
    try:
        summary = asyncio.run(mission.run())
    finally:
        if view is not None:
            view.close()
    received = {"frames": 0, "bytes": 0}
    if process is not None:
        output, _ = process.communicate(timeout=10)
        received = json.loads(output.strip().splitlines()[-1])
    tick = summary.tick
    text = (
        f"{count:>6} {'on' if live else 'off':>9} {tick.ticks:>6} {tick.p50_ms:>7.2f} {tick.p95_ms:>7.2f} {tick.max_ms:>7.2f} "
        f"{tick.late_ticks:>5} {time.perf_counter() - started:>7.1f}"
    )
    if view is not None:
        stats = view.stats()
        frames = received["frames"]  # scene messages; each comes with its poses and metrics
        text += (
            f"  {frames} frames to the client, {received['bytes'] / max(frames, 1) / 1e3:.1f} kB each, "
            f"view thread CPU {1e3 * stats.cpu_s / max(stats.frames_sent, 1):.2f} ms a frame, {stats.errors} view errors"
        )
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,100", help="swarm sizes of the live-loop runs")
    parser.add_argument("--log-sizes", default="10,100,1000", help="swarm sizes of the log cost")
    parser.add_argument("--steps", type=int, default=60, help="search steps per live-loop run (10 Hz, real time)")
    parser.add_argument("--client", metavar="URL", help=argparse.SUPPRESS)  # the client process of a live-loop run
    args = parser.parse_args()
    if args.client:
        asyncio.run(client(args.client))
        return
    log_costs([int(size) for size in args.log_sizes.split(",") if size])
    print()
    print("live loop, real time at 10 Hz, search ticks (ms); late = ticks started over one period behind")
    print(f"{'N':>6} {'foxglove':>9} {'ticks':>6} {'p50':>7} {'p95':>7} {'max':>7} {'late':>5} {'wall s':>7}")
    for count in [int(size) for size in args.sizes.split(",") if size]:
        for live in (False, True):
            print(fly(count, args.steps, live), flush=True)


if __name__ == "__main__":
    main()
