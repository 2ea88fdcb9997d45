"""A mocap hub fed over Zenoh: what a mission opens to get live poses.

Without settings the link connects to the mocap endpoint (``tcp/127.0.0.1:7447``,
where a bridge listens) and keeps retrying until the bridge is up::

    async with MocapLink(hub) as link:
        await hub.wait_for_update()
        positions_m, ages_s = hub.snapshot(vehicle_ids)
"""

from __future__ import annotations

import asyncio
from typing import Any, Self

from mocap.hub import MocapHub
from mocap.transport import (
    PoseSubscriber,
    Role,
    ZenohSettings,
    listening_endpoints,
    open_session,
    role_endpoints,
)


class MocapLink:
    """Owns a Zenoh session and a subscriber that hands samples to ``hub``.

    Open inside the running asyncio loop (``async with`` or :meth:`open`);
    the hub is attached to that loop. ``settings`` default: a peer that
    connects to the mocap endpoint (:func:`mocap.transport.role_endpoints`).
    """

    def __init__(self, hub: MocapHub, settings: ZenohSettings | None = None) -> None:
        self.hub = hub
        if settings is None:
            listen, connect = role_endpoints(Role.SUBSCRIBER)
            settings = ZenohSettings(listen=listen, connect=connect)
        self.settings = settings
        self._session: Any = None
        self._subscriber: PoseSubscriber | None = None

    @property
    def is_open(self) -> bool:
        return self._session is not None

    @property
    def session(self) -> Any:
        """The open Zenoh session, for publishing on the same link."""
        if self._session is None:
            raise RuntimeError("MocapLink is not open")
        return self._session

    def open(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        """Attach the hub to ``loop`` and open the session (blocks: Zenoh's open takes about 0.5 s)."""
        if self._session is not None:
            return
        self.hub.attach_loop(loop)
        self._take(open_session(self.settings))

    async def open_async(self) -> None:
        """:meth:`open` on the running loop, the session opened on a worker thread so the loop keeps running."""
        if self._session is not None:
            return
        self.hub.attach_loop(asyncio.get_running_loop())
        session = await asyncio.to_thread(open_session, self.settings)
        if self.is_open:  # opened meanwhile
            session.close()
            return
        self._take(session)

    def _take(self, session: Any) -> None:
        self._session = session
        try:
            self._subscriber = PoseSubscriber(session, self.hub.on_payload, self.hub.prefix)
        except BaseException:
            session.close()
            self._session = None
            raise

    def endpoints(self, timeout_s: float = 2.0) -> list[str]:
        """Endpoints the session listens on (needs ``settings.adminspace``)."""
        if self._session is None:
            raise RuntimeError("MocapLink is not open")
        return listening_endpoints(self._session, timeout_s)

    def close(self) -> None:
        if self._subscriber is not None:
            self._subscriber.close()
            self._subscriber = None
        if self._session is not None:
            self._session.close()
            self._session = None
        self.hub.detach_loop()
        self.hub.drain()

    async def __aenter__(self) -> Self:
        await self.open_async()
        return self

    async def __aexit__(self, *_exc: object) -> None:
        self.close()
