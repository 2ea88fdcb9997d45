"""A plain cflib client for the SITL tests (cflib's own API, not our driver)."""

from __future__ import annotations

import asyncio
import threading
import time
from collections.abc import Callable
from pathlib import Path

import cflib.crtp
from cflib.crazyflie import Crazyflie
from cflib.crazyflie.log import LogConfig

from drivers.crazyflie.link import close_crazyflie
from sim.kernel.clock import Clock
from tests.drivers.conformance import wait_until

cflib.crtp.init_drivers()


class CflibClient:
    """cflib's ``Crazyflie`` connected to one URI; waits run on the simulated clock."""

    def __init__(self, clock: Clock, uri: str, cache_dir: Path | None) -> None:
        self.clock = clock
        self.uri = uri
        cache = str(cache_dir) if cache_dir else None
        self.cf = Crazyflie(ro_cache=cache, rw_cache=cache)
        self.fully_connected = threading.Event()
        self.failures: list[str] = []
        self.console: list[str] = []
        self.cf.fully_connected.add_callback(lambda uri: self.fully_connected.set())
        self.cf.connection_failed.add_callback(lambda uri, message: self.failures.append(message))
        self.cf.console.receivedChar.add_callback(self.console.append)

    async def connect(self, timeout_s: float = 5.0) -> float:
        """Open the link; returns the wall time cflib took to be fully connected."""
        start = time.monotonic()
        await asyncio.to_thread(self.cf.open_link, self.uri)
        await wait_until(self.clock, lambda: self.fully_connected.is_set() or bool(self.failures), timeout_s, "cflib fully connected", 0.01)
        assert not self.failures, self.failures
        return time.monotonic() - start

    def log_block(self, name: str, variables: list[str], period_ms: int) -> list[tuple[int, dict]]:
        """Start a log block; returns the list its samples (firmware timestamp, values) go to."""
        samples: list[tuple[int, dict]] = []
        config = LogConfig(name, period_ms)
        for variable in variables:
            config.add_variable(variable)
        config.data_received_cb.add_callback(lambda timestamp, data, conf: samples.append((timestamp, data)))
        self.cf.log.add_config(config)
        config.start()
        return samples

    async def wait(self, condition: Callable[[], bool], timeout_s: float, what: str) -> None:
        await wait_until(self.clock, condition, timeout_s, what, 0.01)

    def console_text(self) -> str:
        return "".join(self.console)

    async def close(self) -> None:
        done = asyncio.Event()

        async def tick() -> None:
            while not done.is_set():
                await self.clock.sleep(0.01)

        ticker = asyncio.ensure_future(tick())
        try:
            await asyncio.to_thread(close_crazyflie, self.cf)  # cflib's close_link, without its 1 s dispatcher wait
        finally:
            done.set()
            await ticker
