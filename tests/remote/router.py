"""A Zenoh router for tests: ``python -m tests.remote.router CONFIG.json5`` opens a router-mode session from the file.

It prints the endpoints it listens on as one JSON line, ``{"endpoints": [...]}`` (a ``:0`` port in the
file becomes a real one) and runs until its standard input closes or it is
signalled. zenoh-python runs the same router code as ``zenohd``; the tests
use it so that they need nothing beyond the project's dependencies.
"""

from __future__ import annotations

import json
import signal
import sys
import threading

import zenoh

from mocap.transport import listening_endpoints


def main(path: str) -> None:
    with open(path, encoding="utf-8") as stream:
        config = zenoh.Config.from_json5(stream.read())
    config.insert_json5("adminspace", json.dumps({"enabled": True}))  # to read back the ephemeral port
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with zenoh.open(config) as session:
        print(json.dumps({"endpoints": listening_endpoints(session)}), flush=True)
        threading.Thread(target=lambda: (sys.stdin.read(), stop.set()), daemon=True).start()
        stop.wait()


if __name__ == "__main__":
    main(sys.argv[1])
