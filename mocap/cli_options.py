"""Command-line options shared by ``python -m mocap.bridge`` and ``flysafe mocap``.

Zenoh options map one to one onto :class:`mocap.transport.ZenohSettings`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

from mocap.bridge import STAMP_MODES, SYSTEMS, PoseBridge, open_source
from mocap.errors import ListenError, MocapError, SettingsError
from mocap.schema import DEFAULT_PREFIX, validate_body_name, validate_prefix
from mocap.transport import (
    DEFAULT_ENDPOINT,
    ENDPOINT_ENV,
    PosePublisher,
    Role,
    ZenohSettings,
    describe_endpoints,
    listening_endpoints,
    open_session,
    role_endpoints,
)

log = logging.getLogger(__name__)

PASSWORD_ENV = "FLYSAFE_ZENOH_PASSWORD"


def add_zenoh_arguments(parser: argparse.ArgumentParser, role: Role) -> None:
    """Zenoh options; with none of --listen/--connect/--router, ``role`` picks the default endpoint."""
    group = parser.add_argument_group(
        "zenoh",
        f"Without --listen, --connect or --router, a {role.value} "
        + ("listens on" if role is Role.PUBLISHER else "connects to")
        + f" the mocap endpoint {DEFAULT_ENDPOINT} (${ENDPOINT_ENV} overrides it).",
    )
    group.add_argument("--mode", choices=("peer", "client"), default="peer", help="Zenoh mode (default: peer)")
    group.add_argument("--listen", action="append", metavar="ENDPOINT", default=[], help="listen endpoint, repeatable")
    group.add_argument("--connect", action="append", metavar="ENDPOINT", default=[], help="connect endpoint, repeatable")
    group.add_argument("--router", metavar="ENDPOINT", help="Zenoh router endpoint to connect to")
    group.add_argument("--multicast-scouting", action="store_true", help="discover peers by UDP multicast (off by default)")
    group.add_argument("--tls-root-ca", metavar="PEM", help="TLS root CA certificate")
    group.add_argument("--tls-cert", metavar="PEM", help="TLS certificate")
    group.add_argument("--tls-key", metavar="PEM", help="TLS private key")
    group.add_argument("--tls-mutual", action="store_true", help="mutual TLS (both sides present certificates)")
    group.add_argument("--user", help="Zenoh user name (password from --password or $" + PASSWORD_ENV + ")")
    group.add_argument("--password", help="Zenoh password (prefer $" + PASSWORD_ENV + ")")
    group.add_argument(
        "--credentials-file", metavar="PATH", help="user:password lines a listening peer accepts (needed to listen with --user)"
    )
    group.add_argument(
        "--access-control-file",
        metavar="PATH",
        help="JSON5 file with Zenoh's access_control section: which user or certificate may publish or subscribe what",
    )


def zenoh_settings_from_args(args: argparse.Namespace, role: Role, *, adminspace: bool = False) -> ZenohSettings:
    """ZenohSettings from parsed options; raises SettingsError naming the bad option."""
    password = args.password if args.password is not None else os.environ.get(PASSWORD_ENV) if args.user else None
    listen, connect = role_endpoints(role, args.listen, args.connect, args.router, args.mode)
    return ZenohSettings(
        mode=args.mode,
        listen=listen,
        connect=connect,
        router=args.router,
        multicast_scouting=args.multicast_scouting,
        tls_root_ca=args.tls_root_ca,
        tls_cert=args.tls_cert,
        tls_key=args.tls_key,
        tls_mutual=args.tls_mutual,
        user=args.user,
        password=password,
        credentials_file=args.credentials_file,
        access_control_file=getattr(args, "access_control_file", None),
        adminspace=adminspace,
    )


def parse_bodies(text: str | None) -> list[str]:
    """``"cf1,cf2"`` -> ["cf1", "cf2"] (validated); empty or None -> []."""
    if not text:
        return []
    bodies = [part.strip() for part in text.split(",") if part.strip()]
    for body in bodies:
        try:
            validate_body_name(body)
        except ValueError as error:
            raise SettingsError(f"--bodies: {error}") from None
    if len(set(bodies)) != len(bodies):
        raise SettingsError(f"--bodies: names must be unique, got {text!r}")
    return bodies


def parse_options(items: list[str]) -> dict[str, str]:
    """``["port=22222"]`` -> {"port": "22222"}."""
    options: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise SettingsError(f"--mocap-option: expected KEY=VALUE, got {item!r}")
        options[key] = value
    return options


def add_bridge_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--system", choices=SYSTEMS, required=True, help="motion-capture system ('mock' needs no hardware)")
    parser.add_argument("--host", default="localhost", help="motion-capture server host name or address")
    parser.add_argument("--bodies", help="comma-separated rigid-body names (required for mock; a filter otherwise)")
    parser.add_argument(
        "--rate-hz", type=float, default=120.0, help="mock frame rate; for real systems the most frames per second published (0: all)"
    )
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help=f"key-expression prefix (default: {DEFAULT_PREFIX})")
    parser.add_argument("--frames", type=int, help="stop after this many frames")
    parser.add_argument("--duration-s", type=float, help="stop after this many seconds")
    parser.add_argument(
        "--wait-subscribers-s",
        type=float,
        default=0.0,
        help="before publishing, wait up to this long until every body key has a subscriber",
    )
    parser.add_argument("--frame-batch", action="store_true", help="publish each frame as one sample on <prefix>/_frame/<source-id>")
    parser.add_argument("--source-id", default="bridge", help="this bridge's name in the frame key (default: bridge)")
    parser.add_argument("--stamp", choices=STAMP_MODES, default="frame", help="timestamp poses at frame time or at publish time")
    parser.add_argument("--mocap-option", action="append", default=[], metavar="KEY=VALUE", help="extra libmotioncapture option")
    parser.add_argument("--stats-json", metavar="PATH", help="write the bridge statistics here at exit")
    parser.add_argument("--print-endpoints", action="store_true", help="print the endpoints this bridge listens on, then publish")
    add_zenoh_arguments(parser, Role.PUBLISHER)


def run_bridge_command(args: argparse.Namespace) -> int:
    """Handler of ``mocap bridge``: 0 on a clean stop, 2 on bad options, 1 on errors."""
    try:
        prefix = validate_prefix(args.prefix)
        bodies = parse_bodies(args.bodies)
        options = parse_options(args.mocap_option)
        validate_body_name(args.source_id)
        settings = zenoh_settings_from_args(args, Role.PUBLISHER, adminspace=args.print_endpoints)
        if args.rate_hz < 0:
            raise SettingsError(f"--rate-hz: must be >= 0, got {args.rate_hz}")
        if args.system == "mock" and args.rate_hz == 0:
            raise SettingsError("--rate-hz: the mock system needs a positive rate")
    except (SettingsError, ValueError) as error:
        print(f"mocap bridge: {error}", file=sys.stderr)
        return 2

    stop = threading.Event()
    previous = _install_stop_handler(stop)
    source = None
    session = None
    try:
        source = open_source(args.system, host=args.host, bodies=bodies or None, rate_hz=args.rate_hz or 120.0, options=options)
        session = open_session(settings)
        log.info("mocap bridge %s", describe_endpoints(settings))
        if args.print_endpoints:
            print(json.dumps({"endpoints": listening_endpoints(session)}), flush=True)
        publisher = PosePublisher(session, prefix, source=args.source_id)
        if args.frame_batch:
            publisher.declare_frame()
        elif bodies:
            publisher.declare(bodies)
        if args.wait_subscribers_s > 0 and (bodies or args.frame_batch) and not publisher.wait_for_subscribers(args.wait_subscribers_s):
            log.warning("not every body key has a subscriber after %.1f s; publishing anyway", args.wait_subscribers_s)
        bridge = PoseBridge(
            source,
            publisher,
            stamp_mode=args.stamp,
            max_rate_hz=0.0 if args.system == "mock" else args.rate_hz,
            frame_batch=args.frame_batch,
        )
        try:
            stats = bridge.run(max_frames=args.frames, duration_s=args.duration_s, stop=stop)
        except KeyboardInterrupt:
            stats = bridge.stats
        log.info("bridge stopped: %d frames, %d poses published", stats.frames, stats.published)
        if args.stats_json:
            record: dict[str, Any] = stats.to_record()
            with open(args.stats_json, "w", encoding="utf-8") as handle:
                json.dump(record, handle)
        publisher.close()
        return 0
    except KeyboardInterrupt:
        return 0
    except (SettingsError, ListenError) as error:
        print(f"mocap bridge: {error}", file=sys.stderr)
        return 2
    except MocapError as error:
        print(f"mocap bridge: {error}", file=sys.stderr)
        return 1
    finally:
        if source is not None:
            source.close()
        if session is not None:
            session.close()
        _restore_stop_handler(previous)


def _install_stop_handler(stop: threading.Event) -> Any:
    if threading.current_thread() is not threading.main_thread():
        return None

    def handle(_signum: int, _frame: Any) -> None:
        stop.set()

    return signal.signal(signal.SIGTERM, handle)


def _restore_stop_handler(previous: Any) -> None:
    if previous is not None and threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, previous)


def bridge_main(argv: Sequence[str] | None = None) -> int:
    """``python -m mocap.bridge``: the same options as ``flysafe mocap bridge``."""
    parser = argparse.ArgumentParser(prog="python -m mocap.bridge", description="Publish motion-capture poses over Zenoh.")
    add_bridge_arguments(parser)
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    return run_bridge_command(args)
