"""Mocap poses through the bridge path into the hub, over loopback Zenoh.

    .venv/bin/python bench/bench_mocap.py [--seconds 30] [--bodies 100] [--rate-hz 120]
        [--stamp publish] [--layout both|per-body|frame]

A bridge process (``python -m mocap.bridge --system mock``) publishes
``--bodies`` rigid bodies at ``--rate-hz`` to this process, which runs the
GCS side: a Zenoh subscriber handing samples to a :class:`mocap.hub.MocapHub`
on an asyncio loop. ``--layout`` picks the key layout: one sample per body
(``<prefix>/<body>``, the default layout), one sample per frame
(``<prefix>/_frame/<source>``, the bridge's ``--frame-batch``), or both,
one after the other. Printed for each:

- poses sent (bridge count), received and accepted by the hub, lost
  (sent - received);
- latency from publish (``--stamp publish``: each pose stamped just before
  it is put; ``frame``: the frame's time) to the hub accepting it on the loop
  (median, p99 from a 2 % log histogram, max), after ``--warmup-s``;
- CPU share of this (subscriber) process and of the bridge process while
  poses flow, as a percentage of one core and of the machine.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import psutil

from mocap.hub import MocapHub
from mocap.service import MocapLink
from mocap.transport import ZenohSettings
from sim.kernel.clock import WallClock

REPO_ROOT = Path(__file__).resolve().parents[1]


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="publishing time (default 30)")
    parser.add_argument("--bodies", type=int, default=100, help="rigid bodies (default 100)")
    parser.add_argument("--rate-hz", type=float, default=120.0, help="frames per second (default 120)")
    parser.add_argument("--warmup-s", type=float, default=1.0, help="latency ignored for this long after the first pose")
    parser.add_argument("--stamp", choices=("publish", "frame"), default="publish", help="what the latency is measured from")
    parser.add_argument("--layout", choices=("both", "per-body", "frame"), default="both", help="key layout(s) to measure")
    args = parser.parse_args(argv)
    if args.seconds <= 0 or args.bodies < 1 or args.rate_hz <= 0 or args.warmup_s < 0:
        parser.error("--seconds, --bodies and --rate-hz must be positive, --warmup-s >= 0")
    if args.warmup_s >= args.seconds:
        parser.error("--warmup-s must be shorter than --seconds")
    return args


def cpu_s(process: psutil.Process) -> float:
    times = process.cpu_times()
    return times.user + times.system


async def run(args: argparse.Namespace, frame_batch: bool) -> int:
    bodies = [f"b{i:03d}" for i in range(args.bodies)]
    hub = MocapHub(WallClock(), bodies={b: b for b in bodies})
    me = psutil.Process()
    first_pose: dict[str, float] = {}

    def on_accepted(_poses: object) -> None:
        if not first_pose:
            first_pose["wall_s"] = time.monotonic()
            first_pose["cpu_s"] = cpu_s(me)

    hub.add_listener(on_accepted)
    with tempfile.TemporaryDirectory() as scratch:
        stats_path = Path(scratch) / "bridge.json"
        async with MocapLink(hub, ZenohSettings(adminspace=True)) as link:
            endpoint = link.endpoints()[0]
            bridge = subprocess.Popen(
                [
                    sys.executable, "-m", "mocap.bridge",
                    "--system", "mock",
                    "--bodies", ",".join(bodies),
                    "--rate-hz", str(args.rate_hz),
                    "--duration-s", str(args.seconds),
                    "--connect", endpoint,
                    "--wait-subscribers-s", "30",
                    "--stamp", args.stamp,
                    "--stats-json", str(stats_path),
                ] + (["--frame-batch"] if frame_batch else []),
                cwd=REPO_ROOT,
            )  # fmt: skip
            child = psutil.Process(bridge.pid)
            warmup_done = False
            child_cpu_s = 0.0
            child_cpu_at_first_s: float | None = None
            while bridge.poll() is None:
                await asyncio.sleep(0.05)
                with contextlib.suppress(psutil.Error):
                    child_cpu_s = cpu_s(child)
                if first_pose and child_cpu_at_first_s is None:
                    child_cpu_at_first_s = child_cpu_s
                if not warmup_done and first_pose and time.monotonic() - first_pose["wall_s"] >= args.warmup_s:
                    hub.reset_latency()
                    warmup_done = True
            end_wall_s, end_cpu_s = time.monotonic(), cpu_s(me)
            if bridge.returncode != 0 or not stats_path.exists():
                print(f"bridge failed with exit code {bridge.returncode}", file=sys.stderr)
                return 1
            sent = json.loads(stats_path.read_text())["published"]
            deadline = time.monotonic() + 10.0
            while hub.received < sent and time.monotonic() < deadline:
                await asyncio.sleep(0.01)

    if not first_pose:
        print("no pose arrived", file=sys.stderr)
        return 1
    stats = hub.stats()
    flowing_s = end_wall_s - first_pose["wall_s"]
    gcs_core_pct = 100.0 * (end_cpu_s - first_pose["cpu_s"]) / flowing_s
    bridge_core_pct = 100.0 * (child_cpu_s - (child_cpu_at_first_s or 0.0)) / flowing_s
    cores = os.cpu_count() or 1
    rates = [b.rate_hz for b in stats.bodies if b.accepted > 1]
    lost = sent - stats.received
    layout = "one sample per frame" if frame_batch else "one sample per body"
    print(f"mocap bench: {args.bodies} bodies at {args.rate_hz:g} Hz for {args.seconds:g} s, {layout}, latency from {args.stamp}")
    print(f"  poses sent       {sent}")
    print(f"  poses received   {stats.received}  (accepted {stats.accepted}, rejected {stats.rejected_total})")
    print(f"  poses lost       {lost}  ({100.0 * lost / max(sent, 1):.3f} %)")
    print(f"  sequence gaps    {sum(b.lost for b in stats.bodies)}")
    print(
        f"  latency to hub   median {stats.latency_p50_s * 1e3:.3f} ms, p99 {stats.latency_p99_s * 1e3:.3f} ms,"
        f" max {stats.latency_max_s * 1e3:.3f} ms"
    )
    print(f"  per-body rate    mean {sum(rates) / max(len(rates), 1):.1f} Hz")
    print(f"  GCS process CPU  {gcs_core_pct:.1f} % of one core ({gcs_core_pct / cores:.1f} % of {cores} cores)")
    print(f"  bridge CPU       {bridge_core_pct:.1f} % of one core")
    print(f"  goals            nothing lost: {'yes' if lost == 0 else 'no'}; p99 < 2 ms: {'yes' if stats.latency_p99_s < 2e-3 else 'no'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    layouts = {"both": (False, True), "per-body": (False,), "frame": (True,)}[args.layout]
    for frame_batch in layouts:
        code = asyncio.run(run(args, frame_batch))
        if code != 0:
            return code
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
