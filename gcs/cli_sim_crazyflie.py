"""``flysafe sim crazyflie``: SITL Crazyflies speaking CRTP over UDP on 127.0.0.1.

``flysafe sim crazyflie --count N [--base-port 19850] [--duration S]``
starts N SITL Crazyflies (:mod:`sim.crazyflie_sitl`): vehicle i binds
127.0.0.1:BASE+i, so cflib's UDP scan (19850..19859) finds the first ten
and any cflib client connects to ``udp://127.0.0.1:BASE+i``. They run on
the wall clock until Ctrl-C (or ``--duration``), then print the collision
count of their world and what each link saw. Also runnable as
``python -m gcs.cli_sim_crazyflie sim crazyflie ...``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs.cli_sim import (
    EXIT_BAD_INPUT,
    EXIT_OK,
    _count,
    _parse_params,
    _vector3,
    serve_until_stopped,
    stop_event,
)

log = logging.getLogger("flysafe.sim")

LAB_ARENA_MAX_M = (3.9, 1.8, 2.5)


def add_crazyflie_command(kinds) -> None:
    """Add ``crazyflie`` to the ``flysafe sim`` kinds (the sub-parsers of ``sim``)."""
    from sim.crazyflie_sitl import CRAZYFLIE_BASE_PORT, PROTOCOL_VERSION

    crazyflie = kinds.add_parser("crazyflie", help="SITL Crazyflies over CRTP on UDP (cflib's udp:// driver)")
    crazyflie.add_argument("--count", type=_count, default=1, help="number of vehicles (default 1)")
    crazyflie.add_argument("--base-port", type=int, default=CRAZYFLIE_BASE_PORT, help=f"UDP port of vehicle 0; vehicle i binds BASE+i (default {CRAZYFLIE_BASE_PORT}, the ports cflib's scan probes)")
    crazyflie.add_argument("--arena-min", type=_vector3, default=(0.0, 0.0, 0.0), help="lowest arena corner, world ENU metres (default 0,0,0)")
    crazyflie.add_argument("--arena-max", type=_vector3, default=LAB_ARENA_MAX_M, help="highest arena corner (default 3.9,1.8,2.5: the paper's lab)")
    crazyflie.add_argument("--layout", choices=("random", "grid"), default="grid", help="where the vehicles start on the floor (default grid)")
    crazyflie.add_argument("--spacing", type=float, default=0.6, help="least distance between start positions, metres (default 0.6)")
    crazyflie.add_argument("--seed", type=int, default=1, help="seed of the start positions and the pose noise (default 1)")
    crazyflie.add_argument("--pose-noise", type=float, default=0.002, help="standard deviation of the estimated positions, metres (default 0.002: a Crazyflie under motion capture)")
    crazyflie.add_argument("--battery-capacity-s", type=float, default=420.0, help="hover endurance of a full battery, seconds (default 420: a Crazyflie 2.1)")
    crazyflie.add_argument("--auto-arm", action="store_true", help="arm without an arming request (a brushed Crazyflie 2.1's firmware); by default motors need one")
    crazyflie.add_argument("--protocol-version", type=int, default=PROTOCOL_VERSION, help=f"CRTP protocol version reported (default {PROTOCOL_VERSION}: firmware 2024.2; 12 and later serve the supervisor port)")
    crazyflie.add_argument("--param", action="append", default=[], metavar="GROUP.NAME=VALUE", help="set a firmware parameter on every vehicle at boot (repeatable)")
    crazyflie.add_argument("--duration", type=float, default=None, help="stop after this many seconds (default: run until Ctrl-C)")
    crazyflie.add_argument("--stats", type=Path, default=None, help="write the link statistics as JSON to this file at exit")
    crazyflie.set_defaults(func=_cmd_sim_crazyflie)


def _cmd_sim_crazyflie(args: argparse.Namespace) -> int:
    from sim.errors import SimError

    try:
        params = _parse_params(args.param)
        return asyncio.run(run_crazyflie_sitl(args, params))
    except (SimError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT


async def run_crazyflie_sitl(args: argparse.Namespace, params: dict[str, float]) -> int:
    """Run the SITL Crazyflies on the wall clock until stopped; print what happened."""
    import numpy as np

    from sim.clock import WallClock
    from sim.crazyflie_sitl import FIRMWARE_RELEASE, CrazyflieSitlFleet, crazyflie_ports
    from sim.placement import grid_positions, random_floor_positions
    from sim.world import SimWorld

    rng = np.random.default_rng(args.seed)
    placement_rng, world_rng = rng.spawn(2)
    clock = WallClock()
    world = SimWorld(clock, args.arena_min, args.arena_max, rng=world_rng, pose_noise_m=args.pose_noise, battery_capacity_s=args.battery_capacity_s)
    if args.layout == "grid":
        positions = grid_positions(args.count, world.arena_min_m, world.arena_max_m, args.spacing)
    else:
        positions = random_floor_positions(args.count, world.arena_min_m, world.arena_max_m, args.spacing, 0.3, placement_rng)
    fleet = CrazyflieSitlFleet(
        world, positions, ports=crazyflie_ports(args.count, args.base_port), require_arming=not args.auto_arm,
        protocol_version=args.protocol_version, params=params,
    )
    fleet.start()
    stop = stop_event()
    print(f"{args.count} SITL Crazyflie(s) on 127.0.0.1, firmware {FIRMWARE_RELEASE}, CRTP protocol {args.protocol_version} (Ctrl-C to stop):")
    for index in range(args.count):
        east, north, _ = positions[index]
        print(f"  {fleet.vehicle_ids[index]}: {fleet.uri(index)}, starts at ({east:.2f}, {north:.2f})")
    sys.stdout.flush()
    stats = await serve_until_stopped(fleet, world, stop, args.duration)
    print(f"collisions: {stats.collisions}")
    for vehicle in stats.vehicles:
        print(
            f"  {vehicle.vehicle_id}: {vehicle.packets} packets, {vehicle.setpoints} setpoints (longest gap in a stream "
            f"{vehicle.setpoint_max_gap_s * 1000:.0f} ms), {vehicle.malformed} malformed, {vehicle.unknown_port + vehicle.unknown_command} unknown, "
            f"supervisor {vehicle.supervisor_state}" + (f" ({vehicle.lock_reason})" if vehicle.lock_reason else "")
        )
    if args.stats is not None:
        args.stats.write_text(json.dumps(stats.to_record(), indent=2))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gcs.cli_sim_crazyflie sim crazyflie ...`` (``flysafe sim crazyflie ...`` once wired)."""
    parser = argparse.ArgumentParser(prog="flysafe")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more logging (-v info, -vv debug)")
    commands = parser.add_subparsers(dest="command", required=True)
    sim = commands.add_parser("sim", help="simulated vehicles speaking real protocols on 127.0.0.1")
    add_crazyflie_command(sim.add_subparsers(dest="sim", required=True))
    args = parser.parse_args(argv)
    logging.basicConfig(level=max(logging.DEBUG, logging.WARNING - 10 * args.verbose), format="%(asctime)s %(levelname)-7s %(name)s: %(message)s")
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
