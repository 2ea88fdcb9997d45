"""The GCS's side of a remote console: states, progress and events put on Zenoh, off the tick's critical path.

On the loop thread the publisher only files what the bus and the mission
push (:meth:`ConsolePublisher.on_state`, :meth:`on_event`, :meth:`on_progress`):
a dictionary assignment or a deque append under an uncontended lock, never
I/O, never a wait. Its own thread wakes ``rate_hz`` times a second, takes what
was filed, encodes it (:mod:`gcs.remote.encode`) and puts one sample per key.

- States are coalesced: the latest of each vehicle since the last sample,
  and a big swarm's states go less often: at most ``states_per_s`` states a
  second (1,000 vehicles at 2,000 a second: a states sample every 0.5 s), so
  encoding never takes the loop's share of the interpreter;
  every ``full_every_s`` the sample holds every vehicle's latest state, so a
  console that joins late soon knows every vehicle (a silent one too).
- Events wait in a bounded queue (``event_limit``); when it is full the
  oldest is dropped and counted (``events_dropped``), so a mission that
  floods events cannot grow memory.
- Puts use Zenoh's ``DROP`` congestion control: a subscriber that is slow,
  stalled or gone makes Zenoh drop samples for it; nothing waits for it.
  A failing put is counted (``put_errors``) and the thread goes on.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from drivers.events import Event
from drivers.state import VehicleState
from gcs.remote import encode
from gcs.remote.keys import ConsoleKeys
from mocap.transport import import_zenoh

if TYPE_CHECKING:  # pragma: no cover - the mission imports this module
    from gcs.mission.progress import MissionProgress
    from gcs.mission.summary import RunSummary

log = logging.getLogger(__name__)

CLOSE_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class PublisherStats:
    """What the publisher did since it started."""

    samples: int
    states_sent: int
    events_sent: int
    events_dropped: int
    put_errors: int

    def to_record(self) -> dict[str, int]:
        return dict(self.__dict__)


class ConsolePublisher:
    """Files the mission's streams on the loop thread; puts them on ``session`` from its own thread.

    Args:
        session: an open Zenoh session (not closed here).
        keys: where to put.
        rate_hz: samples per second and key, at most.
        full_every_s: how often a states sample holds every vehicle, changed or not.
        states_per_s: the most vehicle states encoded per second (a big swarm's samples come less often).
        event_limit: events waiting beyond this drop the oldest (counted).
        now_s: the mission clock, for the time stamp of a states sample.
    """

    def __init__(
        self,
        session: Any,
        keys: ConsoleKeys,
        *,
        rate_hz: float = 10.0,
        event_limit: int = 1000,
        full_every_s: float = 1.0,
        states_per_s: float = 2000.0,
        now_s: Callable[[], float],
    ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"console.publish_rate_hz: must be positive, got {rate_hz}")
        if event_limit < 1:
            raise ValueError(f"console.event_limit: must be at least 1, got {event_limit}")
        zenoh = import_zenoh()
        self._keys = keys
        self._period_s = 1.0 / rate_hz
        self._event_limit = event_limit
        self._now_s = now_s
        self._lock = threading.Lock()
        self._states: dict[str, VehicleState] = {}
        self._latest: dict[str, VehicleState] = {}
        self._full_every_s = full_every_s
        self._last_full_s = -math.inf
        self._states_per_s = states_per_s
        self._next_states_s = -math.inf
        self._events: collections.deque[Event] = collections.deque()
        self._progress: MissionProgress | None = None
        self._summary: RunSummary | None = None
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._samples = self._states_sent = self._events_sent = self._events_dropped = self._put_errors = 0
        self._publishers = {
            key: session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.DATA)
            for key in keys.streams
        }

    # -- the loop thread: file and return -----------------------------------------

    def on_state(self, state: VehicleState) -> None:
        with self._lock:
            self._states[state.vehicle_id] = state
            self._latest[state.vehicle_id] = state

    def on_event(self, event: Event) -> None:
        with self._lock:
            if len(self._events) >= self._event_limit:
                self._events.popleft()
                self._events_dropped += 1
            self._events.append(event)

    def on_progress(self, progress: MissionProgress) -> None:
        self._progress = progress

    def finish(self, summary: RunSummary) -> None:
        """The mission is over: its summary goes out with the last samples."""
        self._summary = summary
        self._wake.set()

    # -- the publishing thread ----------------------------------------------------

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="console-publisher", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            self._wake.wait(self._period_s)
            self._wake.clear()
            self.flush()

    def flush(self) -> None:
        """Put what was filed since the last flush (one sample per key with news)."""
        now = time.monotonic()
        states_due = now >= self._next_states_s
        full = states_due and now - self._last_full_s >= self._full_every_s
        with self._lock:
            states: dict[str, VehicleState] = {}
            if states_due:
                states = dict(self._latest) if full else self._states
                self._states = {}
            events = list(self._events)
            self._events.clear()
        if full:
            self._last_full_s = now
        if states:
            self._next_states_s = now + max(self._period_s, len(states) / self._states_per_s) - 0.5 * self._period_s
        progress, self._progress = self._progress, None
        summary, self._summary = self._summary, None
        if states and self._put(self._keys.states, lambda: encode.encode_states(self._now_s(), states.values())):
            self._states_sent += len(states)
        if progress is not None:
            self._put(self._keys.progress, lambda: encode.encode_progress(progress))
        if events and self._put(self._keys.events, lambda: encode.encode_events(events)):
            self._events_sent += len(events)
        if summary is not None:
            self._put(self._keys.end, lambda: encode.encode_summary(summary))

    def _put(self, key: str, encode: Callable[[], bytes]) -> bool:
        try:
            self._publishers[key].put(encode())
        except Exception as error:  # noqa: BLE001 - counted; a console must never stop the publisher
            self._put_errors += 1
            log.warning("console publisher: put on %s failed: %s", key, error)
            return False
        self._samples += 1
        return True

    def matched(self) -> bool:
        """Whether some console subscribes to the states now."""
        publisher = self._publishers.get(self._keys.states)
        return publisher is not None and bool(publisher.matching_status.matching)

    def stats(self) -> PublisherStats:
        return PublisherStats(self._samples, self._states_sent, self._events_sent, self._events_dropped, self._put_errors)

    def close(self) -> None:
        """Stop the thread (bounded), put what is left, undeclare."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(CLOSE_TIMEOUT_S)
            if self._thread.is_alive():
                log.warning("console publisher: its thread did not stop within %.1f s", CLOSE_TIMEOUT_S)
            self._thread = None
        self.flush()
        for publisher in self._publishers.values():
            try:
                publisher.undeclare()
            except Exception as error:  # noqa: BLE001 - the session may be closing already
                log.debug("undeclare console publisher: %s", error)
        self._publishers = {}
