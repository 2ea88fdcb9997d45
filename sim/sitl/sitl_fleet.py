"""The life of a fleet of SITL vehicles on a simulated world, whatever protocol they speak.

A fleet owns one endpoint per vehicle (or per shared port) and ticks with
the world's telemetry frames. :meth:`SitlFleetLifecycle.start` opens every
endpoint or none (a port that cannot be bound closes the ones already open
and raises :class:`~sim.errors.SimConfigError`), then subscribes to the
world's frames and failsafes; :meth:`SitlFleetLifecycle.close` undoes that
and leaves the world running.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Generic, Protocol, TypeVar

from sim.errors import SimConfigError
from sim.telemetry import TelemetryFrame, TelemetrySubscription
from sim.world import FailsafeRecord, SimWorld


class Endpoint(Protocol):
    def open(self) -> None: ...

    def close(self) -> None: ...


EndpointT = TypeVar("EndpointT", bound=Endpoint)


class SitlFleetLifecycle(Generic[EndpointT]):
    """Start and close for a fleet; subclasses set ``world``, ``_endpoints`` and ``_tick_rate_hz``
    and implement ``_tick`` and ``_on_world_failsafe``."""

    world: SimWorld
    _endpoints: Sequence[EndpointT]
    _tick_rate_hz: float
    _subscription: TelemetrySubscription | None = None
    _started: bool = False

    def start(self) -> None:
        """Open the endpoints and start ticking (call from the running loop)."""
        if self._started:
            return
        opened: list[EndpointT] = []
        try:
            for endpoint in self._endpoints:
                endpoint.open()
                opened.append(endpoint)
        except OSError as error:
            for endpoint in opened:
                endpoint.close()
            raise SimConfigError(self._open_failed(error)) from error
        self._subscription = self.world.add_telemetry_listener(self._tick, self._tick_rate_hz)
        self.world.on_failsafe(self._on_world_failsafe)
        self.world.ensure_running()
        self._started = True

    def close(self) -> None:
        """Close the endpoints and stop ticking (idempotent). The world stays."""
        if self._subscription is not None:
            self._subscription.cancel()
            self._subscription = None
        self.world.remove_failsafe_listener(self._on_world_failsafe)
        for endpoint in self._endpoints:
            endpoint.close()
        self._started = False

    def _open_failed(self, error: OSError) -> str:
        return f"cannot bind the SITL ports on 127.0.0.1: {error}"

    def _tick(self, frame: TelemetryFrame) -> None:
        raise NotImplementedError

    def _on_world_failsafe(self, record: FailsafeRecord) -> None:
        raise NotImplementedError
