"""SimClock: time jumps only when every task is waiting, judged from the clock's own bookkeeping."""

from __future__ import annotations

import asyncio

import pytest

from sim.kernel.clock import ClockTimeout, SimClock, wait_for


async def test_time_jumps_to_the_earliest_deadline_in_order() -> None:
    clock = SimClock()
    woke: list[tuple[str, float]] = []

    async def sleeper(name: str, duration_s: float) -> None:
        await clock.sleep(duration_s)
        woke.append((name, clock.now_s()))

    await asyncio.gather(sleeper("late", 2.0), sleeper("early", 0.5), sleeper("middle", 1.0))
    assert woke == [("early", 0.5), ("middle", 1.0), ("late", 2.0)]


async def test_a_hand_off_outside_the_clock_finishes_before_time_moves_on() -> None:
    """A woken task sets an event; the task awaiting it sees the same time, not a later one."""
    clock = SimClock()
    ticked = asyncio.Event()
    seen_s: list[float] = []

    async def producer() -> None:
        await clock.sleep(1.0)
        ticked.set()

    async def consumer() -> None:
        await ticked.wait()
        await asyncio.sleep(0)  # two more hops outside the clock
        await asyncio.sleep(0)
        seen_s.append(clock.now_s())

    async def bystander() -> None:
        await clock.sleep(5.0)

    await asyncio.gather(producer(), consumer(), bystander())
    assert seen_s == [1.0]
    assert clock.now_s() == 5.0


async def test_a_task_that_never_waits_on_the_clock_does_not_stop_time() -> None:
    clock = SimClock(max_settle_yields=50)
    spinning = True

    async def spinner() -> None:
        while spinning:
            await asyncio.sleep(0)

    task = asyncio.ensure_future(spinner())
    try:
        await clock.sleep(3.0)
        assert clock.now_s() == 3.0
    finally:
        spinning = False
        await task


async def test_a_cancelled_sleeper_is_forgotten() -> None:
    clock = SimClock()
    doomed = asyncio.ensure_future(clock.sleep(10.0))
    await asyncio.sleep(0)
    doomed.cancel()
    with pytest.raises(ClockTimeout):
        await wait_for(clock, asyncio.Event().wait(), 0.25)
    assert clock.now_s() == 0.25


async def test_the_same_schedule_gives_the_same_times() -> None:
    async def run() -> list[float]:
        clock = SimClock()
        times: list[float] = []

        async def periodic(period_s: float) -> None:
            for _ in range(5):
                await clock.sleep(period_s)
                times.append(clock.now_s())

        await asyncio.gather(periodic(0.3), periodic(0.7), periodic(0.11))
        return times

    assert await run() == await run()


def test_quiet_yields_must_fit_the_bound() -> None:
    with pytest.raises(ValueError, match="quiet_yields"):
        SimClock(quiet_yields=0)
    with pytest.raises(ValueError, match="quiet_yields"):
        SimClock(quiet_yields=20, max_settle_yields=10)
