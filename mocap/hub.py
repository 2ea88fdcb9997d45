"""The mocap hub: the latest accepted pose of every tracked body, for the mission loop.

Threads: :meth:`MocapHub.on_payload` may be called from any thread (Zenoh's
callback threads). It only appends ``(key, payload, receive time)`` to a
deque and, once per burst, schedules :meth:`MocapHub.drain` on the asyncio
loop with ``call_soon_threadsafe``; it takes no lock and never waits. All
decoding, checking and state changes happen in :meth:`drain`, on the loop's
thread, so readers on the loop (``latest``, ``snapshot``, ``stats``) see a
consistent state without locks.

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
from dataclasses import dataclass
from typing import Callable, Iterable, Mapping, NamedTuple, Protocol, Sequence

import numpy as np

from mocap.errors import PoseDecodeError, RejectReason, SettingsError
from mocap.schema import (
    DECODE_REASONS,
    DEFAULT_PREFIX,
    SEQUENCE_MODULUS,
    MocapPose,
    FRAME_CHUNK,
    decode_batch,
    decode_pose,
    split_frame,
    validate_body_name,
    validate_prefix,
)
from mocap.stats import EwmaStats, LogHistogram, RunningStats

log = logging.getLogger(__name__)

#: Batches at least this long are decoded with numpy (decode_batch); shorter
#: ones pose by pose (decode_pose), which is cheaper below this size.
BATCH_DECODE_MIN = 32
_HALF_SEQUENCE = SEQUENCE_MODULUS // 2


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


class _Track:
    """Per-body state; O(1) memory however long the run."""

    __slots__ = (
        "slot",
        "body",
        "vehicle_id",
        "tracked",
        "last_stamp_ns",
        "last_x",
        "last_y",
        "last_z",
        "last_seq",
        "last_receive_s",
        "intervals",
        "latency",
        "accepted",
        "rejected",
        "lost",
    )

    def __init__(self, slot: int, body: str, vehicle_id: str, rate_alpha: float) -> None:
        self.slot = slot
        self.body = body
        self.vehicle_id = vehicle_id
        self.tracked: TrackedPose | None = None
        self.last_stamp_ns: int | None = None
        self.last_x = self.last_y = self.last_z = 0.0
        self.last_seq = 0
        self.last_receive_s = math.nan
        self.intervals = EwmaStats(rate_alpha)
        self.latency = RunningStats()
        self.accepted = 0
        self.rejected = 0
        self.lost = 0


Listener = Callable[[Sequence[TrackedPose]], None]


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
        self._future_tolerance_ns = int(round(future_tolerance_s * 1e9))
        self._rate_alpha = rate_alpha
        self._inbox_limit = inbox_limit
        self._wall_time_ns = wall_time_ns

        self._inbox: collections.deque[tuple[str, bytes, float]] = collections.deque()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._drain_pending = False
        self._update_event: asyncio.Event | None = None
        self._listeners: list[Listener] = []

        self._tracks: dict[str, _Track] = {}
        self._track_of_vehicle: dict[str, _Track] = {}
        self._mapping_fixed = bodies is not None
        # Row 0 is a sentinel (NaN position, never received) for vehicles without a track.
        self._positions = np.full((9, 3), np.nan)
        self._receive_s = np.full(9, -np.inf)
        self._index_cache: dict[tuple[str, ...], np.ndarray] = {}

        self._received = 0
        self._accepted = 0
        self._inbox_overflow = 0
        self._rejected = {reason: 0 for reason in RejectReason}
        self._latency_histogram = LogHistogram()
        self._latency_max_s = -math.inf

        if bodies is not None:
            vehicles_seen: dict[str, str] = {}
            for body, vehicle_id in bodies.items():
                validate_body_name(body)
                if not isinstance(vehicle_id, str) or not vehicle_id:
                    raise SettingsError(f"bodies[{body!r}]: vehicle id must be a non-empty string")
                if vehicle_id in vehicles_seen:
                    raise SettingsError(
                        f"bodies: vehicle {vehicle_id!r} is mapped from both {vehicles_seen[vehicle_id]!r} and {body!r}"
                    )
                vehicles_seen[vehicle_id] = body
                self._new_track(body, vehicle_id)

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
        if accepted:
            self._record_latency(accepted)
            for listener in tuple(self._listeners):
                try:
                    listener(accepted)
                except Exception:
                    log.exception("mocap hub listener failed")
            if self._update_event is not None:
                self._update_event.set()
                self._update_event = asyncio.Event()
        return len(items)

    def _record_latency(self, accepted: list[TrackedPose]) -> None:
        """Source timestamp to now, when the poses became visible to readers."""
        now_wall_ns = self._wall_time_ns()
        stamps = np.fromiter((t.pose.stamp_ns for t in accepted), dtype=np.int64, count=len(accepted))
        latencies_s = (now_wall_ns - stamps) * 1e-9
        self._latency_histogram.add_many(latencies_s)
        self._latency_max_s = max(self._latency_max_s, float(latencies_s.max()))
        tracks = self._tracks
        for tracked, latency_s in zip(accepted, latencies_s.tolist()):
            tracks[tracked.pose.body].latency.add(latency_s)

    async def wait_for_update(self) -> None:
        """Wait until the next drain that accepts at least one pose."""
        if self._update_event is None:
            self.attach_loop()
        assert self._update_event is not None
        await self._update_event.wait()

    def add_listener(self, listener: Listener) -> None:
        """Call ``listener(accepted_poses)`` on the loop after every drain that accepted any."""
        self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        if listener in self._listeners:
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

    def _process(self, samples: list[tuple[str, bytes, float]]) -> list[TrackedPose]:
        now_wall_ns = self._wall_time_ns()
        items = self._expand_frames(samples)
        self._received += len(items)
        accepted: list[TrackedPose] = []
        if len(items) >= BATCH_DECODE_MIN:
            batch = decode_batch(
                [payload for _, payload, _ in items], now_ns=now_wall_ns, future_tolerance_ns=self._future_tolerance_ns
            )
            codes = batch.reason_codes.tolist()
            stamps = batch.stamp_ns.tolist()
            positions = batch.positions_m.tolist()
            orientations = batch.orientations_wxyz.tolist()
            qualities = batch.quality.tolist()
            seqs = batch.seq.tolist()
            for index, (key, _, receive_s) in enumerate(items):
                code = codes[index]
                if code:
                    self._reject(DECODE_REASONS[code - 1], key)
                    continue
                quality = qualities[index]
                pose = MocapPose(
                    batch.bodies[index],  # type: ignore[arg-type]
                    stamps[index],
                    tuple(positions[index]),  # type: ignore[arg-type]
                    tuple(orientations[index]),  # type: ignore[arg-type]
                    None if quality != quality else quality,
                    seqs[index],
                )
                self._consider(key, pose, receive_s, accepted)
        else:
            for key, payload, receive_s in items:
                try:
                    pose = decode_pose(payload, now_ns=now_wall_ns, future_tolerance_ns=self._future_tolerance_ns)
                except PoseDecodeError as error:
                    self._reject(error.reason, key)
                    continue
                self._consider(key, pose, receive_s, accepted)
        return accepted

    def _reject(self, reason: RejectReason, key: str | None, track: _Track | None = None) -> None:
        self._rejected[reason] += 1
        if track is not None:
            track.rejected += 1
        log.debug("mocap: refused %s on %s", reason.value, key or "a frame")

    def _consider(self, key: str | None, pose: MocapPose, receive_s: float, accepted: list[TrackedPose]) -> None:
        body = pose.body
        if key is not None and not (key.startswith(self._key_head) and key[len(self._key_head) :] == body):
            self._reject(RejectReason.KEY_MISMATCH, key)
            return
        track = self._tracks.get(body)
        if track is None:
            if self._mapping_fixed:
                self._reject(RejectReason.UNKNOWN_BODY, key)
                return
            track = self._new_track(body, body)
        x, y, z = pose.position_m
        last_stamp_ns = track.last_stamp_ns
        if last_stamp_ns is not None:
            dt_s = (pose.stamp_ns - last_stamp_ns) * 1e-9
            if dt_s <= 0.0:
                self._reject(RejectReason.OUT_OF_ORDER, key, track)
                return
            dx = x - track.last_x
            dy = y - track.last_y
            dz = z - track.last_z
            if math.sqrt(dx * dx + dy * dy + dz * dz) > self._max_speed_mps * dt_s + self._jump_tolerance_m:
                self._reject(RejectReason.JUMP, key, track)
                return
            gap = (pose.seq - track.last_seq) % SEQUENCE_MODULUS
            if 1 < gap < _HALF_SEQUENCE:
                track.lost += gap - 1
            track.intervals.add(receive_s - track.last_receive_s)
        track.last_stamp_ns = pose.stamp_ns
        track.last_x, track.last_y, track.last_z = x, y, z
        track.last_seq = pose.seq
        track.last_receive_s = receive_s
        track.accepted += 1
        tracked = TrackedPose(track.vehicle_id, pose, receive_s)
        track.tracked = tracked
        slot = track.slot
        self._positions[slot] = pose.position_m
        self._receive_s[slot] = receive_s
        self._accepted += 1
        accepted.append(tracked)

    def _new_track(self, body: str, vehicle_id: str) -> _Track:
        slot = len(self._tracks) + 1
        if slot >= self._receive_s.size:
            capacity = 2 * self._receive_s.size
            positions = np.full((capacity, 3), np.nan)
            positions[: self._positions.shape[0]] = self._positions
            receive_s = np.full(capacity, -np.inf)
            receive_s[: self._receive_s.size] = self._receive_s
            self._positions, self._receive_s = positions, receive_s
        track = _Track(slot, body, vehicle_id, self._rate_alpha)
        self._tracks[body] = track
        self._track_of_vehicle[vehicle_id] = track
        self._index_cache.clear()
        return track

    # -------------------------------------------------------------- readers

    def vehicle_ids(self) -> tuple[str, ...]:
        """Vehicles with a track (all mapped ones, or every body seen so far)."""
        return tuple(self._track_of_vehicle)

    def latest(self, vehicle_id: str) -> TrackedPose | None:
        """The vehicle's latest accepted pose, or None if none yet."""
        track = self._track_of_vehicle.get(vehicle_id)
        if track is None:
            if self._mapping_fixed:
                raise UnknownVehicleError(f"no rigid body is mapped to vehicle {vehicle_id!r}")
            return None
        return track.tracked

    def age_s(self, vehicle_id: str) -> float:
        """Hub-clock seconds since the vehicle's latest accepted pose arrived (inf if none)."""
        tracked = self.latest(vehicle_id)
        return math.inf if tracked is None else self._clock.now_s() - tracked.receive_time_s

    def snapshot(self, vehicle_ids: Sequence[str]) -> PoseSnapshot:
        """Positions (N, 3) and ages (N,) for ``vehicle_ids``, in that order."""
        key = tuple(vehicle_ids)
        index = self._index_cache.get(key)
        if index is None:
            index = np.fromiter((self._slot_of(v) for v in key), dtype=np.intp, count=len(key))
            self._index_cache[key] = index
        now_s = self._clock.now_s()
        return PoseSnapshot(self._positions[index], now_s - self._receive_s[index])

    def _slot_of(self, vehicle_id: str) -> int:
        track = self._track_of_vehicle.get(vehicle_id)
        if track is not None:
            return track.slot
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
        track = self._tracks.get(body)
        if track is None:
            raise KeyError(f"no track for body {body!r}")
        return self._stats_of(track, self._clock.now_s())

    def _stats_of(self, track: _Track, now_s: float) -> BodyStats:
        mean_interval_s = track.intervals.mean
        rate_hz = 1.0 / mean_interval_s if track.intervals.count and mean_interval_s > 0 else math.nan
        return BodyStats(
            body=track.body,
            vehicle_id=track.vehicle_id,
            accepted=track.accepted,
            rejected=track.rejected,
            lost=track.lost,
            rate_hz=rate_hz,
            interval_jitter_s=track.intervals.std,
            age_s=now_s - track.last_receive_s if track.accepted else math.inf,
            latency_mean_s=track.latency.mean,
            latency_max_s=track.latency.max if track.latency.count else math.nan,
            last_stamp_ns=track.last_stamp_ns,
            last_receive_time_s=track.last_receive_s if track.accepted else None,
        )

    def stats(self) -> HubStats:
        now_s = self._clock.now_s()
        return HubStats(
            received=self._received,
            accepted=self._accepted,
            rejected=self.rejections,
            inbox_overflow=self._inbox_overflow,
            latency_p50_s=self._latency_histogram.quantile(0.5),
            latency_p99_s=self._latency_histogram.quantile(0.99),
            latency_max_s=self._latency_max_s if self._accepted else math.nan,
            bodies=tuple(self._stats_of(track, now_s) for track in self._tracks.values()),
        )

    def reset_latency(self) -> None:
        """Forget latency quantiles (e.g. after a warm-up)."""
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
