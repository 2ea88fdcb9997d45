"""The console's side of a remote GCS: a :class:`~gcs.console.link.ConsoleLink` over Zenoh (``flysafe ui --connect``).

:meth:`RemoteLink.connect` opens a session to the GCS's console endpoint,
finds the mission (the ``info`` queryable under ``<prefix>/*``, or the one
named), and subscribes to its states, progress, events and end. Samples are
decoded on Zenoh's threads (a malformed one is counted in
:attr:`RemoteLink.malformed` and dropped) and handed to the loop with
``call_soon_threadsafe``, where the listeners run.

Commands go as a query on ``<root>/command`` and the reply is their result.
Whether they are taken is the GCS's decision: a read-only GCS refuses each
one; a GCS with operators drops the query of any other identity (its access
control), which this side sees as no answer.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import math
import time
from collections.abc import Callable
from typing import Any

from drivers.events import Event
from drivers.state import VehicleState
from gcs.bus import EventListener, StateListener, Unsubscribe
from gcs.config.public import config_of_public_record
from gcs.console.commands import CommandResult, OperatorCommand
from gcs.console.link import EndListener, MissionDescription, MissionEnd
from gcs.mission.progress import MissionProgress, ProgressListener
from gcs.mission.summary import RunSummary
from gcs.remote import decode
from gcs.remote.encode import dumps
from gcs.remote.keys import DEFAULT_PREFIX, ConsoleKeys
from mocap.errors import MocapError
from mocap.transport import ZenohSettings, connected_peers, import_zenoh, json_replies, open_session
from sim.kernel.fanout import Fanout

log = logging.getLogger(__name__)

COMMAND_TIMEOUT_S = 3.0
NO_ANSWER = (
    "no answer from the GCS: only the operators' identities may command it (its access control drops other consoles' "
    "commands), or it is gone"
)


class RemoteUnavailable(RuntimeError):
    """No GCS answered at the endpoint, or not the mission asked for."""


def find_missions(session: Any, prefix: str, timeout_s: float) -> dict[str, dict[str, Any]]:
    """Root key -> info record of every mission answering under ``prefix`` (blocking)."""
    found: dict[str, dict[str, Any]] = {}
    for info in json_replies(session, f"{prefix}/*/info", timeout_s):  # ConsoleKeys.discovery
        if isinstance(info, dict) and isinstance(info.get("root"), str) and isinstance(info.get("config"), dict):
            found[info["root"]] = info
    return found


class RemoteLink:
    """A console's link to a mission flying in another process, over Zenoh. Build with :meth:`connect`."""

    def __init__(self, session: Any, info: dict[str, Any], loop: asyncio.AbstractEventLoop, console_name: str = "") -> None:
        self._session = session
        self._loop = loop
        self.console_name = console_name
        self.keys = ConsoleKeys(str(info["root"]))
        self.config = config_of_public_record(info["config"])
        self._description = MissionDescription.of_config(self.config)
        self._commands = bool(info.get("commands", False))
        self._states: Fanout[VehicleState] = Fanout("remote state")
        self._events: Fanout[Event] = Fanout("remote event")
        self._progress: Fanout[MissionProgress] = Fanout("remote progress")
        self._ends: Fanout[MissionEnd] = Fanout("remote end")
        self._end: MissionEnd | None = None
        self._clock_s = 0.0  # mission time of the last sample, and the wall time it came
        self._clock_at = time.monotonic()
        self.malformed = 0
        self.received = 0
        self.command_timeout_s = COMMAND_TIMEOUT_S
        self._subscribers = [
            session.declare_subscriber(self.keys.states, self._sample_handler(decode.decode_states, self._take_states)),
            session.declare_subscriber(self.keys.progress, self._sample_handler(decode.decode_progress, self._take_progress)),
            session.declare_subscriber(self.keys.events, self._sample_handler(decode.decode_events, self._take_events)),
            session.declare_subscriber(self.keys.end, self._sample_handler(decode.decode_summary, self._take_end)),
        ]

    @classmethod
    async def connect(
        cls,
        settings: ZenohSettings,
        *,
        mission: str | None = None,
        prefix: str = DEFAULT_PREFIX,
        timeout_s: float = 10.0,
        console_name: str = "",
    ) -> RemoteLink:
        """Open a session with ``settings`` and attach to ``mission`` (or the only one answering under ``prefix``).

        Raises :class:`RemoteUnavailable` when none answers within ``timeout_s``,
        or several do and none is named.
        """
        try:
            session = await asyncio.to_thread(open_session, settings)
        except MocapError as error:
            raise RemoteUnavailable(str(error)) from error
        try:
            info = await asyncio.to_thread(cls._find, session, mission, prefix, timeout_s)
            return cls(session, info, asyncio.get_running_loop(), console_name)
        except BaseException:
            session.close()
            raise

    @staticmethod
    def _find(session: Any, mission: str | None, prefix: str, timeout_s: float) -> dict[str, Any]:
        wanted = None if mission is None else ConsoleKeys.of(mission, prefix).root
        deadline = time.monotonic() + timeout_s
        found: dict[str, dict[str, Any]] = {}
        while time.monotonic() < deadline:
            found = find_missions(session, prefix, min(1.0, max(0.1, deadline - time.monotonic())))
            if wanted is not None and wanted in found:
                return found[wanted]
            if wanted is None and len(found) == 1:
                return next(iter(found.values()))
            if wanted is None and len(found) > 1:
                names = ", ".join(sorted(str(info["config"].get("name")) for info in found.values()))
                raise RemoteUnavailable(f"several missions answer ({names}): name one with --mission")
            time.sleep(0.1)
        where = f"mission {mission!r}" if mission else "a mission"
        if connected_peers(session) == 0:
            raise RemoteUnavailable(
                f"no session with a GCS within {timeout_s:g} s: nothing listens at the endpoint, or it refused this console's "
                "credentials or certificate"
            )
        others = f" (answering: {', '.join(sorted(found))})" if found else ""
        raise RemoteUnavailable(f"no GCS publishing {where} under {prefix}/ answered within {timeout_s:g} s{others}")

    # -- Zenoh's threads: decode, hand over --------------------------------------

    def _sample_handler(self, read: Callable[[bytes], Any], take: Callable[[Any], None]) -> Callable[[Any], None]:
        def handle(sample: Any) -> None:
            try:
                value = read(sample.payload.to_bytes())
            except decode.WireError as error:
                self.malformed += 1
                log.warning("remote console: dropped a malformed sample on %s: %s", sample.key_expr, error)
                return
            self.received += 1
            with contextlib.suppress(RuntimeError):  # the loop has closed
                self._loop.call_soon_threadsafe(take, value)

        return handle

    # -- the loop: deliver ---------------------------------------------------------

    def _tick(self, time_s: float) -> None:
        if math.isfinite(time_s) and time_s >= self._clock_s:
            self._clock_s, self._clock_at = time_s, time.monotonic()

    def _take_states(self, states: list[VehicleState]) -> None:
        for state in states:
            self._states.emit(state)

    def _take_progress(self, progress: MissionProgress) -> None:
        self._tick(progress.time_s)
        self._progress.emit(progress)

    def _take_events(self, events: list[Event]) -> None:
        for event in events:
            self._tick(event.time_s)
            self._events.emit(event)

    def _take_end(self, summary: RunSummary) -> None:
        if self._end is None:
            self._end = MissionEnd(summary)
            self._ends.emit(self._end)

    # -- ConsoleLink ----------------------------------------------------------------

    @property
    def description(self) -> MissionDescription:
        return self._description

    @property
    def commands_allowed(self) -> bool:
        return self._commands

    @property
    def owns_mission(self) -> bool:
        return False

    @property
    def ended(self) -> bool:
        return self._end is not None

    def now_s(self) -> float:
        """The mission's time as the last sample gave it, run on by this machine's clock since (frozen once ended)."""
        if self._end is not None:
            return self._clock_s
        return self._clock_s + (time.monotonic() - self._clock_at)

    def subscribe(self, on_state: StateListener, on_event: EventListener, on_progress: ProgressListener) -> Unsubscribe:
        unsubscribes = [self._states.subscribe(on_state), self._events.subscribe(on_event), self._progress.subscribe(on_progress)]

        def unsubscribe() -> None:
            for each in unsubscribes:
                each()
            unsubscribes.clear()

        return unsubscribe

    def on_end(self, listener: EndListener) -> Unsubscribe:
        if self._end is not None:
            listener(self._end)
            return lambda: None
        return self._ends.subscribe(listener)

    async def submit(self, command: OperatorCommand) -> CommandResult:
        if self._end is not None:
            return CommandResult(command, False, "the mission is over", self.now_s())
        return await asyncio.to_thread(self._ask, command)

    def _ask(self, command: OperatorCommand) -> CommandResult:
        zenoh = import_zenoh()
        payload = dumps({"command": command.to_record(), "console": self.console_name})
        replies = self._session.get(
            self.keys.command, payload=payload, timeout=self.command_timeout_s, congestion_control=zenoh.CongestionControl.DROP
        )
        for reply in replies:
            if reply.ok is None:
                error = reply.err.payload.to_bytes().decode(errors="replace") if reply.err is not None else "error"
                if "imeout" in error:
                    continue
                return CommandResult(command, False, f"the GCS answered: {error}", self.now_s())
            try:
                record = json.loads(reply.ok.payload.to_bytes())
                return CommandResult(command, bool(record["accepted"]), str(record.get("reason", "")), self.now_s())
            except (ValueError, KeyError, TypeError) as error:
                self.malformed += 1
                return CommandResult(command, False, f"unreadable answer from the GCS: {error}", self.now_s())
        return CommandResult(command, False, NO_ANSWER, self.now_s())

    async def close(self) -> RunSummary | None:
        for subscriber in self._subscribers:
            try:
                subscriber.undeclare()
            except Exception as error:  # noqa: BLE001 - the session may be closing already
                log.debug("undeclare remote subscriber: %s", error)
        self._subscribers = []
        await asyncio.to_thread(self._session.close)
        return self._end.summary if self._end is not None else None
