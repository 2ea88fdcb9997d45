"""One vehicle's session on a (possibly shared) MAVLink link.

:class:`LinkShare` takes the link from the mission's :class:`LinkPool`,
subscribes to the vehicle's system (or claims the first unclaimed one that
sends a heartbeat), listens for a rival GCS, counts the link's malformed,
truncated, unknown and lost messages since connect, and gives it all back.
:class:`Session` is what the driver commands through once the vehicle's
heartbeat named its autopilot: the system id, the flavour, the command and
parameter clients.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.errors import LinkLost
from drivers.mavlink.commands import CommandClient
from drivers.mavlink.errors import AddressInUse, MavlinkConfigError
from drivers.mavlink.flavours import Flavour
from drivers.mavlink.health import LinkHealth
from drivers.mavlink.link import POOL_RESOURCE, LinkPool, LinkSettings, MavlinkLink, MessageHandler, RivalListener
from drivers.mavlink.options import MavlinkOptions
from drivers.mavlink.params import ParamClient
from drivers.mavlink.tlog import tlog_path_next_to
from drivers.resources import Resource
from drivers.state import LinkCounter
from sim.kernel.clock import Clock

FLIGHT_LOG_RESOURCE = Resource.FLIGHT_LOG_PATH
"""Key in ``DriverContext.resources`` of the mission's flight log path (the tlog goes beside it)."""


def tlog_path(options: MavlinkOptions, vehicle_id: str, address: str, resources: Mapping[str, Any]) -> Path | None:
    """Where the link's telemetry log goes: ``options.tlog`` (``{vehicle}``, ``{time}`` filled in),
    beside the mission's flight log by default, nowhere when off or without a flight log."""
    tlog = options.tlog
    if tlog is False:
        return None
    if isinstance(tlog, str):
        return Path(tlog.replace("{vehicle}", vehicle_id).replace("{time}", time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())))
    flight_log = resources.get(FLIGHT_LOG_RESOURCE)
    return tlog_path_next_to(flight_log, address) if flight_log else None


def link_pool(resources: dict[str, Any]) -> LinkPool:
    """The mission's pool of MAVLink links (created on first use)."""
    pool = resources.get(POOL_RESOURCE)
    if not isinstance(pool, LinkPool):
        pool = resources[POOL_RESOURCE] = LinkPool()
    return pool


class LinkShare:
    """One vehicle's share of a pooled link (see the module docstring)."""

    def __init__(self, vehicle_id: str, pool: LinkPool, system_id: int | None) -> None:
        self.vehicle_id = vehicle_id
        self._pool = pool
        self.system_id = system_id
        self._link: MavlinkLink | None = None
        self._subscribed = False
        self._withdraw: list[Callable[[], None]] = []
        self._counter_base: dict[LinkCounter, int] = {}

    @property
    def link(self) -> MavlinkLink | None:
        return self._link

    async def open(self, settings: LinkSettings, clock: Clock, on_message: MessageHandler, on_rival: RivalListener) -> MavlinkLink:
        """Acquire the link and listen to the vehicle's system; typed errors name the vehicle."""
        try:
            link = self._link = await self._pool.acquire(settings, clock)
        except AddressInUse as error:
            raise AddressInUse(self.vehicle_id, error.host, error.port) from None
        except MavlinkConfigError as error:
            raise MavlinkConfigError(self.vehicle_id, error.reason) from error
        except LinkLost as error:
            raise LinkLost(self.vehicle_id, error.reason) from None
        self._counter_base = self.totals()
        self._withdraw.append(link.on_rival(on_rival))
        if self.system_id is not None:
            try:
                link.subscribe(self.system_id, on_message)
            except MavlinkConfigError as error:
                raise MavlinkConfigError(self.vehicle_id, error.reason) from error
            self._subscribed = True
        else:
            self._withdraw.append(link.claim_first(lambda heartbeat: self._claim(heartbeat, on_message)))
        return link

    def _claim(self, heartbeat: Any, on_message: MessageHandler) -> bool:
        link = self._link
        system_id = heartbeat.get_srcSystem()
        if link is None or system_id in link.claimed_systems:
            return False
        self.system_id = system_id
        link.subscribe(system_id, on_message)
        self._subscribed = True
        return True

    async def release(self) -> None:
        """Stop listening and give the link back to the pool (idempotent)."""
        for withdraw in self._withdraw:
            withdraw()
        self._withdraw = []
        link, self._link = self._link, None
        if link is None:
            return
        if self._subscribed and self.system_id is not None:
            link.unsubscribe(self.system_id)
            self._subscribed = False
        await self._pool.release(link)

    def send(self, message: object) -> None:
        link = self._link
        if link is None:
            raise LinkLost(self.vehicle_id, "not connected")
        link.send(message)

    def health(self) -> LinkHealth | None:
        """The vehicle's link health (``None`` without a link or a system id)."""
        if self._link is None or self.system_id is None:
            return None
        return self._link.health(self.system_id)

    def totals(self) -> dict[LinkCounter, int]:
        """The link's running totals (the lost ones of this vehicle's system)."""
        link = self._link
        if link is None:
            return {}
        stats = link.stats
        health = self.health()
        return {
            LinkCounter.MALFORMED: stats.malformed + stats.bad_signature,
            LinkCounter.TRUNCATED: stats.truncated,
            LinkCounter.UNKNOWN: stats.unknown_message + stats.unclaimed,
            LinkCounter.LOST: health.lost_total if health is not None else 0,
        }

    def counters(self) -> dict[LinkCounter, int]:
        """The totals since this share opened."""
        base = self._counter_base
        return {counter: total - base.get(counter, 0) for counter, total in self.totals().items()}


@dataclass(frozen=True)
class Session:
    """A connected vehicle: its system id, its autopilot's flavour, the command and parameter clients."""

    share: LinkShare
    system_id: int
    flavour: Flavour
    commands: CommandClient
    params: ParamClient

    @property
    def link(self) -> MavlinkLink | None:
        return self.share.link
