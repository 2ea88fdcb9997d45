"""What Foxglove costs the mission: the log's scene channels, and the live view with a client attached.

    .venv/bin/python bench/bench_foxglove.py [--sizes 10,100] [--steps 60] [--log-sizes 10,100,1000]

1. The flight log: median time of ``FlightLogWriter.write_tick`` per tick with
   and without the Foxglove channels (scene, poses, metrics), and the SDK's own
   object-by-object encoding of the same scene for comparison.
2. The live loop: the same real-time mission (10 Hz, N simulated vehicles, no
   log) flown without and with ``--foxglove``; with it, a Foxglove WebSocket
   client (in a thread of this process, subscribed to every channel) receives
   the stream. Prints tick times, late ticks and the frames the client got.
Ratios are of figures measured in this one run.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import websockets
from foxglove.messages import Color, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Vector3

from gcs.config import MissionConfig
from gcs.foxglove.live import LiveView
from gcs.log.records import TickRecord
from gcs.log.writer import FlightLogWriter
from gcs.mission import Mission


def build(vehicles: int, steps: int) -> MissionConfig:
    side_m = max(10.0, 1.25 * vehicles**0.5)
    return MissionConfig.model_validate(
        {
            "name": f"foxglove-{vehicles}",
            "seed": 1,
            "arena": {"min_m": [0, 0, 0], "max_m": [side_m, side_m, 6]},
            "vehicles": [{"id": f"v{index}", "driver": "sim"} for index in range(vehicles)],
            "goals": {"positions_m": [[side_m / 4, side_m / 2, 3], [3 * side_m / 4, side_m / 2, 3]]},
            "loop": {"rate_hz": 10, "max_steps": steps},
            "log": {"enabled": False},
        }
    )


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
    """The vehicles' entities built object by object through the SDK (what the patched records replace)."""
    entities = []
    for vehicle_id, position in zip(record.vehicle_ids, record.positions_m.tolist(), strict=True):
        pose = Pose(position=Vector3(x=position[0], y=position[1], z=position[2]), orientation=Quaternion(w=1.0))
        entities.append(
            SceneEntity(
                frame_id="world",
                id=vehicle_id,
                spheres=[SpherePrimitive(pose=pose, size=Vector3(x=0.12, y=0.12, z=0.12), color=Color(r=0.2, g=0.6, b=1.0, a=1.0))],
                texts=[TextPrimitive(pose=pose, billboard=True, font_size=14.0, scale_invariant=True, text=vehicle_id)],
            )
        )
    return SceneUpdate(entities=entities).encode()


def median_ms(call, records: list[TickRecord]) -> float:
    times = []
    for record in records:
        started = time.perf_counter()
        call(record)
        times.append(time.perf_counter() - started)
    return 1e3 * statistics.median(times[1:])


def log_costs(sizes: list[int], ticks: int = 41) -> None:
    print("flight log: median write_tick per tick (the JSON tick alone, and with the Foxglove channels)")
    print(f"{'N':>6} {'JSON only':>11} {'+ Foxglove':>11} {'Foxglove':>10} {'SDK objects':>12} {'bytes/tick':>11}")
    rng = np.random.default_rng(1)
    with tempfile.TemporaryDirectory() as folder:
        for count in sizes:
            config = build(count, 10)
            records = [random_tick(config, step, rng) for step in range(ticks)]
            figures = {}
            for foxglove in (False, True):
                with FlightLogWriter(Path(folder) / f"{count}-{foxglove}.mcap", config, foxglove=foxglove) as writer:
                    figures[foxglove] = median_ms(writer.write_tick, records)
            sdk_ms = median_ms(sdk_scene, records)
            with FlightLogWriter(Path(folder) / "size.mcap", config) as writer:
                encoded = writer._foxglove.encode(records[0]) if writer._foxglove else None
            size = len(encoded.scene) + len(encoded.poses) + len(encoded.metrics) if encoded else 0
            extra = figures[True] - figures[False]
            print(f"{count:>6} {figures[False]:>8.3f} ms {figures[True]:>8.3f} ms {extra:>7.3f} ms {sdk_ms:>9.3f} ms {size:>11}")


class ClientThread(threading.Thread):
    """A Foxglove WebSocket client on its own event loop: subscribes to everything, counts frames."""

    def __init__(self, url: str) -> None:
        super().__init__(name="foxglove-bench-client", daemon=True)
        self.url = url
        self.frames = 0
        self.bytes = 0
        self.ready = threading.Event()
        self.stop = threading.Event()

    def run(self) -> None:
        asyncio.run(self._main())

    async def _main(self) -> None:
        async with websockets.connect(self.url, subprotocols=["foxglove.sdk.v1"], max_size=None) as socket:
            channels: list[dict] = []
            while len(channels) < 3:
                message = json.loads(await socket.recv())
                if message["op"] == "advertise":
                    channels.extend(message["channels"])
            subscriptions = [{"id": number, "channelId": channel["id"]} for number, channel in enumerate(channels, start=1)]
            await socket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))
            await asyncio.sleep(0.2)
            self.ready.set()
            while not self.stop.is_set():
                try:
                    frame = await asyncio.wait_for(socket.recv(), 0.2)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes):
                    self.frames += 1
                    self.bytes += len(frame)


def fly(count: int, steps: int, live: bool) -> str:
    config = build(count, steps)
    mission = Mission(config, log_path=False)
    client = None
    view = None
    if live:
        view = LiveView(config, port=0)
        view.attach(mission)
        client = ClientThread(view.url)
        client.start()
        client.ready.wait(5.0)
    started = time.perf_counter()
    try:
        summary = asyncio.run(mission.run())
    finally:
        if client is not None:
            client.stop.set()
            client.join(2.0)
        if view is not None:
            view.close()
    tick = summary.tick
    text = (
        f"{count:>6} {'on' if live else 'off':>9} {tick.ticks:>6} {tick.p50_ms:>7.2f} {tick.p95_ms:>7.2f} {tick.max_ms:>7.2f} "
        f"{tick.late_ticks:>5} {time.perf_counter() - started:>7.1f}"
    )
    if client is not None and view is not None:
        stats = view.stats()
        text += f"  frames to client {client.frames // 3}, {client.bytes / max(client.frames // 3, 1) / 1e3:.1f} kB each, view errors {stats.errors}"
    return text


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="10,100", help="swarm sizes of the live-loop runs")
    parser.add_argument("--log-sizes", default="10,100,1000", help="swarm sizes of the log cost")
    parser.add_argument("--steps", type=int, default=60, help="search steps per live-loop run (10 Hz, real time)")
    args = parser.parse_args()
    log_costs([int(size) for size in args.log_sizes.split(",") if size])
    print()
    print("live loop, real time at 10 Hz, search ticks (ms); late = ticks started over one period behind")
    print(f"{'N':>6} {'foxglove':>9} {'ticks':>6} {'p50':>7} {'p95':>7} {'max':>7} {'late':>5} {'wall s':>7}")
    for count in [int(size) for size in args.sizes.split(",") if size]:
        for live in (False, True):
            print(fly(count, args.steps, live), flush=True)


if __name__ == "__main__":
    main()
