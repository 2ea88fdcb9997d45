"""``python -m mocap.bridge``: publish motion-capture poses over Zenoh (the options of ``flysafe mocap bridge``)."""

from __future__ import annotations

from mocap.cli_options import bridge_main

if __name__ == "__main__":
    raise SystemExit(bridge_main())
