"""What every ``flysafe sim KIND`` command shares: argument types, the world, the run and its report.

:mod:`gcs.cli_sim` (MAVLink) and :mod:`gcs.cli_sim_crazyflie` (Crazyflie)
build on these, so neither imports the other's command module.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import signal
import sys
from collections.abc import Callable, Coroutine, Sequence
from typing import Any, Protocol, TypeVar

from gcs.cli_conventions import add_deprecated_alias, apply_conventions, configure_logging, log_deprecations, verbosity

VehicleT = TypeVar("VehicleT")
VehicleT_co = TypeVar("VehicleT_co", covariant=True)
StatsT_co = TypeVar("StatsT_co", covariant=True)


class RunStats(Protocol[VehicleT_co]):
    """A SITL fleet's final statistics: collisions, one record per vehicle, a JSON record."""

    @property
    def collisions(self) -> int: ...

    @property
    def vehicles(self) -> Sequence[VehicleT_co]: ...

    def to_record(self) -> dict: ...


class ServedFleet(Protocol[StatsT_co]):
    """A started SITL fleet: its statistics, and close."""

    def stats(self) -> StatsT_co: ...

    def close(self) -> None: ...


class Closable(Protocol):
    def close(self) -> None: ...


EXIT_OK = 0
EXIT_BAD_INPUT = 2

RENAMED_FLAGS: tuple[tuple[str, str], ...] = (
    ("--duration", "--duration-s"),
    ("--stats", "--stats-json"),
    ("--pose-noise", "--noise-m"),
    ("--spacing", "--spacing-m"),
    ("--arena-min", "--arena-min-m"),
    ("--arena-max", "--arena-max-m"),
)
"""Old name -> new name of the flags every ``flysafe sim KIND`` renamed; the old names work until the next release.
The attribute names on the parsed arguments stay the old ones (``args.duration``, ``args.stats``, ...)."""


def add_renamed_flags(parser: argparse.ArgumentParser) -> None:
    """The old names of :data:`RENAMED_FLAGS` as hidden aliases that warn (call after adding the new flags)."""
    for old, new in RENAMED_FLAGS:
        add_deprecated_alias(parser, old, new)


def vector3_arg(text: str) -> tuple[float, float, float]:
    """``--arena-min`` and the like: 3 numbers, separated by commas or spaces."""
    try:
        values = tuple(float(part) for part in text.replace(",", " ").split())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 3 numbers, e.g. 10,10,5") from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 3 numbers, e.g. 10,10,5")
    return (values[0], values[1], values[2])


def count_arg(text: str) -> int:
    """``--count``: a whole number of vehicles within 1..250."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--count {text!r}: expected a whole number") from None
    if not 1 <= value <= 250:
        raise argparse.ArgumentTypeError(f"--count {value}: must be within 1..250")
    return value


def _parse_params(pairs: Sequence[str]) -> dict[str, float]:
    params = {}
    for pair in pairs:
        name, equals, value = pair.partition("=")
        try:
            params[name.strip()] = float(value)
        except ValueError:
            raise ValueError(f"--param {pair!r}: expected NAME=NUMBER") from None
        if not equals or not name.strip():
            raise ValueError(f"--param {pair!r}: expected NAME=NUMBER")
    return params


def sitl_command(runner: Callable[[argparse.Namespace, dict[str, float]], Coroutine[Any, Any, int]]) -> Callable[[argparse.Namespace], int]:
    """The ``func`` of a ``flysafe sim KIND`` parser: ``runner(args, params)`` on a new event
    loop, with the ``--param`` values parsed; bad input says why and exits 2."""

    def command(args: argparse.Namespace) -> int:
        from sim.errors import SimError

        try:
            params = _parse_params(args.param)
            return asyncio.run(runner(args, params))
        except (SimError, ValueError) as error:
            print(f"error: {error}", file=sys.stderr)
            return EXIT_BAD_INPUT

    return command


def sitl_world(args: argparse.Namespace, wall_margin_m: float):
    """The wall-clock world of a ``flysafe sim`` run and where its vehicles start, from the
    options every kind shares (arena, seed, pose noise, battery, layout, spacing)."""
    import numpy as np

    from sim.battery import BatteryParams
    from sim.kernel.clock import WallClock
    from sim.placement import grid_positions, random_floor_positions
    from sim.world import SimWorld

    placement_rng, world_rng = np.random.default_rng(args.seed).spawn(2)
    battery = BatteryParams(cell_count=getattr(args, "battery_cells", 1))
    world = SimWorld(
        WallClock(),
        args.arena_min,
        args.arena_max,
        rng=world_rng,
        pose_noise_m=args.pose_noise,
        battery_capacity_s=args.battery_capacity_s,
        battery=battery,
    )
    if args.layout == "grid":
        positions = grid_positions(args.count, world.arena_min_m, world.arena_max_m, args.spacing)
    else:
        positions = random_floor_positions(args.count, world.arena_min_m, world.arena_max_m, args.spacing, wall_margin_m, placement_rng)
    return world, positions


def report_sitl_run(args: argparse.Namespace, stats: RunStats[VehicleT], vehicle_line: Callable[[VehicleT], str]) -> int:
    """Print a finished run's collisions and one line per vehicle; write ``--stats-json`` if asked."""
    print(f"collisions: {stats.collisions}")
    for vehicle in stats.vehicles:
        print(f"  {vehicle_line(vehicle)}")
    if args.stats is not None:
        args.stats.write_text(json.dumps(stats.to_record(), indent=2))
    return EXIT_OK


StatsT = TypeVar("StatsT")


def stop_event() -> asyncio.Event:
    """An event set by Ctrl-C (or SIGTERM)."""
    stop = asyncio.Event()
    _install_stop_signals(stop)
    return stop


async def serve_until_stopped(fleet: ServedFleet[StatsT], world: Closable, stop: asyncio.Event, duration_s: float | None) -> StatsT:
    """Let a started SITL fleet serve until ``stop`` is set or ``duration_s`` has passed; then
    close it and its world and return the fleet's final statistics."""
    try:
        if duration_s is None:
            await stop.wait()
        else:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), timeout=duration_s)
    finally:
        stats = fleet.stats()
        fleet.close()
        world.close()
    return stats


def _install_stop_signals(stop: asyncio.Event) -> None:
    loop = asyncio.get_running_loop()
    for signal_number in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):  # not the main thread, or no signals here
            loop.add_signal_handler(signal_number, stop.set)


def add_sim_parser(commands: Any) -> Any:
    """Add ``sim`` to the ``flysafe`` sub-command parsers; returns the parsers of its kinds."""
    sim = commands.add_parser("sim", help="simulated vehicles speaking real protocols on 127.0.0.1")
    return sim.add_subparsers(dest="sim", required=True)


def run_standalone(argv: Sequence[str] | None, add_commands: Callable[[Any], None]) -> int:
    """``python -m gcs.cli_sim...``: a ``flysafe`` parser with ``-v`` and the commands ``add_commands`` adds."""
    parser = argparse.ArgumentParser(prog="flysafe")
    commands = parser.add_subparsers(dest="command", required=True)
    add_commands(commands)
    args = apply_conventions(parser).parse_args(argv)
    configure_logging(verbosity(args))
    log_deprecations(args)
    func: Callable[[argparse.Namespace], int] = args.func
    return func(args)
