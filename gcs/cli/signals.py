"""The operator's keys on a headless mission: Ctrl-C lands (twice: emergency stop), SIGTERM and SIGHUP land."""

from __future__ import annotations

import asyncio
import signal
import sys
import time
from collections.abc import Callable

from gcs.mission import Mission
from gcs.mission.confirm import ConfirmWindow, Press


def install_operator_signals(mission: Mission, clock: Callable[[], float] = time.monotonic) -> None:
    """Ctrl-C: land everything, in any phase, and warn; a second Ctrl-C within 3 s of the
    warning is the emergency stop (a press sooner than 0.3 s is the same press repeating;
    a lone press later is another land-all). SIGTERM and SIGHUP land everything."""
    loop = asyncio.get_running_loop()
    window = ConfirmWindow()

    def on_interrupt() -> None:
        press = window.press(clock())
        if press is Press.CONFIRMED:
            print("\nEMERGENCY STOP: cutting every motor", file=sys.stderr)
            mission.request_emergency_stop()
        elif press is Press.FIRST:
            print(
                f"\nlanding all vehicles (Ctrl-C again within {window.window_s:g} s for EMERGENCY STOP: motors off, vehicles fall)",
                file=sys.stderr,
            )
            mission.request_abort("operator interrupt (Ctrl-C)")

    def on_terminate(name: str) -> None:
        print(f"\n{name}: landing all vehicles", file=sys.stderr)
        mission.request_abort(f"{name} received")

    try:
        loop.add_signal_handler(signal.SIGINT, on_interrupt)
        loop.add_signal_handler(signal.SIGTERM, on_terminate, "SIGTERM")
        loop.add_signal_handler(signal.SIGHUP, on_terminate, "SIGHUP")
    except (NotImplementedError, RuntimeError):  # not the main thread, or no signals here
        pass
