"""``flysafe sim crazyflie``: SITL Crazyflies speaking CRTP over UDP on 127.0.0.1.

``flysafe sim crazyflie --count N [--base-port 19850] [--firmware 2026.08]
[--positioning truth|external] [--battery 0.3] [--downlink-loss 0.1]
[--duration-s S]`` starts N SITL Crazyflies (:mod:`sim.sitl.crazyflie`):
``--firmware`` picks the build imitated (``2026.08``, the default: CRTP
protocol 12, arming on the supervisor port; ``2023.11`` alias ``2024.2``:
protocol 7, a brushed Crazyflie 2.1 that arms itself), ``--positioning
external`` makes every estimate drift until external poses arrive (as a
Crazyflie under motion capture whose poses are not forwarded), ``--battery``
the charge they start with. ``--truth-listen`` / ``--truth-connect``
publish the vehicles' true poses over Zenoh under ``flysafe/sim/truth``
(bodies named as the vehicles, ``cf1``..), for the simulated mocap system
(``python -m mocap.simulated``) to turn into mocap poses: with it a lab
mission file (pose source mocap, poses forwarded) flies against the SITL
as against an arena. Vehicle i binds
127.0.0.1:BASE+i, so cflib's UDP scan (19850..19859) finds the first ten
and any cflib client connects to ``udp://127.0.0.1:BASE+i``. They run on
the wall clock until Ctrl-C (or ``--duration-s``), then print the collision
count of their world and what each link saw. Also runnable as
``python -m gcs.cli_sim_crazyflie sim crazyflie ...``.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs.cli_sitl import (
    add_renamed_flags,
    add_sim_parser,
    count_arg,
    report_sitl_run,
    run_standalone,
    serve_until_stopped,
    sitl_command,
    sitl_world,
    stop_event,
    vector3_arg,
)

log = logging.getLogger("flysafe.sim")

LAB_ARENA_MAX_M = (3.9, 1.8, 2.5)


def add_crazyflie_command(kinds) -> None:
    """Add ``crazyflie`` to the ``flysafe sim`` kinds (the sub-parsers of ``sim``)."""
    from sim.sitl.crazyflie import CRAZYFLIE_BASE_PORT, CURRENT, PROFILES

    crazyflie = kinds.add_parser("crazyflie", help="SITL Crazyflies over CRTP on UDP (cflib's udp:// driver)")
    crazyflie.add_argument("--count", type=count_arg, default=1, help="number of vehicles (default 1)")
    crazyflie.add_argument(
        "--base-port",
        type=int,
        default=CRAZYFLIE_BASE_PORT,
        help=f"UDP port of vehicle 0; vehicle i binds BASE+i (default {CRAZYFLIE_BASE_PORT}, the ports cflib's scan probes)",
    )
    crazyflie.add_argument(
        "--arena-min-m",
        dest="arena_min",
        type=vector3_arg,
        default=(0.0, 0.0, 0.0),
        help="lowest arena corner, world ENU metres (default 0,0,0)",
    )
    crazyflie.add_argument(
        "--arena-max-m",
        dest="arena_max",
        type=vector3_arg,
        default=LAB_ARENA_MAX_M,
        help="highest arena corner (default 3.9,1.8,2.5: the paper's lab)",
    )
    crazyflie.add_argument(
        "--layout", choices=("random", "grid"), default="grid", help="where the vehicles start on the floor (default grid)"
    )
    crazyflie.add_argument(
        "--spacing-m", dest="spacing", type=float, default=0.6, help="least distance between start positions, metres (default 0.6)"
    )
    crazyflie.add_argument("--seed", type=int, default=1, help="seed of the start positions and the pose noise (default 1)")
    crazyflie.add_argument(
        "--noise-m",
        dest="pose_noise",
        type=float,
        default=0.002,
        help="standard deviation of the estimated positions, metres (default 0.002: a Crazyflie under motion capture)",
    )
    crazyflie.add_argument(
        "--battery-capacity-s", type=float, default=420.0, help="hover endurance of a full battery, seconds (default 420: a Crazyflie 2.1)"
    )
    crazyflie.add_argument(
        "--firmware",
        choices=tuple(PROFILES),
        default=CURRENT.release,
        help=f"the firmware build imitated (default {CURRENT.release}: CRTP protocol 12, arming on the supervisor port; 2023.11 or its alias 2024.2: protocol 7, auto-arming brushed Crazyflie 2.1)",
    )
    crazyflie.add_argument(
        "--auto-arm", action="store_true", help="arm without an arming request, whatever the firmware build (a brushed Crazyflie 2.1)"
    )
    crazyflie.add_argument(
        "--protocol-version",
        type=int,
        default=None,
        help="CRTP protocol version reported (default: the firmware build's; 12 and later serve the supervisor port)",
    )
    crazyflie.add_argument(
        "--positioning",
        choices=("truth", "external"),
        default="truth",
        help="truth (default): the estimate is the simulated position; external: it drifts unless external poses (extpos / extpose) arrive, as under motion capture; selecting the Kalman estimator (stabilizer.estimator=2) does the same per vehicle",
    )
    crazyflie.add_argument(
        "--battery", type=_fraction, default=None, help="charge the batteries start with, 0..1 (default 1: full; they drain in flight)"
    )
    crazyflie.add_argument(
        "--downlink-loss",
        type=_loss,
        default=0.0,
        help="fraction of the log packets lost on the way to the client, 0..0.9 (default 0; seeded by --seed)",
    )
    crazyflie.add_argument(
        "--param",
        action="append",
        default=[],
        metavar="GROUP.NAME=VALUE",
        help="set a firmware parameter on every vehicle at boot (repeatable)",
    )
    crazyflie.add_argument(
        "--truth-listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="publish the true poses over Zenoh, listening on ENDPOINT (e.g. tcp/127.0.0.1:7448; repeatable)",
    )
    crazyflie.add_argument(
        "--truth-connect",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="publish the true poses over Zenoh, connecting to ENDPOINT (repeatable)",
    )
    crazyflie.add_argument("--truth-rate-hz", type=float, default=100.0, help="rate of the true poses (default 100)")
    crazyflie.add_argument(
        "--duration-s", dest="duration", type=float, default=None, help="stop after this many seconds (default: run until Ctrl-C)"
    )
    crazyflie.add_argument(
        "--stats-json", dest="stats", type=Path, default=None, metavar="PATH", help="write the link statistics as JSON to this file at exit"
    )
    add_renamed_flags(crazyflie)
    crazyflie.set_defaults(func=sitl_command(run_crazyflie_sitl))


def _fraction(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a fraction within 0..1, got {text}")
    return value


def _loss(text: str) -> float:
    value = _fraction(text)
    if value > 0.9:
        raise argparse.ArgumentTypeError(f"expected a loss within 0..0.9, got {text}")
    return value


async def run_crazyflie_sitl(args: argparse.Namespace, params: dict[str, float]) -> int:
    """Run the SITL Crazyflies on the wall clock until stopped; print what happened."""
    from sim.sitl.crazyflie import CrazyflieSitlFleet, crazyflie_ports, firmware_profile

    world, positions = sitl_world(args, wall_margin_m=0.3)
    fleet = CrazyflieSitlFleet(
        world,
        positions,
        ports=crazyflie_ports(args.count, args.base_port),
        firmware=firmware_profile(args.firmware),
        require_arming=False if args.auto_arm else None,
        protocol_version=args.protocol_version,
        params=params,
        external_positioning=args.positioning == "external",
        battery_fraction=args.battery,
        downlink_loss=args.downlink_loss,
        seed=args.seed,
    )
    truth = _truth_feed(args, world, fleet.vehicle_ids)
    try:
        fleet.start()
    except BaseException:
        _close_truth(truth)
        raise
    stop = stop_event()
    arming = "arming request needed" if fleet.firmware.require_arming else "auto-arming"
    print(
        f"{args.count} SITL Crazyflie(s) on 127.0.0.1, firmware {fleet.firmware_release}, CRTP protocol {fleet.protocol_version}, "
        f"{arming}, positioning {args.positioning} (Ctrl-C to stop):"
    )
    for index in range(args.count):
        east, north, _ = positions[index]
        print(f"  {fleet.vehicle_ids[index]}: {fleet.uri(index)}, starts at ({east:.2f}, {north:.2f})")
    if truth is not None:
        print(
            f"  true poses on Zenoh under flysafe/sim/truth at {args.truth_rate_hz:g} Hz (listen {args.truth_listen or 'none'}, connect {args.truth_connect or 'none'})"
        )
    sys.stdout.flush()
    try:
        stats = await serve_until_stopped(fleet, world, stop, args.duration)
    finally:
        _close_truth(truth)
    return report_sitl_run(
        args, stats,
        lambda vehicle: (
            f"{vehicle.vehicle_id}: {vehicle.packets} packets, {vehicle.setpoints} setpoints (longest gap in a stream "
            f"{vehicle.setpoint_max_gap_s * 1000:.0f} ms), {vehicle.malformed} malformed, {vehicle.unknown_port + vehicle.unknown_command} unknown, "
            f"supervisor {vehicle.supervisor_state}" + (f" ({vehicle.lock_reason})" if vehicle.lock_reason else "")
        ),
    )  # fmt: skip


def _truth_feed(args: argparse.Namespace, world, vehicle_ids: Sequence[str]):
    """The Zenoh session and truth publisher ``--truth-listen`` / ``--truth-connect`` ask for, or ``None``."""
    if not args.truth_listen and not args.truth_connect:
        return None
    from gcs.mission.mocap_poses import TruthFeed
    from mocap.transport import ZenohSettings, open_session

    session = open_session(ZenohSettings(listen=tuple(args.truth_listen), connect=tuple(args.truth_connect)))
    return TruthFeed(world, session, {vehicle_id: vehicle_id for vehicle_id in vehicle_ids}, args.truth_rate_hz), session


def _close_truth(truth) -> None:
    if truth is not None:
        feed, session = truth
        feed.close()
        session.close()


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gcs.cli_sim_crazyflie sim crazyflie ...``: the same as ``flysafe sim crazyflie ...``."""
    return run_standalone(argv, lambda commands: add_crazyflie_command(add_sim_parser(commands)))


if __name__ == "__main__":
    sys.exit(main())
