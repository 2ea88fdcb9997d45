"""The live view: foxglove-sdk's WebSocket server, fed from a mission's ticks, off the loop's path.

The mission hands every tick record to :meth:`LiveView.offer` on the loop's
thread, which only keeps the latest record (a reference: records are
frozen) and wakes the view's own thread; its bus's events go the same way
(:meth:`LiveView.offer_event`, the latest :data:`EVENT_BACKLOG` kept) to
``/flysafe/event``, as in the flight log. That thread encodes the scene, the
poses and the metrics (:mod:`gcs.foxglove.ticks`) at most ``max_rate_hz``
times a second of wall time, and only while a client is subscribed, and
logs them to the SDK's channels; the SDK's server sends them on its own
threads. A failure there is logged and counted, never raised into the
mission. Open ``ws://HOST:PORT`` in Foxglove (docs/foxglove.md).

Usage::

    with LiveView(mission.config, port=8765) as view:
        view.attach(mission)
        await mission.run()
"""

from __future__ import annotations

import collections
import ipaddress
import json
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, Self

import foxglove

from gcs.config.models import MissionConfig
from gcs.foxglove.channels import ChannelSpec, foxglove_channels
from gcs.foxglove.scene import time_ns
from gcs.foxglove.ticks import TickEncoder, TickMessages
from gcs.foxglove.topics import METRICS_TOPIC, POSES_TOPIC, SCENE_TOPIC
from gcs.log.jsonvalue import json_value
from gcs.log.schemas import EVENT_SCHEMA, EVENT_TOPIC, SCHEMA_ENCODING, schema_bytes

if TYPE_CHECKING:
    from drivers.events import Event
    from gcs.log.records import TickRecord

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
"""Foxglove's usual WebSocket port."""
DEFAULT_MAX_RATE_HZ = 20.0
CLOSE_TIMEOUT_S = 2.0
EVENT_BACKLOG = 1000
"""Events waiting for the view's thread beyond this many: the oldest are dropped (and counted)."""

EVENT_CHANNEL = ChannelSpec(EVENT_TOPIC, str(EVENT_SCHEMA["title"]), SCHEMA_ENCODING, schema_bytes(EVENT_SCHEMA), "json")
"""The flight log's event topic, live."""


class LiveViewError(RuntimeError):
    """The live view's server cannot be started (the message says where and why)."""


class EventSource(Protocol):
    def subscribe_events(self, listener: Callable[[Event], None]) -> Callable[[], None]: ...


class TickSource(Protocol):
    """What the live view attaches to: a :class:`gcs.mission.Mission` (its ticks and its bus's events)."""

    @property
    def bus(self) -> EventSource: ...

    def subscribe_ticks(self, listener: Callable[[TickRecord], None]) -> Callable[[], None]: ...


@dataclass(frozen=True)
class LiveViewStats:
    """What the live view did, since it started."""

    ticks_offered: int
    frames_sent: int
    ticks_skipped: int  # offered but replaced by a newer one, rate-limited, or nobody subscribed
    errors: int
    events_sent: int = 0
    events_dropped: int = 0  # beyond the backlog
    cpu_s: float = 0.0  # CPU time of the view's thread encoding and sending (the load it adds to the process)


def is_loopback(host: str) -> bool:
    """True for ``localhost`` and any loopback address (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _channel(spec: ChannelSpec, context: foxglove.Context) -> foxglove.Channel:
    schema = foxglove.Schema(name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data)
    return foxglove.Channel(
        spec.topic, schema=schema, message_encoding=spec.message_encoding, context=context, metadata=dict(spec.metadata)
    )


class LiveView:
    """A Foxglove WebSocket server streaming one mission's scene, poses and metrics.

    Args:
        config: the mission (vehicles, arena, goals, downdraft).
        host: the address to listen on; loopback unless asked otherwise.
        port: the TCP port; 0 picks a free one (see :attr:`port`).
        max_rate_hz: at most this many frames a second (wall time) per client.

    Raises :class:`LiveViewError` when the server cannot listen there.
    """

    def __init__(
        self,
        config: MissionConfig,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        max_rate_hz: float = DEFAULT_MAX_RATE_HZ,
    ) -> None:
        if not 0 <= port <= 65535:
            raise ValueError(f"port must be 0..65535, got {port}")
        if not max_rate_hz > 0:
            raise ValueError(f"max_rate_hz must be > 0, got {max_rate_hz}")
        self._encoder = TickEncoder(config)
        self._min_interval_s = 1.0 / max_rate_hz
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name=f"FlySafe {config.name}", host=host, port=port, context=self._context)
        except (RuntimeError, OSError, ValueError) as error:  # the SDK reports a bind failure as RuntimeError (FoxgloveError)
            raise LiveViewError(f"cannot start the Foxglove live view on {host}:{port}: {error}") from error
        self.host = host
        self.port = int(self._server.port)
        if not is_loopback(host):
            log.warning("the Foxglove live view listens on %s:%d: reachable from other machines, without authentication", host, self.port)
        specs = (*foxglove_channels(self._encoder.vehicle_ids), EVENT_CHANNEL)
        try:
            self._channels = {spec.topic: _channel(spec, self._context) for spec in specs}
        except BaseException:
            self._server.stop()
            raise
        self._events: collections.deque[Event] = collections.deque()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._latest: TickRecord | None = None
        self._closing = False
        self._unsubscribe: list[Callable[[], None]] = []
        self._offered = self._sent = self._skipped = self._errors = 0
        self._events_sent = self._events_dropped = 0
        self._cpu_s = 0.0
        self._thread = threading.Thread(target=self._run, name="foxglove-live-view", daemon=True)
        self._thread.start()
        log.info("Foxglove live view on %s", self.url)

    @property
    def url(self) -> str:
        """The address to open in Foxglove."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def attach(self, mission: TickSource) -> None:
        """Stream ``mission``'s ticks and events (until :meth:`close`)."""
        if self._unsubscribe:
            raise RuntimeError("the live view is already attached to a mission")
        self._unsubscribe = [mission.subscribe_ticks(self.offer), mission.bus.subscribe_events(self.offer_event)]

    def offer(self, record: TickRecord) -> None:
        """Hand over one tick (loop thread): keeps a reference, wakes the view's thread; never blocks."""
        with self._lock:
            self._offered += 1
            if self._latest is not None:
                self._skipped += 1
            self._latest = record
        self._wake.set()

    def offer_event(self, event: Event) -> None:
        """Hand over one event (loop thread); past :data:`EVENT_BACKLOG` waiting, the oldest is dropped."""
        with self._lock:
            if len(self._events) >= EVENT_BACKLOG:
                self._events.popleft()
                self._events_dropped += 1
            self._events.append(event)
        self._wake.set()

    def stats(self) -> LiveViewStats:
        with self._lock:
            return LiveViewStats(
                self._offered, self._sent, self._skipped, self._errors, self._events_sent, self._events_dropped, self._cpu_s
            )

    def close(self) -> None:
        """Stop streaming and stop the server. Safe to call twice."""
        for unsubscribe in self._unsubscribe:
            unsubscribe()
        self._unsubscribe = []
        if self._closing:
            return
        self._closing = True
        self._wake.set()
        self._thread.join(CLOSE_TIMEOUT_S)
        if self._thread.is_alive():
            log.warning("the Foxglove live view's thread did not stop within %.1f s", CLOSE_TIMEOUT_S)
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
        stats = self.stats()
        log.info(
            "Foxglove live view stopped: %d frames sent, %d ticks skipped, %d errors", stats.frames_sent, stats.ticks_skipped, stats.errors
        )

    # -- the view's thread ------------------------------------------------------

    def _subscribed(self) -> bool:
        return any(channel.has_sinks() for channel in self._channels.values())

    def _take(self) -> TickRecord | None:
        with self._lock:
            record, self._latest = self._latest, None
            return record

    def _take_events(self) -> list[Event]:
        with self._lock:
            events = list(self._events)
            self._events.clear()
            return events

    def _run(self) -> None:
        next_due_s = 0.0
        while not self._closing:
            self._wake.wait()
            self._wake.clear()
            started_s = time.thread_time()
            self._send_events(self._take_events())
            self._count_cpu(started_s)
            wait_s = next_due_s - time.monotonic()
            if wait_s > 0 and not self._closing:
                time.sleep(wait_s)  # the view's own thread: rate-limits the frames, never the mission
            record = self._take()
            if record is None or self._closing:
                continue
            if not self._subscribed():
                with self._lock:
                    self._skipped += 1
                continue
            next_due_s = time.monotonic() + self._min_interval_s
            started_s = time.thread_time()
            self._send(record)
            self._count_cpu(started_s)

    def _count_cpu(self, started_s: float) -> None:
        spent_s = time.thread_time() - started_s
        with self._lock:
            self._cpu_s += spent_s

    def _send(self, record: TickRecord) -> None:
        try:
            messages = self._encoder.encode(record)
            self._publish(messages)
        except Exception:  # the live view must never take the mission down
            with self._lock:
                self._errors += 1
                first = self._errors == 1
            if first:
                log.exception("the Foxglove live view failed to send a tick; it goes on with the next")
            return
        with self._lock:
            self._sent += 1

    def _send_events(self, events: list[Event]) -> None:
        channel = self._channels[EVENT_TOPIC]
        if not events or not channel.has_sinks():
            return
        sent = 0
        for event in events:  # events are few (changes, interventions), not one per vehicle per tick
            try:
                data = json.dumps(json_value(event.to_record()), separators=(",", ":"), allow_nan=False).encode("utf-8")
                channel.log(data, log_time=time_ns(event.time_s))
                sent += 1
            except Exception:  # the live view must never take the mission down
                with self._lock:
                    self._errors += 1
                log.debug("the Foxglove live view could not send event %r", event, exc_info=True)
        with self._lock:
            self._events_sent += sent

    def _publish(self, messages: TickMessages) -> None:
        self._channels[SCENE_TOPIC].log(messages.scene, log_time=messages.time_ns)
        self._channels[POSES_TOPIC].log(messages.poses, log_time=messages.time_ns)
        self._channels[METRICS_TOPIC].log(messages.metrics, log_time=messages.time_ns)
