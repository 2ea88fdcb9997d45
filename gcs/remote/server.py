"""The GCS's console session: its state published for remote consoles, and their commands taken or refused.

:class:`ConsoleServer` owns one Zenoh session of its own (not the mocap
one), listening by default on ``tcp/127.0.0.1:7448``. On it:

- a :class:`~gcs.remote.publisher.ConsolePublisher` puts vehicle states,
  progress, events and, at the end, the run summary;
- the ``info`` queryable answers with the mission (its configuration, every
  password left out: :func:`gcs.config.public.public_record`) and whether this GCS takes
  commands;
- the ``command`` queryable takes an operator command
  (``{"command": OperatorCommand.to_record(), "console": NAME}``). Zenoh
  hands queries to a bounded queue (a flood drops the newest, answered
  "busy"); a worker thread reads them and, for a GCS that takes commands,
  runs the command on the loop (:meth:`Mission.operator`, bounded wait) and
  replies with the :class:`~gcs.console.commands.CommandResult`. A
  read-only GCS, or a malformed command, gets a refusal and a
  :class:`~gcs.remote.events.RemoteCommandRefused` event on the bus.

The session's access control (:mod:`gcs.remote.access`) lets only the
operators' identities reach ``command`` when ``console.operators`` names any.
Nothing here can stall the loop: the loop only files data and runs a command
it is handed; every Zenoh call happens on Zenoh's or this module's threads.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import dataclasses
import json
import logging
import queue
import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from drivers.events import Event
from gcs.bus import TelemetryBus, Unsubscribe
from gcs.config.models import ConsoleConfig, MissionConfig
from gcs.config.public import public_record
from gcs.console.commands import CommandError, CommandResult, OperatorCommand
from gcs.remote.access import console_access_control
from gcs.remote.encode import dumps
from gcs.remote.events import ConsoleListening, RemoteCommandRefused
from gcs.remote.keys import ConsoleKeys
from gcs.remote.publisher import ConsolePublisher, PublisherStats
from mocap.errors import MocapError
from mocap.transport import ZenohSettings, listening_endpoints, open_session

if TYPE_CHECKING:  # pragma: no cover - the mission imports this module
    from gcs.mission.progress import ProgressListener
    from gcs.mission.summary import RunSummary

log = logging.getLogger(__name__)

DEFAULT_CONSOLE_ENDPOINT = "tcp/127.0.0.1:7448"
COMMAND_QUEUE = 16
"""Commands waiting for the worker beyond this are answered "busy" at once."""
COMMAND_TIMEOUT_S = 2.0
"""How long the worker waits for the loop to run a command before answering that it timed out."""

Operator = Callable[[OperatorCommand, str], CommandResult]
"""``Mission.operator(command, source)``."""
SubscribeProgress = Callable[["ProgressListener"], Unsubscribe]


class ConsoleUnavailable(RuntimeError):
    """The console session could not be opened (a taken port, bad certificates, ...): nothing has flown yet."""


def console_settings(config: ConsoleConfig, keys: ConsoleKeys) -> ZenohSettings:
    """The console session's Zenoh settings: ``console.zenoh``, listening on 7448 by default, with its access control."""
    fields = dataclasses.asdict(config.zenoh)
    if not (fields["listen"] or fields["connect"] or fields["router"]) and fields["mode"] == "peer":
        fields["listen"] = (DEFAULT_CONSOLE_ENDPOINT,)
    operators = config.operators
    access = console_access_control(keys, operators.usernames, operators.cert_common_names)
    return ZenohSettings(**fields, adminspace=True, access_control=access)


def commands_enabled(config: ConsoleConfig) -> bool:
    """Whether remote commands are taken: some operator identity is named (the config checks it can be authenticated)."""
    return bool(config.operators.usernames or config.operators.cert_common_names)


def encode_result(result: CommandResult) -> bytes:
    return dumps({"command": result.command.to_record(), "accepted": result.accepted, "reason": result.reason, "time_s": result.time_s})


class ConsoleServer:
    """One mission's console session. Build with :meth:`open` on the running loop; :meth:`close` at the end."""

    def __init__(
        self,
        session: Any,
        settings: ZenohSettings,
        mission: MissionConfig,
        keys: ConsoleKeys,
        bus: TelemetryBus,
        operator: Operator,
        loop: asyncio.AbstractEventLoop,
    ) -> None:
        self.settings = settings
        self.keys = keys
        config = mission.console
        self.commands = commands_enabled(config)
        self._session = session
        self._bus = bus
        self._operator = operator
        self._loop = loop
        self._closed = threading.Event()
        self._queue: queue.Queue[Any] = queue.Queue(COMMAND_QUEUE)
        self.commands_busy = 0
        self.commands_refused = 0
        self.commands_taken = 0
        self.publisher = ConsolePublisher(
            session, keys, rate_hz=config.publish_rate_hz, event_limit=config.event_limit, now_s=bus.clock.now_s
        )
        self._info = dumps(
            {"config": public_record(mission), "commands": self.commands, "root": keys.root, "publish_rate_hz": config.publish_rate_hz}
        )
        self._queryables = [
            session.declare_queryable(keys.info, self._on_info),
            session.declare_queryable(keys.command, self._on_command),
        ]
        self._worker = threading.Thread(target=self._serve_commands, name="console-commands", daemon=True)
        self._unsubscribes: list[Unsubscribe] = []
        self.endpoints: list[str] = []

    @classmethod
    async def open(
        cls, config: MissionConfig, bus: TelemetryBus, subscribe_progress: SubscribeProgress, operator: Operator
    ) -> ConsoleServer:
        """Open the session (on a worker thread: Zenoh's open takes about half a second) and start publishing.

        Raises :class:`ConsoleUnavailable` saying why it could not open.
        """
        keys = ConsoleKeys.of(config.name, config.console.prefix)
        try:
            settings = console_settings(config.console, keys)
            session = await asyncio.to_thread(open_session, settings)
        except MocapError as error:  # SettingsError, ListenError, TransportError
            raise ConsoleUnavailable(str(error)) from error
        loop = asyncio.get_running_loop()
        try:
            server = cls(session, settings, config, keys, bus, operator, loop)
            server.endpoints = await asyncio.to_thread(listening_endpoints, session)
        except BaseException:
            session.close()
            raise
        server._start(subscribe_progress)
        return server

    def _start(self, subscribe_progress: SubscribeProgress) -> None:
        publisher = self.publisher
        for vehicle_id in self._bus.vehicle_ids:
            state = self._bus.latest(vehicle_id)
            if state is not None:
                publisher.on_state(state)
        self._unsubscribes = [
            self._bus.subscribe_states(publisher.on_state),
            self._bus.subscribe_events(publisher.on_event),
            subscribe_progress(publisher.on_progress),
        ]
        publisher.start()
        self._worker.start()
        mode = "operators may command" if self.commands else "read-only"
        log.info("console: publishing under %s/** at %s (%s)", self.keys.root, ", ".join(self.endpoints), mode)
        self._bus.publish_event(
            ConsoleListening(
                self._bus.clock.now_s(), None, f"console: listening at {', '.join(self.endpoints)} ({mode})",
                tuple(self.endpoints), self.commands,
            )
        )  # fmt: skip

    # -- Zenoh's threads ------------------------------------------------------------

    def _on_info(self, query: Any) -> None:
        with query:
            query.reply(self.keys.info, self._info)

    def _on_command(self, query: Any) -> None:
        try:
            self._queue.put_nowait(query)
        except queue.Full:
            self.commands_busy += 1
            with query:
                query.reply_err(b"busy: too many commands waiting")

    # -- the command worker -------------------------------------------------------------

    def _serve_commands(self) -> None:
        while not self._closed.is_set():
            try:
                query = self._queue.get(timeout=0.2)
            except queue.Empty:
                continue
            with query:
                try:
                    query.reply(self.keys.command, self._answer(query))
                except Exception as error:  # noqa: BLE001 - a console gone mid-reply must not end the worker
                    log.warning("console: reply to a command failed: %s", error)

    def _answer(self, query: Any) -> bytes:
        """The reply to one command query (runs the command on the loop when it is taken)."""
        payload = query.payload.to_bytes() if query.payload is not None else b""
        try:
            request = json.loads(payload)
            if not isinstance(request, dict):
                raise CommandError("expected {'command': {...}, 'console': NAME}")
            console = str(request.get("console", ""))
            command = OperatorCommand.from_record(request.get("command"))  # type: ignore[arg-type]  # from_record checks it is a mapping
        except (ValueError, CommandError) as error:
            return self._refuse(payload.decode(errors="replace")[:200], "", f"malformed command: {error}")
        if not self.commands:
            return self._refuse(command.describe(), console, "this GCS takes no remote commands (read-only console)", command)
        future = asyncio.run_coroutine_threadsafe(self._run(command, console), self._loop)
        try:
            result = future.result(COMMAND_TIMEOUT_S)
        except (concurrent.futures.TimeoutError, RuntimeError) as error:
            future.cancel()
            return self._refuse(command.describe(), console, f"the mission did not take it in time ({error or 'timeout'})", command)
        self.commands_taken += 1
        return encode_result(result)

    async def _run(self, command: OperatorCommand, console: str) -> CommandResult:
        return self._operator(command, f"remote console {console or '(unnamed)'}")

    def _refuse(self, described: str, console: str, reason: str, command: OperatorCommand | None = None) -> bytes:
        self.commands_refused += 1
        now_s = self._bus.clock.now_s()
        event = RemoteCommandRefused(
            now_s, command.vehicle_id if command else None, f"remote command refused: {described}: {reason}", described, console
        )
        self._publish_event(event)
        log.warning("%s", event.reason)
        record = command.to_record() if command is not None else {"kind": "unknown"}
        return dumps({"command": record, "accepted": False, "reason": reason, "time_s": now_s})

    def _publish_event(self, event: Event) -> None:
        try:
            self._loop.call_soon_threadsafe(self._bus.publish_event, event)
        except RuntimeError:  # the loop has closed
            log.debug("console: no loop for %s", event.kind)

    # -- the end ----------------------------------------------------------------------

    def stats(self) -> PublisherStats:
        return self.publisher.stats()

    def close(self, summary: RunSummary | None = None) -> None:
        """Put the summary (when given) and what is left, stop the threads, close the session."""
        for unsubscribe in self._unsubscribes:
            unsubscribe()
        self._unsubscribes = []
        if summary is not None:
            self.publisher.finish(summary)
        self.publisher.close()
        self._closed.set()
        if self._worker.is_alive():
            self._worker.join(COMMAND_TIMEOUT_S + 0.5)
        for queryable in self._queryables:
            try:
                queryable.undeclare()
            except Exception as error:  # noqa: BLE001 - the session may be closing already
                log.debug("undeclare console queryable: %s", error)
        self._queryables = []
        self._session.close()
