"""Link-degraded rule: a vehicle whose link quality stays poor is held or landed.

``link_quality`` (0..1, from the driver: sequence gaps, radio statistics; NaN
unknown) is checked for airborne vehicles whose link is up. Below
``safety.link.degraded_quality`` for ``degraded_for_s`` (the timer restarts
whenever the quality is back at or above the threshold, or unknown), the link
is *degraded* (event :class:`~gcs.safety.events.LinkDegraded`) and the vehicle
gets ``degraded_action``:

* ``none``: events only, it flies on;
* ``hold``: it is not steered (command HOLD, an obstacle for the others at its
  last position) while degraded;
* ``land``: LAND, latched.

A degraded link recovers (event :class:`~gcs.safety.events.LinkRecovered`,
the hold ends) when the quality is at least ``degraded_quality`` plus
:data:`LINK_RECOVERY_MARGIN`: the margin keeps a quality hovering around the
threshold from toggling HOLD and FLY every tick. An unknown quality neither
starts nor ends a degraded spell. A *lost* link (``link_ok`` false) is the
health rule's (:mod:`gcs.safety.health`): the vehicle is not steered and stays
an obstacle; the degraded state is kept through the loss, and a vehicle that
is no longer airborne is no longer degraded.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drivers.events import Event
from gcs.config.models import LinkAction, LinkHealthConfig
from gcs.safety.commands import Command
from gcs.safety.events import LinkDegraded, LinkRecovered

LINK_RECOVERY_MARGIN = 0.05
"""How far above ``degraded_quality`` a degraded link's quality must come back
before it counts as recovered (quality is a fraction, so 5 points)."""


@dataclass(frozen=True)
class LinkResult:
    latched_commands: np.ndarray  # (N,) int8, with link landings latched
    hold: np.ndarray  # (N,) bool: held for a degraded link this tick
    low_since_s: np.ndarray  # (N,) when the quality went below the threshold, NaN while it is not
    degraded: np.ndarray  # (N,) bool
    events: tuple[Event, ...]


@dataclass(frozen=True)
class LinkMonitor:
    """The link-degraded rule with the mission's :class:`LinkHealthConfig`."""

    settings: LinkHealthConfig
    recovery_margin: float = LINK_RECOVERY_MARGIN

    @property
    def recovery_quality(self) -> float:
        """The quality a degraded link must reach again to recover."""
        return min(self.settings.degraded_quality + self.recovery_margin, 1.0)

    def update(
        self,
        quality: np.ndarray,
        airborne: np.ndarray,
        link_ok: np.ndarray,
        low_since_s: np.ndarray,
        degraded: np.ndarray,
        latched_commands: np.ndarray,
        vehicle_ids: tuple[str, ...],
        time_s: float,
    ) -> LinkResult:
        """One tick of the rule; arrays ``(N,)``."""
        settings = self.settings
        threshold, recovery = settings.degraded_quality, self.recovery_quality
        watched = airborne & link_ok
        with np.errstate(invalid="ignore"):
            below = watched & (quality < threshold)
            back = watched & (quality >= recovery)
        since = np.where(below, np.where(np.isnan(low_since_s), time_s, low_since_s), np.nan)
        with np.errstate(invalid="ignore"):
            onset = below & (time_s - since >= settings.degraded_for_s) & ~degraded
        recovered = degraded & back
        now_degraded = (degraded | onset) & ~recovered & airborne
        latched = latched_commands
        if settings.degraded_action is LinkAction.LAND:
            latched = np.where(onset, np.maximum(latched_commands, Command.LAND), latched_commands).astype(np.int8)
        hold = now_degraded if settings.degraded_action is LinkAction.HOLD else np.zeros_like(now_degraded)

        action = settings.degraded_action
        events: list[Event] = [
            LinkDegraded(
                time_s,
                vehicle_ids[index],
                f"link quality {quality[index]:.2f} below {threshold:g} for {settings.degraded_for_s:g} s: {action.value}",
                quality=float(quality[index]),
                threshold=float(threshold),
                action=action,
            )
            for index in np.flatnonzero(onset).tolist()
        ]
        events.extend(
            LinkRecovered(
                time_s,
                vehicle_ids[index],
                f"link quality {quality[index]:.2f} back above {recovery:g}",
                quality=float(quality[index]),
                threshold=float(recovery),
            )
            for index in np.flatnonzero(recovered).tolist()
        )
        return LinkResult(latched, hold, since, now_degraded, tuple(events))
