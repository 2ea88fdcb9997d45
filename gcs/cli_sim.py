"""``flysafe sim``: simulated vehicles that speak real protocols on 127.0.0.1.

``flysafe sim mavlink --count N --autopilot px4|ardupilot [--base-port P]``
starts N SITL vehicles (:mod:`sim.sitl.mavlink`) laid out as PX4's SITL
instances are: vehicle i binds 127.0.0.1:P+40+i and sends to 127.0.0.1:P+i
(P = 14540 by default, so any MAVLink client listening on 14540+i finds
it). With ``--transport tcp`` each vehicle is a TCP server as ArduPilot's
SITL serves SERIAL0: vehicle i on 127.0.0.1:P+10*i (P = 5760 by default);
with ``--transport serial`` each is a pseudo-terminal whose device path it
prints, opened by a GCS as a serial port. It runs until Ctrl-C (or
``--duration-s``), then prints the collision count of its world, which the
GCS cannot know for vehicles it does not simulate itself. Also runnable as
``python -m gcs.cli_sim sim mavlink ...``.

For trying the GCS's link and battery handling: ``--battery 0.3`` (or one
charge per vehicle, ``--battery 1,0.3``) starts the vehicles with part-used
batteries, ``--battery-cells 4`` gives them 4S packs, ``--drop 0.2`` loses
a fifth of the frames both ways (seeded by ``--seed``) and
``--radio-status`` adds a telemetry radio sending RADIO_STATUS.
"""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from gcs.cli_sim_crazyflie import add_crazyflie_command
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


def _fractions(text: str) -> tuple[float, ...]:
    """One number within 0..1, or a comma-separated list of them (one per vehicle)."""
    try:
        values = tuple(float(part) for part in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number within 0..1 or a list of them, e.g. 0.3 or 1,0.3") from None
    if not values or not all(0.0 <= value <= 1.0 for value in values):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a number within 0..1 or a list of them, e.g. 0.3 or 1,0.3")
    return values


def _probability(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--drop {text!r}: expected a probability within 0..1") from None
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"--drop {value:g}: must be within 0..1 (1 would lose every frame)")
    return value


def _cells(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--battery-cells {text!r}: expected a whole number") from None
    if not 1 <= value <= 14:
        raise argparse.ArgumentTypeError(f"--battery-cells {value}: must be within 1..14")
    return value


def _signing_key(text: str) -> bytes:
    import hashlib
    import re

    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode("utf-8")).digest()


class _BasePort(argparse.Action):
    """``--base-port``, remembering that it was given (its default depends on the transport)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        setattr(namespace, self.dest, values)
        namespace.base_port_given = True


def add_sim_commands(commands) -> None:
    """Add ``sim mavlink`` and ``sim crazyflie`` to the ``flysafe`` sub-command parsers."""
    from sim.sitl.mavlink import TRANSPORTS
    from sim.sitl.mavlink.placement import ARDUPILOT_TCP_BASE_PORT, PX4_GCS_BASE_PORT

    kinds = add_sim_parser(commands)
    mavlink = kinds.add_parser("mavlink", help="PX4 / ArduPilot SITL vehicles over MAVLink 2 on UDP, TCP or a serial pty")
    mavlink.add_argument(
        "--transport",
        choices=TRANSPORTS,
        default="udp",
        help="udp (PX4's SITL ports), tcp (a server per vehicle, as ArduPilot's SITL) or serial (a pseudo-terminal per vehicle) (default udp)",
    )
    mavlink.add_argument("--count", type=count_arg, default=1, help="number of vehicles (default 1)")
    mavlink.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4", help="the autopilot they imitate (default px4)")
    mavlink.add_argument(
        "--base-port",
        type=int,
        default=PX4_GCS_BASE_PORT,
        action=_BasePort,
        help=f"udp: GCS port of vehicle 0; vehicle i binds BASE+40+i and sends to BASE+i (default {PX4_GCS_BASE_PORT}). "
        f"tcp: port of vehicle 0; vehicle i listens on BASE+10*i (default {ARDUPILOT_TCP_BASE_PORT})",
    )
    mavlink.add_argument("--first-system-id", type=int, default=1, help="MAVLink system id of vehicle 0, then one more each (default 1)")
    mavlink.add_argument(
        "--arena-min-m",
        dest="arena_min",
        type=vector3_arg,
        default=(0.0, 0.0, 0.0),
        help="lowest arena corner, world ENU metres (default 0,0,0)",
    )
    mavlink.add_argument(
        "--arena-max-m",
        dest="arena_max",
        type=vector3_arg,
        default=(10.0, 10.0, 5.0),
        help="highest arena corner (default 10,10,5: the paper's arena)",
    )
    mavlink.add_argument(
        "--layout", choices=("random", "grid"), default="random", help="where the vehicles start on the floor (default random, from --seed)"
    )
    mavlink.add_argument(
        "--spacing-m", dest="spacing", type=float, default=1.5, help="least distance between start positions, metres (default 1.5)"
    )
    mavlink.add_argument("--seed", type=int, default=1, help="seed of the start positions and the pose noise (default 1)")
    mavlink.add_argument(
        "--noise-m",
        dest="pose_noise",
        type=float,
        default=0.01,
        help="standard deviation of the reported positions, metres (default 0.01: no estimator is exact)",
    )
    mavlink.add_argument("--battery-capacity-s", type=float, default=900.0, help="hover endurance of a full battery, seconds (default 900)")
    mavlink.add_argument(
        "--battery",
        type=_fractions,
        default=None,
        help="starting charge, 0..1, for every vehicle or one per vehicle (e.g. 1,0.3) (default full)",
    )
    mavlink.add_argument(
        "--battery-cells",
        type=_cells,
        default=1,
        help="cells in series of each vehicle's LiPo (voltage = cells x cell voltage) (default 1)",
    )
    mavlink.add_argument(
        "--drop", type=_probability, default=0.0, help="probability each frame is lost, both ways, drawn from --seed (default 0)"
    )
    mavlink.add_argument(
        "--radio-status", action="store_true", help="each vehicle has a telemetry radio sending RADIO_STATUS (system 51) at 1 Hz"
    )
    mavlink.add_argument(
        "--origin",
        choices=("world", "spawn"),
        default="world",
        help="local NED origin: the world origin (a shared frame) or each start point (default world)",
    )
    mavlink.add_argument(
        "--signing-key",
        type=_signing_key,
        default=None,
        help="MAVLink 2 signing: 64 hex digits or a passphrase; unsigned input is then dropped",
    )
    mavlink.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="set an autopilot parameter on every vehicle (repeatable)"
    )
    mavlink.add_argument(
        "--duration-s", dest="duration", type=float, default=None, help="stop after this many seconds (default: run until Ctrl-C)"
    )
    mavlink.add_argument(
        "--stats-json", dest="stats", type=Path, default=None, metavar="PATH", help="write the link statistics as JSON to this file at exit"
    )
    add_renamed_flags(mavlink)
    mavlink.set_defaults(func=sitl_command(run_mavlink_sitl), base_port_given=False)

    add_crazyflie_command(kinds)


async def run_mavlink_sitl(args: argparse.Namespace, params: dict[str, float]) -> int:
    """Run the SITL fleet on the wall clock until stopped; print what happened."""
    from sim.sitl.mavlink import (
        ARDUPILOT_TCP_BASE_PORT,
        Autopilot,
        SitlFleet,
        Transport,
        px4_ports,
        tcp_ports,
    )

    transport = Transport(getattr(args, "transport", Transport.UDP.value))
    if transport is Transport.SERIAL and args.base_port_given:
        raise ValueError("--base-port: a serial (pseudo-terminal) vehicle has no port")

    world, positions = sitl_world(args, wall_margin_m=0.5)
    ports: list[tuple[int, int]] | list[tuple[int, None]] | None
    if transport is Transport.TCP:
        ports = tcp_ports(args.count, args.base_port if args.base_port_given else ARDUPILOT_TCP_BASE_PORT)
    elif transport is Transport.SERIAL:
        ports = None
    else:
        ports = px4_ports(args.count, args.base_port)
    autopilot = Autopilot(args.autopilot)
    charges = getattr(args, "battery", None)
    if charges is not None and len(charges) not in (1, args.count):
        raise ValueError(f"--battery: {len(charges)} charges for {args.count} vehicles (give one, or one per vehicle)")
    import numpy as np

    fleet = SitlFleet(
        world,
        autopilot,
        positions,
        ports=ports,
        first_system_id=args.first_system_id,
        signing_key=args.signing_key,
        origin=args.origin,
        params=params,
        transport=transport,
        battery_fraction=None if charges is None else (charges[0] if len(charges) == 1 else list(charges)),
        drop_probability=getattr(args, "drop", 0.0),
        rng=np.random.default_rng([args.seed, 1]),
        radio_status=getattr(args, "radio_status", False),
    )
    fleet.start()
    stop = stop_event()
    name = "PX4" if autopilot is Autopilot.PX4 else "ArduCopter"
    where = {Transport.UDP: "on 127.0.0.1", Transport.TCP: "on 127.0.0.1 over TCP", Transport.SERIAL: "on pseudo-terminals"}[transport]
    print(f"{args.count} {name} SITL vehicle(s) {where} (Ctrl-C to stop):")
    for index in range(args.count):
        east, north, _ = positions[index]
        if transport is Transport.UDP and ports is not None:
            vehicle_port, gcs_port = ports[index]
            link = f"binds {vehicle_port}, sends to {gcs_port}"
        else:
            link = f"connect to {fleet.gcs_address(index)}"
        charge = f", battery {world.battery_fraction[fleet.world_indices[index]]:.0%}" if charges is not None else ""
        print(f"  {fleet.vehicle_ids[index]}: system {fleet.system_ids[index]}, {link}, starts at ({east:.2f}, {north:.2f}){charge}")
    if fleet.drop_downlink.any():
        print(f"  the link loses {args.drop:.0%} of the frames both ways")
    if fleet.radio_status:
        print("  each vehicle's radio sends RADIO_STATUS (system 51, component 68) at 1 Hz")
    sys.stdout.flush()
    stats = await serve_until_stopped(fleet, world, stop, args.duration)
    return report_sitl_run(
        args, stats,
        lambda vehicle: (
            f"{vehicle.vehicle_id}: {vehicle.setpoints} setpoints (longest gap {vehicle.setpoint_max_gap_s * 1000:.0f} ms), "
            f"{vehicle.messages_lost} lost, {vehicle.malformed + vehicle.truncated} malformed, {vehicle.bad_signature} bad signatures"
            + (f", {vehicle.dropped_downlink} + {vehicle.dropped_uplink} dropped (--drop)" if vehicle.dropped_downlink or vehicle.dropped_uplink else "")
        ),
    )  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m gcs.cli_sim sim mavlink ...`` (the same as ``flysafe sim mavlink ...``)."""
    return run_standalone(argv, add_sim_commands)


if __name__ == "__main__":
    sys.exit(main())
