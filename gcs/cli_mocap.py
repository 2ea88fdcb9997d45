"""``flysafe mocap``: publish motion-capture poses over Zenoh, and watch them.

- ``flysafe mocap bridge --system vicon --host 10.0.0.2 --bodies cf1,cf2``
  reads a motion-capture system (or the built-in ``mock``) and publishes
  every rigid body on ``<prefix>/<body>``, listening on the mocap endpoint
  ``tcp/127.0.0.1:7447`` unless endpoints are given.
- ``flysafe mocap echo --count 10`` connects to the mocap endpoint, prints
  poses as they arrive and exits after N; refused samples are reported on
  stderr with their reason.
- ``flysafe mocap sim MISSION --noise-m 0.002 --latency-ms 8 --dropout 0.01``
  is the simulated mocap system of a simulated mission run with
  ``mocap.simulate.spawn: false``: it takes the bridge's place (listens
  where the mission's GCS connects), takes the simulator's true poses and
  publishes what cameras would report.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from collections.abc import Callable
from typing import Any

from gcs.cli_conventions import add_deprecated_alias
from mocap.cli_options import (
    add_bridge_arguments,
    add_zenoh_arguments,
    run_bridge_command,
    zenoh_settings_from_args,
)
from mocap.errors import ListenError, MocapError, PoseDecodeError, SettingsError
from mocap.schema import (
    DEFAULT_PREFIX,
    MocapPose,
    body_from_key,
    decode_pose,
    is_frame_key,
    split_frame,
    validate_prefix,
)
from mocap.shutdown import TEARDOWN_TIMEOUT_S, StopRequest, close_within, exit_now, stop_on_signals
from mocap.transport import Role

EXIT_OK = 0
EXIT_FAILED = 1
EXIT_BAD_INPUT = 2

ECHO_FUTURE_TOLERANCE_S = 0.1
ECHO_WAIT_NOTICE_S = 5.0  # while no pose has arrived, say so this often


def add_mocap_commands(subparsers: Any) -> None:
    """Add ``mocap bridge`` and ``mocap echo`` to an argparse subparsers object."""
    mocap = subparsers.add_parser("mocap", help="motion capture over Zenoh", description=__doc__.split("\n\n")[0])
    commands = mocap.add_subparsers(dest="mocap_command", metavar="{bridge,echo,sim}")
    mocap.set_defaults(func=lambda args: _missing_subcommand(mocap))

    bridge = commands.add_parser(
        "bridge",
        help="publish a motion-capture system's rigid bodies over Zenoh",
        description="Publish every rigid body of a motion-capture system (or the built-in mock) on <prefix>/<body>.",
    )
    add_bridge_arguments(bridge)
    bridge.set_defaults(func=cmd_bridge)
    _add_sim_command(commands)

    echo = commands.add_parser("echo", help="print mocap poses as they arrive", description="Print poses arriving under <prefix>/** .")
    echo.add_argument("--count", type=int, default=0, help="exit after this many poses (0: until Ctrl-C)")
    echo.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key-expression prefix (default: {DEFAULT_PREFIX})")
    echo.add_argument("--timeout-s", type=float, help="give up (exit 1) if --count poses have not arrived by then")
    echo.add_argument("--print-endpoints", action="store_true", help="print the endpoints this listens on first")
    add_zenoh_arguments(echo, Role.SUBSCRIBER)
    echo.set_defaults(func=cmd_echo)


def _add_sim_command(commands: Any) -> None:
    sim = commands.add_parser(
        "sim",
        help="the simulated mocap system of a simulated mission",
        description="Take a simulated mission's true poses and publish them as a motion-capture system would.",
    )
    sim.add_argument("mission", help="the mission file (its mocap section gives the Zenoh endpoint and defaults)")
    sim.add_argument("--noise-m", type=float, default=None, help="position noise, standard deviation (default: the mission's)")
    sim.add_argument("--latency-ms", type=float, default=None, help="latency (default: the mission's)")
    sim.add_argument("--dropout", type=float, default=None, help="share of frames lost (default: the mission's)")
    sim.add_argument("--rate-hz", type=float, default=None, help="camera frame rate (default: the mission's)")
    sim.add_argument("--duration-s", type=float, default=None, help="stop after this long (default: until Ctrl-C)")
    add_deprecated_alias(sim, "--seconds", "--duration-s")
    sim.set_defaults(func=cmd_sim)


def cmd_sim(args: argparse.Namespace) -> int:
    """Handler of ``mocap sim``: 0 on a clean stop, 2 on a bad mission file, options or endpoint in use, 1 on errors."""
    from dataclasses import replace

    from gcs.config.loader import MissionFileError, load_mission
    from gcs.mission.mocap_poses import zenoh_settings
    from mocap.meeting import simulated_mocap_meeting_point
    from mocap.simulated import Imperfections, run
    from mocap.transport import describe_endpoints

    try:
        mission = load_mission(args.mission)
    except MissionFileError as error:
        print(f"error: {error.report()}", file=sys.stderr)
        return EXIT_BAD_INPUT
    simulate = mission.mocap.simulate
    if args.duration_s is not None and not args.duration_s > 0:
        print(f"error: --duration-s: must be positive, got {args.duration_s}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        imperfections = Imperfections(
            rate_hz=simulate.rate_hz if args.rate_hz is None else args.rate_hz,
            noise_m=simulate.noise_m if args.noise_m is None else args.noise_m,
            latency_s=(simulate.latency_ms if args.latency_ms is None else args.latency_ms) / 1e3,
            dropout=simulate.dropout if args.dropout is None else args.dropout,
        )
        gcs_settings = zenoh_settings(mission.mocap.zenoh)
        meeting = simulated_mocap_meeting_point(gcs_settings)
        settings = zenoh_settings(replace(mission.mocap.zenoh, listen=tuple(meeting.listen), connect=tuple(meeting.connect), router=None))
    except SettingsError as error:
        print(f"error: mocap.zenoh.{error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ValueError, MocapError) as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if simulate.enabled and simulate.spawn:
        print(
            f"note: {args.mission} has mocap.simulate.spawn: true, so the mission starts its own simulated mocap system;"
            " set it to false to fly on this one",
            file=sys.stderr,
        )
    print(f"simulated mocap: {describe_endpoints(settings)} (Ctrl-C stops)", file=sys.stderr, flush=True)
    try:
        with stop_on_signals(StopRequest()) as stop:
            system = run(settings, imperfections, mission.seed, mocap_prefix=mission.mocap.prefix, duration_s=args.duration_s, stop=stop)
    except ListenError as error:
        print(f"mocap sim: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MocapError as error:
        print(f"mocap sim: {error}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_OK
    if not system.closed_cleanly:
        print(f"mocap sim: Zenoh did not close within {TEARDOWN_TIMEOUT_S:g} s; exiting without it", file=sys.stderr)
        exit_now(EXIT_OK)
    print(f"simulated mocap: {system.truth_received} true poses in, {system.published} published, {system.dropped} dropped")
    return EXIT_OK


def _missing_subcommand(parser: argparse.ArgumentParser) -> int:
    parser.print_help(sys.stderr)
    return EXIT_BAD_INPUT


def cmd_bridge(args: argparse.Namespace) -> int:
    return run_bridge_command(args)


def format_pose(pose: MocapPose) -> str:
    """One line per pose, fixed-width numbers (metres, unit quaternion)."""
    x, y, z = pose.position_m
    w, qx, qy, qz = pose.orientation_wxyz
    line = (
        f"{pose.body:<16} t={pose.stamp_s:.6f}s seq={pose.seq:<8d} "
        f"pos_m=({x:+9.4f}, {y:+9.4f}, {z:+9.4f}) q_wxyz=({w:+.4f}, {qx:+.4f}, {qy:+.4f}, {qz:+.4f})"
    )
    if pose.quality is not None:
        line += f" quality={pose.quality:.3f}"
    return line


def cmd_echo(args: argparse.Namespace) -> int:
    """Handler of ``mocap echo``: 0 after --count poses or Ctrl-C, 1 on timeout or error, 2 on bad options."""
    from mocap.transport import PoseSubscriber, connected_peers, describe_endpoints, listening_endpoints, open_session

    try:
        prefix = validate_prefix(args.prefix)
        if args.count < 0:
            raise SettingsError(f"--count: must be >= 0, got {args.count}")
        if args.timeout_s is not None and args.timeout_s <= 0:
            raise SettingsError(f"--timeout-s: must be positive, got {args.timeout_s}")
        settings = zenoh_settings_from_args(args, Role.SUBSCRIBER, adminspace=args.print_endpoints)
    except SettingsError as error:
        print(f"mocap echo: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT

    arrivals: queue.SimpleQueue[tuple[str, bytes, int]] = queue.SimpleQueue()

    def on_payload(key: str, payload: bytes) -> None:
        arrivals.put((key, payload, time.time_ns()))

    session = None
    subscriber = None
    code = EXIT_FAILED
    try:
        session = open_session(settings)
        if args.print_endpoints:
            print(json.dumps({"endpoints": listening_endpoints(session)}), flush=True)
        subscriber = PoseSubscriber(session, on_payload, prefix)
        where = describe_endpoints(settings)
        print(f"mocap echo: waiting for poses under {prefix}/** ({where}) ...", file=sys.stderr, flush=True)
        live_session = session

        def waiting_notice(waited_s: float) -> str:
            if connected_peers(live_session) == 0:
                return f"mocap echo: no pose after {waited_s:.0f} s: no peer reached yet ({where}); is a bridge running?"
            return f"mocap echo: no pose after {waited_s:.0f} s: connected, but nothing published under {prefix}/**"

        code = _echo_loop(arrivals, prefix, args.count, args.timeout_s, waiting_notice, where=where)
    except KeyboardInterrupt:
        code = EXIT_OK
    except ListenError as error:
        print(f"mocap echo: {error}", file=sys.stderr)
        code = EXIT_BAD_INPUT
    except MocapError as error:
        print(f"mocap echo: {error}", file=sys.stderr)
    finally:
        steps = [step.close for step in (subscriber, session) if step is not None]
        if not close_within(steps, name="mocap echo teardown"):
            print(f"mocap echo: Zenoh did not close within {TEARDOWN_TIMEOUT_S:g} s; exiting without it", file=sys.stderr)
            exit_now(code)
    return code


def _echo_loop(
    arrivals: queue.SimpleQueue[tuple[str, bytes, int]],
    prefix: str,
    count: int,
    timeout_s: float | None,
    waiting_notice: Callable[[float], str] | None = None,
    notice_every_s: float = ECHO_WAIT_NOTICE_S,
    where: str = "",
) -> int:
    """Print poses until ``count`` (0: forever); while none has come, print ``waiting_notice`` to stderr now and then."""
    start_s = time.monotonic()
    deadline_s = None if timeout_s is None else start_s + timeout_s
    next_notice_s = start_s + notice_every_s
    shown = 0
    tolerance_ns = int(ECHO_FUTURE_TOLERANCE_S * 1e9)
    while count == 0 or shown < count:
        now_s = time.monotonic()
        if shown == 0 and waiting_notice is not None and now_s >= next_notice_s:
            print(waiting_notice(now_s - start_s), file=sys.stderr, flush=True)
            next_notice_s = now_s + notice_every_s
        if deadline_s is not None and deadline_s - now_s <= 0:
            print(
                f"mocap echo: timed out after {timeout_s:g} s with {shown} of {count} poses" + (f" ({where})" if where else ""),
                file=sys.stderr,
            )
            return EXIT_FAILED
        waits_s = [0.5]  # wake up for the deadline and the next notice, at least twice a second
        if deadline_s is not None:
            waits_s.append(deadline_s - now_s)
        if shown == 0 and waiting_notice is not None:
            waits_s.append(next_notice_s - now_s)
        try:
            key, payload, now_ns = arrivals.get(timeout=max(min(waits_s), 0.001))
        except queue.Empty:
            continue
        for pose in _poses_of(prefix, key, payload, now_ns, tolerance_ns):
            print(format_pose(pose), flush=True)
            shown += 1
            if shown == count:
                break
    return EXIT_OK


def _poses_of(prefix: str, key: str, payload: bytes, now_ns: int, tolerance_ns: int) -> list[MocapPose]:
    """The valid poses in one sample (one, or a frame's records); refusals go to stderr."""
    in_frame = is_frame_key(prefix, key)
    try:
        records = split_frame(payload) if in_frame else [payload]
    except PoseDecodeError as error:
        print(f"rejected {key}: {error}", file=sys.stderr)
        return []
    poses: list[MocapPose] = []
    for record in records:
        try:
            pose = decode_pose(record, now_ns=now_ns, future_tolerance_ns=tolerance_ns)
        except PoseDecodeError as error:
            print(f"rejected {key}: {error}", file=sys.stderr)
            continue
        if not in_frame and body_from_key(prefix, key) != pose.body:
            print(f"rejected {key}: key_mismatch: payload names body {pose.body!r}", file=sys.stderr)
            continue
        poses.append(pose)
    return poses
