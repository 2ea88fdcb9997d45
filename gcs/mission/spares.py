"""Spares and graceful degradation: vehicles that wait on the ground and replace one that leaves the search.

Vehicles with ``role: spare`` connect and are preflighted with the others
(nothing arms before the preflight passes, spares included) but stay
disarmed on the ground through the arm and takeoff phases. During the
search, when a vehicle leaves it (:class:`~gcs.events.LeaveReason`: a driver
fault, a lost link, the battery rule, the operator's land, any other
landing), the next spare in the mission file's order arms and takes off in
the background while the loop ticks on. The climb is supervised: the
supervisor's per-vehicle rules and latches apply to the spare and it is an
obstacle to the others (``own_control`` of :meth:`Supervisor.filter`), but
it is kept out of the algorithm until it is at height. Then it joins the
search: the swarm's global best carries over and the newcomer's personal
best starts from its first pose in the search. A spare is launched only when
no airborne vehicle is within the downdraft radius above it (the column it
climbs through), and not while the search is paused or the mission lands.
With no spare left the search goes on with the vehicles it has.

The algorithm's arrays stay fixed-size (every vehicle, spares included); the
:attr:`SpareRoster.in_search` mask says which vehicles are its agents.
Vehicles out of the search (spares on the ground or climbing, vehicles that
left) have no fitness update, do not count for a goal, exert and feel no
force field and get no velocity from the algorithm (:func:`search_velocity`);
the supervisor still sees every vehicle that is airborne.

A vehicle that left for a lost link and is heard again, still flying and
not landing, rejoins the search (as one more agent if a spare already took
its place). The pure decisions (:func:`leave_reasons`, :func:`back_in_reach`,
:func:`next_spares`, :func:`clear_to_launch`) are apart from the orchestration
(:class:`SpareRoster`), which the mission loop calls once per search tick.
Each step is a typed event (flight log, operator UI) and an info log line
(``flysafe run ... -v``).
"""

from __future__ import annotations

import asyncio
import enum
import logging
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from drivers.base import Driver
from drivers.events import Event
from gcs.config.models import VehicleRole
from gcs.events import HandOver, LeaveReason, LeftSearch, RejoinedSearch, SpareFailed, SpareLaunched
from gcs.safety.battery import BatteryAlarm
from gcs.safety.commands import Command
from gcs.safety.events import as_vector3
from gcs.swarm.fields import close_pairs
from gcs.swarm.search import SwarmSearch
from sim.kernel.clock import Clock, wait_for

log = logging.getLogger(__name__)


class Slot(enum.IntEnum):
    """Where a vehicle stands with respect to the search."""

    WAITING = 0  # a spare on the ground
    LAUNCHING = 1  # a spare arming and climbing: supervised, not an agent yet
    SEARCHING = 2  # an agent of the algorithm
    LEFT = 3  # left the search (or a spare that did not reach it)


_REASONS = tuple(LeaveReason)


# -- pure decisions ------------------------------------------------------------


def initial_slots(roles: Sequence[VehicleRole]) -> np.ndarray:
    """``(N,)`` :class:`Slot` values at the start of the search: active vehicles search, spares wait."""
    return np.array([Slot.SEARCHING if role is VehicleRole.ACTIVE else Slot.WAITING for role in roles], dtype=np.int8)


def leave_reasons(
    searching: np.ndarray,
    *,
    airborne: np.ndarray,
    silent: np.ndarray,
    faulted: np.ndarray,
    latched_commands: np.ndarray,
    battery_alarm: np.ndarray,
    operator_landed: np.ndarray,
) -> list[tuple[int, LeaveReason]]:
    """The vehicles of ``searching`` that have left the search, each with why; arrays ``(N,)``.

    A vehicle leaves when its driver failed (``faulted``), nothing is heard
    from it (``silent``), its landing is latched (the battery rule, the
    operator, another rule) or it is no longer airborne (its own failsafe
    landed it). When several hold, the first in :class:`LeaveReason`'s order
    names it.
    """
    landing = np.asarray(latched_commands) >= Command.LAND
    causes = (
        faulted,
        silent,
        landing & (np.asarray(battery_alarm) > BatteryAlarm.NONE),
        landing & operator_landed,
        landing | ~np.asarray(airborne, dtype=bool),
    )
    codes = np.select([np.asarray(searching, dtype=bool) & cause for cause in causes], np.arange(len(causes)), default=-1)
    return [(int(index), _REASONS[int(codes[index])]) for index in np.flatnonzero(codes >= 0)]


def back_in_reach(
    left_for_link: np.ndarray, *, airborne: np.ndarray, silent: np.ndarray, faulted: np.ndarray, latched_commands: np.ndarray
) -> np.ndarray:
    """``(N,)`` the vehicles that left the search for a lost link (``left_for_link``) and are back:
    heard again, still airborne, not failed and not landing. They rejoin the search."""
    flying_on = np.asarray(airborne, dtype=bool) & ~np.asarray(silent, dtype=bool) & ~np.asarray(faulted, dtype=bool)
    return np.asarray(left_for_link, dtype=bool) & flying_on & (np.asarray(latched_commands) < Command.LAND)


def next_spares(slots: np.ndarray, launchable: np.ndarray, count: int) -> np.ndarray:
    """The first ``count`` waiting spares that can launch now, in the mission file's order."""
    return np.flatnonzero((np.asarray(slots) == Slot.WAITING) & launchable)[: max(int(count), 0)]


def clear_to_launch(positions_m: np.ndarray, airborne: np.ndarray, candidates: np.ndarray, radius_m: float) -> np.ndarray:
    """``(N,)`` True for each of ``candidates`` (a mask) that no airborne vehicle is within ``radius_m`` of horizontally.

    A spare climbs straight up: an airborne vehicle that near would have the
    climbing one in its downdraft column (or fly into its path). A vehicle
    whose position is unknown counts as near.
    """
    positions = np.asarray(positions_m, dtype=float)
    clear = np.zeros(len(positions), dtype=bool)
    spare_rows, flying_rows = np.flatnonzero(candidates), np.flatnonzero(airborne)
    if spare_rows.size == 0:
        return clear
    offsets = positions[spare_rows, None, :2] - positions[None, flying_rows, :2]
    with np.errstate(invalid="ignore"):
        near = ~(np.einsum("sai,sai->sa", offsets, offsets) > radius_m**2)  # NaN (unknown) counts as near
    near &= spare_rows[:, None] != flying_rows[None, :]
    clear[spare_rows] = ~near.any(axis=1) & np.all(np.isfinite(positions[spare_rows]), axis=1)
    return clear


def search_velocity(search: SwarmSearch, position_m: np.ndarray, velocity_mps: np.ndarray, in_search: np.ndarray) -> np.ndarray:
    """The algorithm's velocities with only the vehicles ``in_search`` as its agents.

    The others feel and exert no force field (the close pairs are those of
    two agents) and get zero. With every vehicle in the search it is exactly
    :meth:`SwarmSearch.desired_velocity` (the random draws are the same
    either way: one per vehicle).
    """
    if np.all(in_search):
        return search.desired_velocity(position_m, velocity_mps)
    pairs = close_pairs(np.asarray(position_m, dtype=float), search.params.safety_distance_m)
    pairs = pairs.select(in_search[pairs.first] & in_search[pairs.second])
    desired = search.desired_velocity(position_m, velocity_mps, pairs)
    return np.where(np.asarray(in_search)[:, None], desired, 0.0)


# -- orchestration -------------------------------------------------------------


@dataclass(frozen=True)
class Vacancy:
    """A place in the search a spare is to fill: the vehicle that left it, and why."""

    vehicle_index: int
    cause: LeaveReason


@dataclass(frozen=True)
class HandOverRecord:
    """One completed hand-over, for the run summary."""

    from_vehicle: str
    to_vehicle: str
    cause: LeaveReason
    time_s: float

    def to_record(self) -> dict[str, object]:
        return {"from_vehicle": self.from_vehicle, "to_vehicle": self.to_vehicle, "cause": self.cause.value, "time_s": self.time_s}


@dataclass(frozen=True)
class FleetSignals:
    """What the roster reads of the fleet each search tick; arrays ``(N,)``."""

    airborne: np.ndarray
    silent: np.ndarray  # link lost, or no pose for pose_loss_land_s
    faulted: np.ndarray
    latched_commands: np.ndarray
    battery_alarm: np.ndarray
    positions_m: np.ndarray  # (N, 3), the last known positions


LaunchStarter = Callable[[int], "asyncio.Future[object]"]
"""Starts vehicle ``index``'s launch (arm, then take off) in the background and returns its task."""
FaultHandler = Callable[[int, str, BaseException], None]
"""Reports a failed call of vehicle ``index`` and starts its failsafe."""


class SpareRoster:
    """Which vehicles are in the search, which wait, which climb, and the hand-overs between them.

    Args:
        vehicle_ids: the mission's vehicles, in the mission file's order.
        roles: each vehicle's role.
        publish: puts an event on the telemetry bus.
        start_launch: starts a spare's launch (:data:`LaunchStarter`).
        on_fault: reports a spare whose launch failed (:data:`FaultHandler`).
        launch_radius_m: no spare launches with an airborne vehicle this near horizontally.
    """

    def __init__(
        self,
        vehicle_ids: Sequence[str],
        roles: Sequence[VehicleRole],
        publish: Callable[[Event], None],
        start_launch: LaunchStarter,
        on_fault: FaultHandler,
        launch_radius_m: float,
    ) -> None:
        self.vehicle_ids = tuple(vehicle_ids)
        self.roles = tuple(roles)
        self.slots = initial_slots(self.roles)
        self._publish = publish
        self._start_launch = start_launch
        self._on_fault = on_fault
        self._launch_radius_m = float(launch_radius_m)
        self._operator_landed = np.zeros(len(self.vehicle_ids), dtype=bool)
        self._left_for_link = np.zeros(len(self.vehicle_ids), dtype=bool)
        self._vacancies: deque[Vacancy] = deque()
        self._launches: dict[int, tuple[asyncio.Future[object], Vacancy]] = {}
        self._replacement_coming = False
        self.hand_overs: list[HandOverRecord] = []

    @property
    def active_at_start(self) -> np.ndarray:
        """``(N,)`` the vehicles that arm and take off before the search (not the spares)."""
        return np.array([role is VehicleRole.ACTIVE for role in self.roles], dtype=bool)

    @property
    def in_search(self) -> np.ndarray:
        """``(N,)`` the algorithm's agents."""
        return self.slots == Slot.SEARCHING

    @property
    def launching(self) -> np.ndarray:
        """``(N,)`` spares arming or climbing: their own controllers fly them."""
        return self.slots == Slot.LAUNCHING

    @property
    def replacement_coming(self) -> bool:
        """A spare is climbing, or one can still launch for a vacancy: the search is not over for want of vehicles."""
        return self._replacement_coming

    def operator_landed(self, index: int) -> None:
        """The operator landed vehicle ``index`` (its leaving is named for it)."""
        self._operator_landed[index] = True

    def update(self, now_s: float, signals: FleetSignals, *, launch_allowed: bool) -> np.ndarray:
        """One search tick: let in the spares at height, note who left, launch spares for the vacancies.

        Returns ``(N,)`` the vehicles that joined the search this tick (their
        personal bests are to start from their pose now).
        """
        joined = self._finished_launches(now_s, signals)
        joined |= self._rejoin(now_s, signals)
        for index, cause in leave_reasons(
            self.in_search,
            airborne=signals.airborne,
            silent=signals.silent,
            faulted=signals.faulted,
            latched_commands=signals.latched_commands,
            battery_alarm=signals.battery_alarm,
            operator_landed=self._operator_landed,
        ):
            self._leave(now_s, index, cause)
        launchable = ~signals.silent & ~signals.faulted & (np.asarray(signals.latched_commands) < Command.LAND)
        launchable &= np.all(np.isfinite(signals.positions_m), axis=1)
        launchable &= np.asarray(signals.battery_alarm) == BatteryAlarm.NONE  # a spare whose battery ran low waiting does not go up
        if launch_allowed and self._vacancies:
            waiting = (self.slots == Slot.WAITING) & launchable
            clear = clear_to_launch(signals.positions_m, signals.airborne, waiting, self._launch_radius_m)
            for spare in next_spares(self.slots, launchable & clear, len(self._vacancies)).tolist():
                self._launch(now_s, spare, self._vacancies.popleft())
        if not ((self.slots == Slot.WAITING) & launchable).any():
            self._vacancies.clear()  # no spare can come: the search goes on with the vehicles it has
        self._replacement_coming = bool(self.launching.any() or self._vacancies)
        return joined

    def _rejoin(self, now_s: float, signals: FleetSignals) -> np.ndarray:
        """Vehicles that left for a lost link and are heard again, flying: back into the search (a vacancy
        not yet filled for one is dropped; a spare already launched for it flies on as one more agent)."""
        back = back_in_reach(
            self._left_for_link & (self.slots == Slot.LEFT),
            airborne=signals.airborne,
            silent=signals.silent,
            faulted=signals.faulted,
            latched_commands=signals.latched_commands,
        )
        for index in np.flatnonzero(back).tolist():
            self.slots[index] = Slot.SEARCHING
            self._left_for_link[index] = False
            self._vacancies = deque(vacancy for vacancy in self._vacancies if vacancy.vehicle_index != index)
            vehicle_id = self.vehicle_ids[index]
            text = f"{vehicle_id} is heard again and flying: it rejoins the search"
            log.info("%.1f s: %s", now_s, text)
            self._publish(RejoinedSearch(now_s, vehicle_id, text))
        return back

    def _leave(self, now_s: float, index: int, cause: LeaveReason) -> None:
        self.slots[index] = Slot.LEFT
        self._left_for_link[index] = cause is LeaveReason.LINK_LOST
        waiting = int(np.sum(self.slots == Slot.WAITING))
        vehicle_id = self.vehicle_ids[index]
        if waiting:
            self._vacancies.append(Vacancy(index, cause))
            text = f"{vehicle_id} left the search ({cause.value}): a spare replaces it"
        else:
            text = (
                f"{vehicle_id} left the search ({cause.value}): no spare left, the search goes on with {int(self.in_search.sum())} vehicles"
            )
        log.info("%.1f s: %s", now_s, text)
        self._publish(LeftSearch(now_s, vehicle_id, text, cause, waiting))

    def _launch(self, now_s: float, spare: int, vacancy: Vacancy) -> None:
        self.slots[spare] = Slot.LAUNCHING
        replaced = self.vehicle_ids[vacancy.vehicle_index]
        text = f"spare {self.vehicle_ids[spare]} arms and takes off to replace {replaced} ({vacancy.cause.value})"
        log.info("%.1f s: %s", now_s, text)
        self._publish(SpareLaunched(now_s, self.vehicle_ids[spare], text, replaced, vacancy.cause))
        self._launches[spare] = (self._start_launch(spare), vacancy)

    def _finished_launches(self, now_s: float, signals: FleetSignals) -> np.ndarray:
        """Spares whose launch ended: in the search if they fly (at height, or held on the way), else failed."""
        joined = np.zeros(len(self.vehicle_ids), dtype=bool)
        for spare, (task, vacancy) in list(self._launches.items()):
            if not task.done():
                continue
            del self._launches[spare]
            error = None if task.cancelled() else task.exception()
            if error is not None:
                self._on_fault(spare, "takeoff", error)
            flying = (
                bool(signals.airborne[spare])
                and not bool(signals.silent[spare] or signals.faulted[spare])
                and int(signals.latched_commands[spare]) < Command.LAND
            )
            if error is None and flying:
                joined[spare] = True
                self._join(now_s, spare, vacancy, signals.positions_m[spare])
            else:
                self._fail(now_s, spare, vacancy, "cancelled" if error is None else f"{type(error).__name__}: {error}")
        return joined

    def _join(self, now_s: float, spare: int, vacancy: Vacancy, position_m: np.ndarray) -> None:
        self.slots[spare] = Slot.SEARCHING
        from_vehicle, to_vehicle = self.vehicle_ids[vacancy.vehicle_index], self.vehicle_ids[spare]
        text = f"hand-over: {to_vehicle} joined the search in place of {from_vehicle} ({vacancy.cause.value})"
        log.info("%.1f s: %s", now_s, text)
        position = as_vector3(position_m) if np.all(np.isfinite(position_m)) else None
        self._publish(HandOver(now_s, to_vehicle, text, from_vehicle, to_vehicle, vacancy.cause, position))
        self.hand_overs.append(HandOverRecord(from_vehicle, to_vehicle, vacancy.cause, float(now_s)))

    def _fail(self, now_s: float, spare: int, vacancy: Vacancy, error: str) -> None:
        self.slots[spare] = Slot.LEFT
        replaced = self.vehicle_ids[vacancy.vehicle_index]
        text = f"spare {self.vehicle_ids[spare]} did not reach the search ({error}): the next spare, if any, replaces {replaced}"
        log.info("%.1f s: %s", now_s, text)
        self._publish(SpareFailed(now_s, self.vehicle_ids[spare], text, replaced, error))
        self._vacancies.appendleft(vacancy)


async def launch_spare(driver: Driver, clock: Clock, height_m: float, duration_s: float, timeout_s: float) -> None:
    """Arm a spare, then take it off to ``height_m`` (its own controller climbs); each step bounded by ``timeout_s``."""
    await wait_for(clock, driver.arm(), timeout_s)
    await wait_for(clock, driver.takeoff(height_m, duration_s), timeout_s)
