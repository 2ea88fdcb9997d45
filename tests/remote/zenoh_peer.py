"""A Zenoh peer in its own process, for authentication tests: publish or count samples on one key.

    python tests/remote/zenoh_peer.py publish KEY --count 10 --connect tcp/127.0.0.1:PORT [--user U ...]
    python tests/remote/zenoh_peer.py subscribe KEY --count 10 --timeout-s 3 --connect ...

``publish`` waits (up to ``--wait-s``) for a subscriber, then puts ``--count``
samples and prints ``{"published": n, "matched": bool}``. ``subscribe``
prints ``{"received": n}`` once it has ``--count`` samples or at the
timeout. The Zenoh options are those of ``flysafe mocap`` (connecting side).
"""

from __future__ import annotations

import argparse
import json
import threading
import time

from mocap.cli_options import add_zenoh_arguments, zenoh_settings_from_args
from mocap.transport import Role, import_zenoh, open_session


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("action", choices=("publish", "subscribe"))
    parser.add_argument("key")
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--wait-s", type=float, default=3.0)
    parser.add_argument("--timeout-s", type=float, default=3.0)
    add_zenoh_arguments(parser, Role.SUBSCRIBER)
    args = parser.parse_args()
    zenoh = import_zenoh()
    session = open_session(zenoh_settings_from_args(args, Role.SUBSCRIBER))
    try:
        if args.action == "publish":
            publisher = session.declare_publisher(args.key, congestion_control=zenoh.CongestionControl.BLOCK)
            deadline = time.monotonic() + args.wait_s
            while not publisher.matching_status.matching and time.monotonic() < deadline:
                time.sleep(0.01)
            matched = bool(publisher.matching_status.matching)
            for number in range(args.count):
                publisher.put(f"sample {number}".encode())
            time.sleep(0.2)  # let the last samples leave before the session closes
            print(json.dumps({"published": args.count, "matched": matched}), flush=True)
        else:
            received = []
            done = threading.Event()

            def on_sample(sample: object) -> None:
                received.append(sample)
                if len(received) >= args.count:
                    done.set()

            subscriber = session.declare_subscriber(args.key, on_sample)
            print(json.dumps({"ready": True}), flush=True)
            done.wait(args.timeout_s)
            subscriber.undeclare()
            print(json.dumps({"received": len(received)}), flush=True)
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
