"""MAVLink commands with the command protocol's acknowledgement, retries and timeout.

A COMMAND_LONG is sent and its COMMAND_ACK awaited for ``ack_timeout_s`` of
the driver's clock; without an answer it is sent again with ``confirmation``
raised by one (so the vehicle can tell a retry from a new command), up to
``retries`` times. MAV_RESULT_IN_PROGRESS keeps the command waiting for its
final answer; ACCEPTED returns the ACK; any other result raises
:class:`~drivers.errors.CommandRejected` carrying the :class:`MavResult` and
the vehicle's own explanation (the STATUSTEXT it sent while refusing).
Commands of the same id to one vehicle go one at a time, since an ACK names
only the command id.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from dataclasses import dataclass

from drivers.errors import CommandRejected, CommandTimeout
from drivers.mavlink.dialect import MavResult, mavlink
from sim.kernel.clock import Clock, ClockTimeout, wait_for

log = logging.getLogger(__name__)

IN_PROGRESS_TIMEOUT_S = 10.0
NO_PARAMS = (0.0,) * 7


@dataclass(frozen=True)
class CommandTarget:
    system_id: int
    component_id: int


class CommandClient:
    """Sends commands to one vehicle and matches their acknowledgements.

    Args:
        send: sends a message over the vehicle's link.
        explain: returns the vehicle's recent warnings since a time (for rejections).
    """

    def __init__(
        self,
        vehicle_id: str,
        target: CommandTarget,
        clock: Clock,
        send: Callable[[object], None],
        explain: Callable[[float], str],
        ack_timeout_s: float,
        retries: int,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.target = target
        self.clock = clock
        self._send = send
        self._explain = explain
        self.ack_timeout_s = ack_timeout_s
        self.retries = retries
        self._waiting: dict[int, asyncio.Future] = {}
        self._locks: dict[int, asyncio.Lock] = {}
        self.sent = 0
        self.acks = 0
        self.stray_acks = 0

    def on_ack(self, ack) -> None:
        """Feed every COMMAND_ACK from the vehicle here."""
        self.acks += 1
        future = self._waiting.get(ack.command)
        if future is None or future.done():
            self.stray_acks += 1
            return
        future.set_result(ack)

    async def run(
        self,
        name: str,
        command: int,
        params: tuple[float, ...] = NO_PARAMS,
        *,
        ack_timeout_s: float | None = None,
        retries: int | None = None,
    ):
        """Send ``command`` and return its accepting COMMAND_ACK; raise on refusal or silence."""
        params = tuple(float(value) for value in params) + (0.0,) * (7 - len(params))
        ack_timeout_s = self.ack_timeout_s if ack_timeout_s is None else ack_timeout_s
        retries = self.retries if retries is None else retries
        lock = self._locks.setdefault(command, asyncio.Lock())
        async with lock:
            started_s = self.clock.now_s()
            loop = asyncio.get_running_loop()
            for attempt in range(retries + 1):
                future = loop.create_future()
                self._waiting[command] = future
                self._send(
                    mavlink.MAVLink_command_long_message(
                        self.target.system_id, self.target.component_id, command, min(attempt, 255), *params
                    )
                )
                self.sent += 1
                try:
                    ack = await wait_for(self.clock, future, ack_timeout_s)
                except ClockTimeout:
                    log.debug("%s: %s (%d) not acknowledged, attempt %d", self.vehicle_id, name, command, attempt + 1)
                    continue
                finally:
                    self._waiting.pop(command, None)
                ack = await self._final(command, ack)
                result = MavResult.of(ack.result)
                if result is MavResult.ACCEPTED:
                    return ack
                raise CommandRejected(self.vehicle_id, name, result, self._explain(started_s))
            raise CommandTimeout(self.vehicle_id, name, ack_timeout_s * (retries + 1))

    async def _final(self, command: int, ack):
        """Wait through MAV_RESULT_IN_PROGRESS answers for the final one."""
        while ack.result == MavResult.IN_PROGRESS:
            future = asyncio.get_running_loop().create_future()
            self._waiting[command] = future
            try:
                ack = await wait_for(self.clock, future, IN_PROGRESS_TIMEOUT_S)
            except ClockTimeout:
                raise CommandTimeout(self.vehicle_id, f"command {command} (in progress)", IN_PROGRESS_TIMEOUT_S) from None
            finally:
                self._waiting.pop(command, None)
        return ack
