"""What a console costs the live loop: late ticks with no console, the local UI, or a remote console over Zenoh.

    .venv/bin/python bench/bench_console.py [--sizes 100,1000] [--steps 100] [--modes none,local,remote]

Flies an FFPSO-GRAV search with N simulated vehicles at 10 Hz in real time
(like a real flight) for ``--steps`` steps, once per mode:

- ``none``: no console;
- ``local``: the operator UI in the mission's process (headless, 120 x 40);
- ``publish``: the mission publishes on Zenoh (``console.publish``,
  loopback) with nobody attached: what the publisher alone costs;
- ``remote``: the same, and ``flysafe ui --connect ... --headless`` runs in
  its own process on this machine (its rendering competes for the cores).

Takeoff is kept short (0.6 m, no downdraft waves) and, the vehicles being
simulated, the motors are cut when the search is over instead of landing a
clustered swarm wave by wave: the search is what is measured. Each mission holds its search (paused, no step spent) until its console is
attached, so every step is flown with it. Prints, per run, the search ticks,
the late ticks and the tick times, and for ``remote`` what the publisher sent
and dropped. Late is counted twice: ``late`` as the mission counts it (on its
clock, simulated time paced by the wall clock, so it lags only where a call
blocked the loop) and ``wall late``: search ticks that started more than one
period after their wall-clock due time (the first search tick's start plus
one period per tick), which also catches a loop that falls behind real time.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

from gcs.cli.ui import DEFAULT_CONSOLE_NICE
from gcs.config import MissionConfig
from gcs.console.commands import OperatorCommand
from gcs.events import PhaseChanged
from gcs.mission import Mission, RunSummary
from gcs.outcome import Phase

REPO_ROOT = Path(__file__).resolve().parents[1]
ATTACH_TIMEOUT_S = 60.0


def build(vehicles: int, steps: int, console_endpoint: str | None) -> MissionConfig:
    side_m = max(10.0, 1.25 * vehicles**0.5)
    record = {
        "name": f"console-bench-{vehicles}",
        "seed": 1,
        "arena": {"min_m": [0, 0, 0], "max_m": [side_m, side_m, 6]},
        "vehicles": [{"id": f"v{index}", "driver": "sim"} for index in range(vehicles)],
        "goals": {"positions_m": [[side_m / 4, side_m / 2, 3], [3 * side_m / 4, side_m / 2, 3]], "detection_radius_m": 1e-6},
        "loop": {"rate_hz": 10, "max_steps": steps},
        "takeoff": {"height_m": 0.6, "duration_s": 1.0},
        "safety": {"downdraft": {"enabled": False}},  # one takeoff and one landing wave: the search is what is measured
        "log": {"enabled": False},
    }
    if console_endpoint is not None:
        record["console"] = {"publish": True, "zenoh": {"listen": [console_endpoint]}}
    return MissionConfig.model_validate(record)


def free_endpoint() -> str:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{probe.getsockname()[1]}"


class WallTicks:
    """Wall-clock start of every search tick (from the mission's progress), and how many started late."""

    def __init__(self, mission: Mission) -> None:
        self.period_s = mission.config.period_s
        self.starts_s: list[float] = []
        mission.subscribe_progress(self.on_progress)

    def on_progress(self, progress) -> None:
        self.starts_s.append(time.perf_counter() - progress.tick_duration_s)

    def late(self) -> tuple[int, float]:
        """(late ticks, the most behind in ms)."""
        if not self.starts_s:
            return 0, 0.0
        first = self.starts_s[0]
        behind = [start - (first + index * self.period_s) for index, start in enumerate(self.starts_s)]
        return sum(lag > self.period_s for lag in behind), max(behind) * 1e3


def hold_search_until(mission: Mission, attached) -> None:
    """Pause the search as it starts; resume once ``attached()`` (polled on the loop)."""

    async def release() -> None:
        deadline = time.monotonic() + ATTACH_TIMEOUT_S
        while not attached() and time.monotonic() < deadline:
            await asyncio.sleep(0.05)
        mission.operator(OperatorCommand.resume_search(), "bench")

    def on_event(event) -> None:
        if isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH:
            mission.operator(OperatorCommand.pause_search(), "bench")
            asyncio.get_running_loop().create_task(release())
        elif isinstance(event, PhaseChanged) and event.phase is Phase.LAND:  # simulated: cut the motors, skip the landing waves
            mission.request_emergency_stop()

    mission.bus.subscribe_events(on_event)


async def fly_with_local_ui(mission: Mission) -> RunSummary:
    from gcs.tui.app import OperatorApp  # Textual: only for this mode

    app = OperatorApp.for_mission(mission)
    hold_search_until(mission, lambda: app.is_running)
    app.link.on_end(lambda _end: app.exit())
    await app.run_async(headless=True, size=(120, 40))
    summary = await app.finish()
    assert summary is not None
    return summary


def publisher_line(mission: Mission) -> str:
    assert mission.console is not None
    stats = mission.console.stats()
    return (
        f"  publisher: {stats.samples} samples, {stats.states_sent} states, {stats.events_sent} events sent, "
        f"{stats.events_dropped} dropped, {stats.put_errors} put errors"
    )


async def fly_with_remote_ui(mission: Mission, endpoint: str, nice: int) -> tuple[RunSummary, str]:
    console = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "ui", "--connect", endpoint, "--headless", "--timeout-s", "60", "--nice", str(nice)],
        cwd=REPO_ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        hold_search_until(mission, lambda: mission.console is not None and mission.console.publisher.matched())
        summary = await mission.run()
        line = publisher_line(mission)
    finally:
        if console.poll() is None:
            console.send_signal(signal.SIGTERM)
        try:
            console.wait(10)
        except subprocess.TimeoutExpired:
            console.kill()
    return summary, line


def run_one(vehicles: int, steps: int, mode: str, nice: int) -> None:
    endpoint = free_endpoint() if mode in ("publish", "remote") else None
    mission = Mission(build(vehicles, steps, endpoint), log_path=False)
    wall = WallTicks(mission)
    started = time.perf_counter()
    extra = ""
    if mode == "local":
        summary = asyncio.run(fly_with_local_ui(mission))
    elif mode == "remote":
        assert endpoint is not None
        summary, extra = asyncio.run(fly_with_remote_ui(mission, endpoint, nice))
    else:
        hold_search_until(mission, lambda: True)
        summary = asyncio.run(mission.run())
        if mode == "publish":
            assert mission.console is not None
            extra = publisher_line(mission)
    tick = summary.tick
    wall_s = time.perf_counter() - started
    wall_late, wall_lag_ms = wall.late()
    print(
        f"{vehicles:5d} vehicles  {mode:6s}  {tick.ticks:4d} ticks  late {tick.late_ticks:3d}  wall late {wall_late:3d} "
        f"(at most {wall_lag_ms:6.1f} ms behind)  tick p50 {tick.p50_ms:5.1f}  p99 {tick.p99_ms:5.1f}  max {tick.max_ms:6.1f} ms  "
        f"({summary.outcome.value}, {wall_s:.0f} s wall)",
        flush=True,
    )
    if extra:
        print(extra, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--sizes", default="100,1000", help="comma-separated swarm sizes")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--modes", default="none,local,publish,remote", help="comma-separated: none, local, publish, remote")
    parser.add_argument(
        "--console-nice",
        type=int,
        default=DEFAULT_CONSOLE_NICE,
        help=f"the remote console's flysafe ui --nice (default {DEFAULT_CONSOLE_NICE}, as the command's; 0: the GCS's priority)",
    )
    args = parser.parse_args()
    os.environ.setdefault("PYTHONPATH", str(REPO_ROOT))
    print(
        f"real time, 10 Hz, {args.steps} search steps; cores: {os.cpu_count()}, load average {os.getloadavg()[0]:.1f}"
        f"; remote console at nice {args.console_nice}"
    )
    for vehicles in (int(size) for size in args.sizes.split(",")):
        for mode in args.modes.split(","):
            run_one(vehicles, args.steps, mode, args.console_nice)


if __name__ == "__main__":
    main()
