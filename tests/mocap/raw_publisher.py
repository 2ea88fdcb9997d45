"""Publish raw payloads on arbitrary keys, in order, from a separate process.

    python tests/mocap/raw_publisher.py --connect tcp/127.0.0.1:PORT --items items.json

``items.json`` is a list of {"key": ..., "hex": ...}. Waits (bounded) until
every key has a subscriber, publishes, then closes the session.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from mocap.transport import ZenohSettings, import_zenoh, open_session


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--items", required=True)
    parser.add_argument("--wait-s", type=float, default=20.0)
    args = parser.parse_args()
    with open(args.items, encoding="utf-8") as handle:
        items = json.load(handle)
    zenoh = import_zenoh()
    session = open_session(ZenohSettings(connect=(args.connect,)))
    try:
        publishers = {}
        for item in items:
            if item["key"] not in publishers:
                publishers[item["key"]] = session.declare_publisher(item["key"], congestion_control=zenoh.CongestionControl.BLOCK)
        deadline = time.monotonic() + args.wait_s
        while not all(p.matching_status for p in publishers.values()):
            if time.monotonic() > deadline:
                print("no subscriber", file=sys.stderr)
                return 1
            time.sleep(0.01)
        for item in items:
            publishers[item["key"]].put(bytes.fromhex(item["hex"]))
        for publisher in publishers.values():
            publisher.undeclare()
    finally:
        session.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
