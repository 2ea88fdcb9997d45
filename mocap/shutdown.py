"""Stopping a mocap process: a stop request a signal handler can make, and a teardown bounded in time.

A Python signal handler runs on the main thread between two bytecodes,
wherever that thread is: also inside ``threading.Event.wait``, holding the
event's own lock. A handler that calls ``Event.set()`` then waits for that
lock on the thread that holds it, forever. :class:`StopRequest` takes the
signal as a plain flag instead, and its :meth:`~StopRequest.wait` looks at
the flag at least every :data:`POLL_S`, so a stop is seen whichever thread
the signal interrupted.

Closing Zenoh entities ends in the library's own threads (it waits for
callbacks in flight). :func:`close_within` runs the teardown steps in order
on a worker thread and gives up waiting after a timeout, so a wedged
library cannot keep a stopped process alive.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import NoReturn

log = logging.getLogger(__name__)

POLL_S = 0.1
"""How long a stop by signal can go unseen, at most."""

TEARDOWN_TIMEOUT_S = 5.0
"""How long a stopped process waits for its Zenoh entities and session to close."""

STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class StopRequest:
    """Set by another thread (:meth:`set`) or by a signal (:meth:`on_signal`, a handler that takes no lock)."""

    def __init__(self) -> None:
        self._event = threading.Event()
        self.signal_name: str | None = None

    def set(self) -> None:
        """Ask for the stop from any thread (not from a signal handler: use :meth:`on_signal`)."""
        self._event.set()

    def on_signal(self, signum: int, _frame: FrameType | None = None) -> None:
        """The signal handler: records the signal, nothing else (no lock, no call into other code)."""
        self.signal_name = signal.Signals(signum).name

    def is_set(self) -> bool:
        return self.signal_name is not None or self._event.is_set()

    def wait(self, timeout_s: float | None = None) -> bool:
        """Block until the stop is asked for (True) or ``timeout_s`` has passed (False)."""
        deadline_s = None if timeout_s is None else time.monotonic() + timeout_s
        while not self.is_set():
            remaining_s = POLL_S if deadline_s is None else deadline_s - time.monotonic()
            if remaining_s <= 0:
                return False
            self._event.wait(min(POLL_S, remaining_s))
        return True


@contextmanager
def stop_on_signals(stop: StopRequest, signals: Iterable[signal.Signals] = STOP_SIGNALS) -> Iterator[StopRequest]:
    """Route ``signals`` to ``stop`` while the block runs (on the main thread; elsewhere nothing is installed)."""
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = {number: signal.signal(number, stop.on_signal) for number in signals}
    try:
        yield stop
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def close_within(steps: Iterable[Callable[[], object]], timeout_s: float = TEARDOWN_TIMEOUT_S, name: str = "teardown") -> bool:
    """Run ``steps`` in order on a worker thread; True once all have returned, False if ``timeout_s`` passed first.

    A step that raises is logged and the next one still runs. After a False
    the worker is left behind (a daemon thread): the caller should end the
    process rather than wait for it.
    """
    ordered = list(steps)

    def run_all() -> None:
        for step in ordered:
            try:
                step()
            except Exception as error:  # noqa: BLE001 - zenoh raises ZError or RuntimeError on an entity already gone
                log.debug("%s: %s failed: %s", name, getattr(step, "__qualname__", step), error)

    worker = threading.Thread(target=run_all, name=name, daemon=True)
    worker.start()
    worker.join(timeout_s)
    if worker.is_alive():
        log.warning("%s did not finish within %g s; leaving it behind", name, timeout_s)
        return False
    return True


def exit_now(code: int) -> NoReturn:
    """End the process at once with ``code`` (output flushed), not waiting for threads a wedged teardown left behind."""
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code)
