"""Benchmark: the MAVLink driver flying 10 SITL vehicles over UDP on 127.0.0.1.

The vehicles run in a child process (``python -m gcs.cli_sim sim mavlink``,
PX4's port layout); this process is the GCS: ten MavlinkDrivers on the wall
clock, setpoints streamed at 20 Hz, LOCAL_POSITION_NED asked for at 30 Hz
per vehicle, the mission-like caller at 10 Hz. After takeoff the swarm flies
a slow circle in formation for ``--seconds`` (60 by default), then lands.

Reported:
- per vehicle, the longest gap in its setpoint stream as the vehicle
  received it (and the 99th percentile), from takeoff to landing;
- messages lost each way, from MAVLink sequence numbers;
- the telemetry rate the GCS received;
- the CPU share of this (GCS) process over the flight, and of the SITL process;
- the link health the GCS measured (the states' packet_loss and link_quality,
  averaged over the flight).

Goal: no gap over 100 ms, nothing lost. With ``--drop P`` the SITL loses
each frame with probability P both ways; the goal is then the measured
packet loss within 0.03 of P and the link quality within 0.03 of 1 - P.

    .venv/bin/python bench/bench_mavlink.py [--seconds 60] [--count 10] [--autopilot px4] [--drop 0.2]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import psutil

from drivers.base import DriverContext, VehicleSpec
from drivers.mavlink.driver import MavlinkDriver
from drivers.state import FlightState
from sim.kernel.clock import WallClock
from sim.sitl.mavlink.placement import free_px4_base_port

ROOT = Path(__file__).resolve().parents[1]

GAP_GOAL_S = 0.100
CALLER_RATE_HZ = 10.0
CIRCLE_SPEED_MPS = 0.3
CIRCLE_PERIOD_S = 20.0
HEALTH_TOLERANCE = 0.03


def start_sitl(count: int, autopilot: str, base_port: int, stats_path: Path, drop: float) -> subprocess.Popen:
    command = [
        sys.executable,
        "-m",
        "gcs.cli_sim",
        "sim",
        "mavlink",
        "--count",
        str(count),
        "--autopilot",
        autopilot,
        "--base-port",
        str(base_port),
        "--layout",
        "grid",
        "--spacing",
        "1.5",
        "--stats",
        str(stats_path),
        "--drop",
        str(drop),
    ]
    process = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    header = process.stdout.readline()
    if "SITL vehicle" not in header:
        process.kill()
        raise RuntimeError(f"the SITL did not start: {header.strip()} {process.stdout.read()}")
    for _ in range(count):
        process.stdout.readline()
    return process


async def fly(count: int, base_port: int, seconds: float, drop: float) -> dict:
    clock = WallClock()
    received = {"states": 0}
    context = DriverContext(clock=clock, on_state=lambda state: received.__setitem__("states", received["states"] + 1))
    drivers = [
        MavlinkDriver(
            VehicleSpec(
                f"mav{i + 1}",
                "mavlink",
                f"udpin:127.0.0.1:{base_port + i}",
                {
                    "system_id": i + 1,
                    "stream_rate_hz": 20.0,
                    "telemetry_rate_hz": 30.0,
                    "tlog": False,
                    "command_retries": 10 if drop else 3,
                },
            ),
            context,
        )
        for i in range(count)
    ]
    await asyncio.gather(*(driver.connect(timeout_s=15.0) for driver in drivers))
    await asyncio.gather(*(driver.arm() for driver in drivers))
    await asyncio.gather(*(driver.takeoff(1.0, 2.0) for driver in drivers))
    process = psutil.Process(os.getpid())
    telemetry_before = [driver.telemetry.counts.get("LOCAL_POSITION_NED", 0) for driver in drivers]
    cpu_before = process.cpu_times()
    wall_before = time.perf_counter()
    start_s = clock.now_s()
    step = 0
    losses, qualities = [], []
    omega = 2.0 * math.pi / CIRCLE_PERIOD_S
    while clock.now_s() - start_s < seconds:
        phase = omega * (clock.now_s() - start_s)
        velocity = CIRCLE_SPEED_MPS * np.array([math.cos(phase), math.sin(phase), 0.0])
        await asyncio.gather(*(driver.set_velocity(velocity) for driver in drivers))
        if clock.now_s() - start_s >= 2.0:  # a full health window into the flight
            losses.append([driver.state.packet_loss for driver in drivers])
            qualities.append([driver.state.link_quality for driver in drivers])
        step += 1
        await clock.sleep_until(start_s + step / CALLER_RATE_HZ)
    wall_s = time.perf_counter() - wall_before
    cpu_after = process.cpu_times()
    telemetry_rates = [
        (driver.telemetry.counts.get("LOCAL_POSITION_NED", 0) - before) / wall_s
        for driver, before in zip(drivers, telemetry_before, strict=True)
    ]
    cpu_share = ((cpu_after.user - cpu_before.user) + (cpu_after.system - cpu_before.system)) / wall_s
    await asyncio.gather(*(driver.land() for driver in drivers))
    deadline_s = clock.now_s() + 20.0
    while clock.now_s() < deadline_s and any(driver.state.flight_state is not FlightState.LANDED for driver in drivers):
        await clock.sleep(0.2)
    lost_to_gcs = [driver.link.stats.lost for driver in drivers]
    rejected_at_gcs = [driver.link.stats.rejected for driver in drivers]
    setpoints_sent = [driver.setpoints_sent for driver in drivers]
    for driver in drivers:
        await driver.close()
    return {
        "flight_s": wall_s,
        "cpu_share": cpu_share,
        "telemetry_hz": telemetry_rates,
        "lost_to_gcs": lost_to_gcs,
        "rejected_at_gcs": rejected_at_gcs,
        "setpoints_sent": setpoints_sent,
        "states": received["states"],
        "packet_loss": float(np.mean(losses)) if losses else math.nan,
        "link_quality": float(np.mean(qualities)) if qualities else math.nan,
    }


def report(gcs: dict, sitl: dict, sitl_cpu_share: float, drop: float) -> bool:
    vehicles = sitl["vehicles"]
    print(
        f"MAVLink benchmark: {len(vehicles)} {sitl['autopilot']} SITL vehicles over UDP on 127.0.0.1, {gcs['flight_s']:.1f} s of formation flight"
    )
    print("vehicle  setpoints  longest gap  p99 gap  lost GCS->vehicle  lost vehicle->GCS  telemetry")
    for index, vehicle in enumerate(vehicles):
        print(
            f"{vehicle['vehicle_id']:<8} {vehicle['setpoints']:>9}  {vehicle['setpoint_max_gap_s'] * 1000:>8.1f} ms  {vehicle['setpoint_p99_gap_s'] * 1000:>4.1f} ms"
            f"  {vehicle['messages_lost']:>17}  {gcs['lost_to_gcs'][index]:>17}  {gcs['telemetry_hz'][index]:>6.1f} Hz"
        )
    longest_gap_s = max(vehicle["setpoint_max_gap_s"] for vehicle in vehicles)
    lost = sum(vehicle["messages_lost"] for vehicle in vehicles) + sum(gcs["lost_to_gcs"])
    rejected = sum(vehicle["malformed"] + vehicle["truncated"] + vehicle["bad_signature"] for vehicle in vehicles) + sum(
        gcs["rejected_at_gcs"]
    )
    print(
        f"longest setpoint gap {longest_gap_s * 1000:.1f} ms (goal <= {GAP_GOAL_S * 1000:.0f} ms); messages lost {lost}; frames rejected {rejected}; collisions {sitl['collisions']}"
    )
    print(
        f"CPU: GCS process {gcs['cpu_share'] * 100:.1f} % of one core ({gcs['cpu_share'] * 100 / len(vehicles):.2f} % per vehicle); SITL process {sitl_cpu_share * 100:.1f} %"
    )
    print(
        f"link health measured by the GCS: packet loss {gcs['packet_loss']:.3f}, link quality {gcs['link_quality']:.3f} (frames dropped by the SITL: {drop:g})"
    )
    if drop:
        met = abs(gcs["packet_loss"] - drop) <= HEALTH_TOLERANCE and abs(gcs["link_quality"] - (1.0 - drop)) <= HEALTH_TOLERANCE
    else:
        met = longest_gap_s <= GAP_GOAL_S and lost == 0
    print("goal met" if met else "goal NOT met")
    return met


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="flight time in formation, seconds (default 60)")
    parser.add_argument("--count", type=int, default=10, help="number of vehicles (default 10)")
    parser.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    parser.add_argument("--drop", type=float, default=0.0, help="probability the SITL loses each frame, both ways (default 0)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    base_port = free_px4_base_port(args.count)
    with tempfile.TemporaryDirectory() as folder:
        stats_path = Path(folder) / "sitl-stats.json"
        sitl = start_sitl(args.count, args.autopilot, base_port, stats_path, args.drop)
        sitl_process = psutil.Process(sitl.pid)
        try:
            sitl_cpu_before = sitl_process.cpu_times()
            wall_before = time.perf_counter()
            gcs = asyncio.run(fly(args.count, base_port, args.seconds, args.drop))
            sitl_cpu_after = sitl_process.cpu_times()
            sitl_cpu_share = ((sitl_cpu_after.user - sitl_cpu_before.user) + (sitl_cpu_after.system - sitl_cpu_before.system)) / (
                time.perf_counter() - wall_before
            )
        finally:
            sitl.send_signal(signal.SIGINT)
            try:
                sitl.wait(timeout=10.0)
            except subprocess.TimeoutExpired:
                sitl.kill()
        sitl_stats = json.loads(stats_path.read_text())
    return 0 if report(gcs, sitl_stats, sitl_cpu_share, args.drop) else 1


if __name__ == "__main__":
    sys.exit(main())
