"""One clock abstraction for wall time and simulated time.

Everything that waits (the mission loop, drivers, simulated vehicles) waits
through a :class:`Clock`, never through ``asyncio.sleep`` or ``time`` directly,
so the same code runs in real time and on a simulated clock.

:class:`SimClock` is a discrete-event scheduler: simulated time only advances
while some task is sleeping on it and every other task has had its turn.
Time then jumps to the earliest pending deadline, stepping the registered
*steppers* (the physics) up to it on the way. With ``realtime=True`` the same
schedule is paced against the wall clock, so a simulated flight can be watched.

"Every other task has had its turn" is judged from the clock's own
bookkeeping, not from the event loop's internals: every sleeper the clock
woke must have resumed, and then the clock must have seen no activity (no new
sleeper, no sleeper resuming or cancelled) for ``quiet_yields`` consecutive
event-loop turns. A turn is one ``asyncio.sleep(0)``, and each turn also
polls the loop's sockets, so a chain of up to ``quiet_yields`` hand-offs
outside the clock (a datagram answered, an event set and awaited) finishes
before time moves on. asyncio runs ready callbacks in FIFO order, so the
schedule is as deterministic as the tasks themselves.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
import logging
import time
from collections.abc import Awaitable, Callable
from typing import Protocol, TypeVar

log = logging.getLogger(__name__)

T = TypeVar("T")

DEFAULT_QUIET_YIELDS = 4
"""Event-loop turns without clock activity before :class:`SimClock` lets time jump."""

Stepper = Callable[[float], None]
"""Called with the new time in seconds each time the clock advances."""


class ClockTimeout(Exception):
    """A :meth:`Clock.wait_for` ran out of time."""


class Clock(Protocol):
    """Time in seconds and the means to wait for it."""

    def now_s(self) -> float:
        """Current time in seconds (monotonic)."""

    async def sleep(self, duration_s: float) -> None:
        """Wait ``duration_s`` seconds of this clock's time."""

    async def sleep_until(self, time_s: float) -> None:
        """Wait until this clock reads at least ``time_s``."""


async def wait_for(clock: Clock, awaitable: Awaitable[T], timeout_s: float) -> T:
    """Await ``awaitable`` for at most ``timeout_s`` seconds of ``clock`` time.

    Raises :class:`ClockTimeout` when time runs out; the awaitable is cancelled.
    """
    task = asyncio.ensure_future(awaitable)
    timer = asyncio.ensure_future(clock.sleep(timeout_s))
    try:
        done, _ = await asyncio.wait({task, timer}, return_when=asyncio.FIRST_COMPLETED)
    except BaseException:
        task.cancel()
        timer.cancel()
        raise
    if task in done:
        timer.cancel()
        return task.result()
    task.cancel()
    raise ClockTimeout(f"timed out after {timeout_s:g} s")


class WallClock:
    """Real time from ``time.monotonic``."""

    def __init__(self) -> None:
        self._origin = time.monotonic()

    def now_s(self) -> float:
        return time.monotonic() - self._origin

    async def sleep(self, duration_s: float) -> None:
        await asyncio.sleep(max(0.0, duration_s))

    async def sleep_until(self, time_s: float) -> None:
        await asyncio.sleep(max(0.0, time_s - self.now_s()))


class SimClock:
    """Simulated time that advances only when every ready task is waiting on it.

    Args:
        start_s: initial time.
        realtime: pace simulated time against the wall clock (for watching a
            simulated flight); ``False`` runs as fast as the machine allows.
        realtime_step_s: in real time, time moves in steps of at most this,
            so steppers (the physics, its telemetry) run at an even pace
            instead of in bursts between far-apart deadlines.
        quiet_yields: event-loop turns without clock activity after which
            every task counts as waiting (see the module docstring).
        max_settle_yields: bound on the event-loop turns given to tasks
            before time jumps (guards against a task that never waits).
    """

    def __init__(
        self,
        start_s: float = 0.0,
        *,
        realtime: bool = False,
        realtime_step_s: float = 0.005,
        quiet_yields: int = DEFAULT_QUIET_YIELDS,
        max_settle_yields: int = 1000,
    ) -> None:
        if not 1 <= quiet_yields <= max_settle_yields:
            raise ValueError(f"quiet_yields must be within 1..max_settle_yields ({max_settle_yields}), got {quiet_yields!r}")
        self._now_s = float(start_s)
        self._realtime = realtime
        self._realtime_step_s = realtime_step_s
        self._quiet_yields = quiet_yields
        self._max_settle_yields = max_settle_yields
        self._activity = 0
        """Counts clock events: a sleeper registered, resumed or cancelled."""
        self._woken_unresumed = 0
        """Sleepers woken by an advance that have not run yet."""
        self._waiters: list[tuple[float, int, asyncio.Future[None]]] = []
        self._sequence = itertools.count()
        self._steppers: list[Stepper] = []
        self._runner: asyncio.Task[None] | None = None
        self._wall_origin: float | None = None

    @property
    def realtime(self) -> bool:
        return self._realtime

    def now_s(self) -> float:
        return self._now_s

    def add_stepper(self, stepper: Stepper) -> None:
        """Register a callback stepped (with the new time) on every advance."""
        self._steppers.append(stepper)

    def remove_stepper(self, stepper: Stepper) -> None:
        if stepper in self._steppers:
            self._steppers.remove(stepper)

    def advance_to(self, time_s: float) -> None:
        """Move time forward to ``time_s`` at once, stepping the steppers.

        For tests and tools that drive time by hand; sleeping tasks whose
        deadline has passed wake on their next turn.
        """
        if time_s < self._now_s:
            return
        self._now_s = time_s
        for stepper in tuple(self._steppers):
            stepper(time_s)
        self._wake_due()

    async def sleep(self, duration_s: float) -> None:
        await self.sleep_until(self._now_s + max(0.0, duration_s))

    async def sleep_until(self, time_s: float) -> None:
        loop = asyncio.get_running_loop()
        future: asyncio.Future[None] = loop.create_future()
        heapq.heappush(self._waiters, (max(time_s, self._now_s), next(self._sequence), future))
        self._activity += 1
        if self._runner is None or self._runner.done():
            self._runner = loop.create_task(self._run(), name="SimClock")
        try:
            await future
        finally:
            self._activity += 1
            if future.done() and not future.cancelled():
                self._woken_unresumed -= 1

    async def _settle(self) -> None:
        """Give every task its turn, so all sleepers are registered (see the module docstring)."""
        seen = self._activity
        quiet = 0
        for _ in range(self._max_settle_yields):
            await asyncio.sleep(0)
            if self._activity != seen:
                seen = self._activity
                quiet = 0
            elif self._woken_unresumed == 0:
                quiet += 1
                if quiet >= self._quiet_yields:
                    return
        log.debug("SimClock: tasks still busy after %d turns", self._max_settle_yields)

    def _wake_due(self) -> None:
        while self._waiters and self._waiters[0][0] <= self._now_s:
            _, _, future = heapq.heappop(self._waiters)
            if not future.done():
                future.set_result(None)
                self._woken_unresumed += 1

    async def _run(self) -> None:
        while True:
            await self._settle()
            self._drop_cancelled()
            if not self._waiters:
                return
            deadline_s = self._waiters[0][0]
            if self._realtime:
                deadline_s = min(deadline_s, self._now_s + self._realtime_step_s)
                await self._pace_to(deadline_s)
            self.advance_to(deadline_s)

    def _drop_cancelled(self) -> None:
        while self._waiters and self._waiters[0][2].done():
            heapq.heappop(self._waiters)

    async def _pace_to(self, deadline_s: float) -> None:
        if self._wall_origin is None:
            self._wall_origin = time.monotonic() - self._now_s
        delay_s = self._wall_origin + deadline_s - time.monotonic()
        if delay_s > 0:
            await asyncio.sleep(delay_s)
