"""The mocap hub: the latest accepted pose of every tracked body, for the mission loop.

Threads: :meth:`MocapHub.on_payload` may be called from any thread (Zenoh's
callback threads). It only appends ``(key, payload, receive time)`` to a
deque and, once per burst, schedules :meth:`MocapHub.drain` on the asyncio
loop with ``call_soon_threadsafe``; it takes no lock and never waits. All
decoding, checking and state changes happen in :meth:`drain`, on the loop's
thread, so readers on the loop (``latest``, ``snapshot``, ``stats``) see a
consistent state without locks. Per-body state lives in arrays
(:class:`mocap.tracks.BodyTable`) and a drained batch is checked and taken
with numpy; only the body-name lookup is done pose by pose.

Frame samples (``<prefix>/_frame/<source>``) are split into their records,
each handled like a sample on its body's key; ``received`` counts records.

Checks on top of the wire format's (see :mod:`mocap.schema`): the body in
the payload must match the key, the body must be mapped to a vehicle (when a
mapping is given), its source timestamp must be newer than its last accepted
pose, and it must not have moved further than
``max_speed_mps * dt + jump_tolerance_m`` since that pose (``dt`` from the
source timestamps). Refused poses are counted by reason, never raised.

Times: ``receive_time_s`` is the hub clock (any object with ``now_s()``,
e.g. the project's clocks) read when the payload arrived; ages are measured
on that clock. Source timestamps are Unix-epoch ns from the source; the
future-timestamp check and the latency statistics compare them with
``wall_time_ns()`` (default ``time.time_ns``): the check reads it when a drained
batch is processed, the latency when its poses become visible to readers.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from mocap.errors import PoseDecodeError, RejectReason, SettingsError
from mocap.schema import (
    DECODE_REASONS,
    DEFAULT_PREFIX,
    FRAME_CHUNK,
    MocapPose,
    ValidPoses,
    decode_pose,
    decode_valid,
    split_frame,
    validate_body_name,
    validate_prefix,
)
from mocap.stats import LogHistogram
from mocap.tracks import ACCEPTED, JUMP, OUT_OF_ORDER, BodyTable
from sim.kernel.fanout import Fanout

log = logging.getLogger(__name__)

#: Batches at least this long are decoded with numpy (decode_valid); shorter
#: ones pose by pose (decode_pose), which is cheaper below this size.
BATCH_DECODE_MIN = 32
#: Latencies are added to the histogram in chunks of about this many (bounded memory).
LATENCY_FLUSH_COUNT = 4096


class HubClock(Protocol):
    def now_s(self) -> float: ...


class UnknownVehicleError(KeyError):
    """A vehicle id that no rigid body is mapped to."""


@dataclass(frozen=True, slots=True)
class TrackedPose:
    """A pose the hub accepted, with the vehicle it belongs to."""

    vehicle_id: str
    pose: MocapPose
    receive_time_s: float


class PoseSnapshot(NamedTuple):
    """Latest positions and their ages for a list of vehicles.

    ``positions_m`` (N, 3) is NaN and ``ages_s`` (N,) is inf for a vehicle
    without any accepted pose yet.
    """

    positions_m: np.ndarray
    ages_s: np.ndarray


@dataclass(frozen=True)
class BodyStats:
    """Statistics of one body.

    ``rate_hz`` and ``interval_jitter_s`` come from arrival intervals on the
    hub clock (exponentially weighted); ``lost`` counts sequence numbers
    skipped between accepted poses (lost on the way or refused);
    ``latency_*`` is source timestamp to acceptance by the hub.
    """

    body: str
    vehicle_id: str
    accepted: int
    rejected: int
    lost: int
    rate_hz: float
    interval_jitter_s: float
    age_s: float
    latency_mean_s: float
    latency_max_s: float
    last_stamp_ns: int | None
    last_receive_time_s: float | None


@dataclass(frozen=True)
class HubStats:
    received: int
    accepted: int
    rejected: dict[str, int]
    inbox_overflow: int
    latency_p50_s: float
    latency_p99_s: float
    latency_max_s: float
    bodies: tuple[BodyStats, ...]

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())


@dataclass(frozen=True)
class AcceptedPoses:
    """The poses one drain accepted, as arrays (K poses), for listeners."""

    vehicle_ids: tuple[str, ...]
    bodies: tuple[str, ...]
    stamp_ns: np.ndarray
    positions_m: np.ndarray
    orientations_wxyz: np.ndarray
    receive_time_s: np.ndarray

    def __len__(self) -> int:
        return len(self.bodies)


Listener = Callable[[AcceptedPoses], None]


def _vector3(row: np.ndarray) -> tuple[float, float, float]:
    x, y, z = row.tolist()
    return (x, y, z)


def _quaternion(row: np.ndarray) -> tuple[float, float, float, float]:
    w, x, y, z = row.tolist()
    return (w, x, y, z)


class MocapHub:
    """Latest pose per rigid body, mapped to vehicles, with statistics.

    Args:
        clock: hub clock, anything with ``now_s()``.
        bodies: rigid-body name -> vehicle id. Poses of other bodies are
            refused as ``unknown_body``. None accepts every body, with the
            body name as vehicle id.
        prefix: key-expression prefix the payloads arrive under.
        max_speed_mps, jump_tolerance_m: the pose-jump check.
        future_tolerance_s: how far ahead of ``wall_time_ns()`` a source
            timestamp may be (clock offset between source and hub).
        rate_alpha: weight of the newest arrival interval in the rate and
            jitter averages.
        inbox_limit: payloads waiting for the loop beyond this are dropped
            and counted (``inbox_overflow``), bounding memory if the loop stalls.
        wall_time_ns: Unix-epoch time source for timestamp checks and latency.
    """

    def __init__(
        self,
        clock: HubClock,
        *,
        bodies: Mapping[str, str] | None = None,
        prefix: str = DEFAULT_PREFIX,
        max_speed_mps: float = 5.0,
        jump_tolerance_m: float = 0.1,
        future_tolerance_s: float = 0.1,
        rate_alpha: float = 0.05,
        inbox_limit: int = 100_000,
        wall_time_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        if not (max_speed_mps > 0 and math.isfinite(max_speed_mps)):
            raise SettingsError(f"max_speed_mps: must be positive, got {max_speed_mps}")
        if not (jump_tolerance_m >= 0 and math.isfinite(jump_tolerance_m)):
            raise SettingsError(f"jump_tolerance_m: must be >= 0, got {jump_tolerance_m}")
        if not (future_tolerance_s >= 0 and math.isfinite(future_tolerance_s)):
            raise SettingsError(f"future_tolerance_s: must be >= 0, got {future_tolerance_s}")
        if inbox_limit < 1:
            raise SettingsError(f"inbox_limit: must be >= 1, got {inbox_limit}")
        self._clock = clock
        self._prefix = validate_prefix(prefix)
        self._key_head = self._prefix + "/"
        self._frame_head = f"{self._prefix}/{FRAME_CHUNK}/"
        self._max_speed_mps = float(max_speed_mps)
        self._jump_tolerance_m = float(jump_tolerance_m)
        self._future_tolerance_ns = round(future_tolerance_s * 1e9)
        self._rate_alpha = rate_alpha
        self._inbox_limit = inbox_limit
        self._wall_time_ns = wall_time_ns

        self._inbox: collections.deque[tuple[str, bytes, float]] = collections.deque()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._drain_pending = False
        self._update_event: asyncio.Event | None = None
        self._listeners: Fanout[AcceptedPoses] = Fanout("mocap hub")

        self._table = BodyTable(max_speed_mps=self._max_speed_mps, jump_tolerance_m=self._jump_tolerance_m, rate_alpha=rate_alpha)
        self._slot_of_body: dict[str, int] = {}
        self._slot_of_vehicle: dict[str, int] = {}
        self._body_of_slot: list[str] = [""]  # slot 0: the sentinel
        self._vehicle_of_slot: list[str] = [""]
        self._mapping_fixed = bodies is not None
        self._index_cache: dict[tuple[str, ...], np.ndarray] = {}

        self._received = 0
        self._accepted = 0
        self._inbox_overflow = 0
        self._rejected = dict.fromkeys(RejectReason, 0)
        self._latency_histogram = LogHistogram()
        self._latency_max_s = -math.inf
        self._pending_latency_s: list[np.ndarray] = []
        self._pending_latency_count = 0

        if bodies is not None:
            vehicles_seen: dict[str, str] = {}
            for body, vehicle_id in bodies.items():
                validate_body_name(body)
                if not isinstance(vehicle_id, str) or not vehicle_id:
                    raise SettingsError(f"bodies[{body!r}]: vehicle id must be a non-empty string")
                if vehicle_id in vehicles_seen:
                    raise SettingsError(f"bodies: vehicle {vehicle_id!r} is mapped from both {vehicles_seen[vehicle_id]!r} and {body!r}")
                vehicles_seen[vehicle_id] = body
                self._new_slot(body, vehicle_id)

    # ------------------------------------------------------------ hand-off

    @property
    def prefix(self) -> str:
        return self._prefix

    def attach_loop(self, loop: asyncio.AbstractEventLoop | None = None) -> None:
        """Drain automatically on ``loop`` (default: the running loop) from now on."""
        self._loop = loop if loop is not None else asyncio.get_running_loop()
        self._update_event = asyncio.Event()
        if self._inbox:
            self._schedule_drain()

    def detach_loop(self) -> None:
        """Stop scheduling drains (payloads wait in the inbox until :meth:`drain`)."""
        self._loop = None

    def on_payload(self, key: str, payload: bytes) -> None:
        """Take one raw sample; safe from any thread, never blocks."""
        if len(self._inbox) >= self._inbox_limit:
            self._inbox_overflow += 1
            return
        self._inbox.append((key, payload, self._clock.now_s()))
        if self._loop is not None and not self._drain_pending:
            self._schedule_drain()

    def _schedule_drain(self) -> None:
        loop = self._loop
        if loop is None:
            return
        self._drain_pending = True
        try:
            loop.call_soon_threadsafe(self.drain)
        except RuntimeError:  # loop closed
            self._drain_pending = False
            self._loop = None

    def drain(self) -> int:
        """Process every waiting payload now, on the calling (loop) thread.

        Returns how many payloads were processed.
        """
        self._drain_pending = False
        items: list[tuple[str, bytes, float]] = []
        pop = self._inbox.popleft
        try:
            while True:
                items.append(pop())
        except IndexError:
            pass
        if not items:
            return 0
        accepted = self._process(items)
        if accepted is not None:
            self._listeners.emit(accepted)
            if self._update_event is not None:
                self._update_event.set()
                self._update_event = asyncio.Event()
        return len(items)

    async def wait_for_update(self) -> None:
        """Wait until the next drain that accepts at least one pose."""
        if self._update_event is None:
            self.attach_loop()
        assert self._update_event is not None
        await self._update_event.wait()

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(accepted_poses)`` on the loop after every drain that accepted any."""
        self._listeners.add(listener)

    def remove_listener(self, listener: Listener) -> None:
        self._listeners.remove(listener)

    # ----------------------------------------------------------- processing

    def _expand_frames(self, items: list[tuple[str, bytes, float]]) -> list[tuple[str | None, bytes, float]]:
        """Split frame samples into records; their key is None (the body comes from the record)."""
        records: list[tuple[str | None, bytes, float]] = []
        frame_head = self._frame_head
        for item in items:
            key, payload, receive_s = item
            if not key.startswith(frame_head):
                records.append(item)
                continue
            try:
                parts = split_frame(payload)
            except PoseDecodeError as error:
                self._received += 1
                self._reject(error.reason, key)
                continue
            records.extend((None, part, receive_s) for part in parts)
        return records

    def _process(self, samples: list[tuple[str, bytes, float]]) -> AcceptedPoses | None:
        """Decode, check and take a batch; returns what was accepted (None if nothing)."""
        now_wall_ns = self._wall_time_ns()
        items = self._expand_frames(samples)
        self._received += len(items)
        if not items:
            return None
        valid = self._decode(items, now_wall_ns)
        if valid is None:
            return None
        rows = valid.rows.tolist()
        stamp_ns, positions_m, orientations_wxyz = valid.stamp_ns, valid.positions_m, valid.orientations_wxyz
        quality, seq = valid.quality, valid.seq
        # Key check and body lookup: one string compare and dict access per pose, the rest in numpy.
        head = self._key_head
        slot_of = self._slot_of_body
        bodies = valid.bodies
        slots_list = [slot_of.get(body, 0) for body in bodies]
        keys = [items[row][0] for row in rows]
        suspects = [
            position
            for position, (key, body, slot) in enumerate(zip(keys, bodies, slots_list, strict=False))
            if slot == 0 or (key is not None and key != head + body)
        ]
        for position in suspects:
            key, body = keys[position], bodies[position]
            if key is not None and key != head + body:
                self._reject(RejectReason.KEY_MISMATCH, key)
                slots_list[position] = -1
            elif self._mapping_fixed:
                self._reject(RejectReason.UNKNOWN_BODY, key)
                slots_list[position] = -1
            else:
                slots_list[position] = slot_of.get(body) or self._new_slot(body, body)
        slots = np.array(slots_list, dtype=np.intp)
        known = slots > 0
        if not known.any():
            return None
        receive_s = np.fromiter((items[row][2] for row in rows), dtype=np.float64, count=len(rows))
        picked = np.flatnonzero(known)
        slots = slots[picked]
        outcome = self._table.accept(
            slots, stamp_ns[picked], positions_m[picked], orientations_wxyz[picked], quality[picked], seq[picked], receive_s[picked]
        )
        self._rejected[RejectReason.OUT_OF_ORDER] += int((outcome == OUT_OF_ORDER).sum())
        self._rejected[RejectReason.JUMP] += int((outcome == JUMP).sum())
        ok = outcome == ACCEPTED
        if not ok.any():
            return None
        taken = picked[ok]
        accepted_slots = slots[ok]
        self._accepted += int(taken.size)
        # Latency: source time to now, when these poses become visible to readers.
        latency_s = (self._wall_time_ns() - stamp_ns[taken]) * 1e-9
        self._table.record_latency(accepted_slots, latency_s)
        self._pending_latency_s.append(latency_s)
        self._pending_latency_count += latency_s.size
        if self._pending_latency_count >= LATENCY_FLUSH_COUNT:
            self._flush_latency()
        if not self._listeners:
            return AcceptedPoses((), (), stamp_ns[taken], positions_m[taken], orientations_wxyz[taken], receive_s[taken])
        slot_list = accepted_slots.tolist()
        return AcceptedPoses(
            tuple(self._vehicle_of_slot[s] for s in slot_list),
            tuple(self._body_of_slot[s] for s in slot_list),
            stamp_ns[taken],
            positions_m[taken],
            orientations_wxyz[taken],
            receive_s[taken],
        )

    def _decode(self, items: list[tuple[str | None, bytes, float]], now_wall_ns: int) -> ValidPoses | None:
        """The poses that passed the wire checks (refusals counted), or None."""
        tolerance_ns = self._future_tolerance_ns
        if len(items) >= BATCH_DECODE_MIN:
            valid = decode_valid([payload for _, payload, _ in items], now_ns=now_wall_ns, future_tolerance_ns=tolerance_ns)
            if valid.rows.size != len(items):
                codes = valid.codes
                for row in np.flatnonzero(codes).tolist():
                    self._reject(DECODE_REASONS[int(codes[row]) - 1], items[row][0])
            return valid if valid.rows.size else None
        rows: list[int] = []
        poses: list[MocapPose] = []
        for row, (key, payload, _) in enumerate(items):
            try:
                poses.append(decode_pose(payload, now_ns=now_wall_ns, future_tolerance_ns=tolerance_ns))
            except PoseDecodeError as error:
                self._reject(error.reason, key)
                continue
            rows.append(row)
        if not poses:
            return None
        return ValidPoses(
            np.zeros(0, dtype=np.uint8),  # refusals already counted
            np.array(rows, dtype=np.intp),
            [p.body for p in poses],
            np.array([p.stamp_ns for p in poses], dtype=np.int64),
            np.array([p.position_m for p in poses], dtype=np.float64),
            np.array([p.orientation_wxyz for p in poses], dtype=np.float64),
            np.array([math.nan if p.quality is None else p.quality for p in poses], dtype=np.float64),
            np.array([p.seq for p in poses], dtype=np.int64),
        )

    def _reject(self, reason: RejectReason, key: str | None) -> None:
        self._rejected[reason] += 1
        log.debug("mocap: refused %s on %s", reason.value, key or "a frame")

    def _new_slot(self, body: str, vehicle_id: str) -> int:
        slot = self._table.add()
        self._slot_of_body[body] = slot
        self._slot_of_vehicle[vehicle_id] = slot
        self._body_of_slot.append(body)
        self._vehicle_of_slot.append(vehicle_id)
        self._index_cache.clear()
        return slot

    # -------------------------------------------------------------- readers

    def vehicle_ids(self) -> tuple[str, ...]:
        """Vehicles with a track (all mapped ones, or every body seen so far)."""
        return tuple(self._slot_of_vehicle)

    def latest(self, vehicle_id: str) -> TrackedPose | None:
        """The vehicle's latest accepted pose, or None if none yet."""
        slot = self._slot_of(vehicle_id)
        table = self._table.columns
        if slot == 0 or not table.has_pose[slot]:
            return None
        quality = float(table.quality[slot])
        pose = MocapPose(
            self._body_of_slot[slot],
            int(table.stamp_ns[slot]),
            _vector3(table.position_m[slot]),
            _quaternion(table.orientation_wxyz[slot]),
            None if math.isnan(quality) else quality,
            int(table.seq[slot]),
        )
        return TrackedPose(vehicle_id, pose, float(table.receive_s[slot]))

    def age_s(self, vehicle_id: str) -> float:
        """Hub-clock seconds since the vehicle's latest accepted pose arrived (inf if none)."""
        slot = self._slot_of(vehicle_id)
        return float(self._clock.now_s() - self._table.columns.receive_s[slot])

    def snapshot(self, vehicle_ids: Sequence[str]) -> PoseSnapshot:
        """Positions (N, 3) and ages (N,) for ``vehicle_ids``, in that order."""
        key = tuple(vehicle_ids)
        index = self._index_cache.get(key)
        if index is None:
            index = np.fromiter((self._slot_of(v) for v in key), dtype=np.intp, count=len(key))
            self._index_cache[key] = index
        table = self._table.columns
        return PoseSnapshot(table.position_m[index], self._clock.now_s() - table.receive_s[index])

    def _slot_of(self, vehicle_id: str) -> int:
        slot = self._slot_of_vehicle.get(vehicle_id)
        if slot is not None:
            return slot
        if self._mapping_fixed:
            raise UnknownVehicleError(f"no rigid body is mapped to vehicle {vehicle_id!r}")
        return 0

    @property
    def rejections(self) -> dict[str, int]:
        """Refused poses by reason code (every reason present)."""
        return {reason.value: count for reason, count in self._rejected.items()}

    @property
    def received(self) -> int:
        return self._received

    @property
    def accepted(self) -> int:
        return self._accepted

    @property
    def pending(self) -> int:
        """Payloads waiting in the inbox for the next drain."""
        return len(self._inbox)

    def body_stats(self, body: str) -> BodyStats:
        slot = self._slot_of_body.get(body)
        if slot is None:
            raise KeyError(f"no track for body {body!r}")
        return self._stats_of(slot, self._clock.now_s())

    def _stats_of(self, slot: int, now_s: float) -> BodyStats:
        t = self._table.columns
        intervals = int(t.interval_count[slot])
        mean_interval_s = float(t.interval_mean_s[slot])
        received = bool(t.has_pose[slot])
        latency_count = int(t.latency_count[slot])
        return BodyStats(
            body=self._body_of_slot[slot],
            vehicle_id=self._vehicle_of_slot[slot],
            accepted=int(t.accepted[slot]),
            rejected=int(t.rejected[slot]),
            lost=int(t.lost[slot]),
            rate_hz=1.0 / mean_interval_s if intervals and mean_interval_s > 0 else math.nan,
            interval_jitter_s=math.sqrt(float(t.interval_var_s2[slot])) if intervals > 1 else math.nan,
            age_s=now_s - float(t.receive_s[slot]) if received else math.inf,
            latency_mean_s=float(t.latency_sum_s[slot]) / latency_count if latency_count else math.nan,
            latency_max_s=float(t.latency_max_s[slot]) if latency_count else math.nan,
            last_stamp_ns=int(t.stamp_ns[slot]) if received else None,
            last_receive_time_s=float(t.receive_s[slot]) if received else None,
        )

    def _flush_latency(self) -> None:
        if not self._pending_latency_s:
            return
        latency_s = np.concatenate(self._pending_latency_s)
        self._pending_latency_s.clear()
        self._pending_latency_count = 0
        self._latency_histogram.add_many(latency_s)
        self._latency_max_s = max(self._latency_max_s, float(latency_s.max()))

    def stats(self) -> HubStats:
        self._flush_latency()
        now_s = self._clock.now_s()
        return HubStats(
            received=self._received,
            accepted=self._accepted,
            rejected=self.rejections,
            inbox_overflow=self._inbox_overflow,
            latency_p50_s=self._latency_histogram.quantile(0.5),
            latency_p99_s=self._latency_histogram.quantile(0.99),
            latency_max_s=self._latency_max_s if self._accepted else math.nan,
            bodies=tuple(self._stats_of(slot, now_s) for slot in range(1, self._table.size)),
        )

    def reset_latency(self) -> None:
        """Forget latency quantiles (e.g. after a warm-up)."""
        self._pending_latency_s.clear()
        self._pending_latency_count = 0
        self._latency_histogram.reset()
        self._latency_max_s = -math.inf


def bodies_from_pairs(pairs: Iterable[str]) -> dict[str, str]:
    """Parse ``["cf1=drone1", "cf2"]`` into {body: vehicle}; a bare name maps to itself."""
    mapping: dict[str, str] = {}
    for item in pairs:
        body, _, vehicle = item.partition("=")
        body = body.strip()
        vehicle = vehicle.strip() or body
        validate_body_name(body)
        if body in mapping:
            raise SettingsError(f"bodies: {body!r} listed twice")
        mapping[body] = vehicle
    return mapping
