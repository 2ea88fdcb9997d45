"""Bridges from a motion-capture system to Zenoh pose samples.

Sources:

- ``vicon``, ``optitrack``, ``qualisys``, ``vrpn``: through the
  ``motioncapture`` package (libmotioncapture bindings), imported only when
  such a source is opened.
- ``mock``: built in, no hardware and no ``motioncapture``: named bodies fly
  smooth deterministic trajectories at a fixed rate, so the whole path can
  be exercised anywhere.

The world frame of the motion-capture system must be set up as ENU
(x east, y north, z up) in metres; the bridge does not transform poses.

Run as ``python -m mocap.bridge --system mock --bodies cf1,cf2`` (see
``--help``) or through ``flysafe mocap bridge``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from mocap.errors import BridgeError, SettingsError
from mocap.schema import encode_batch, validate_body_name, with_stamp

log = logging.getLogger(__name__)

MOTIONCAPTURE_SYSTEMS = ("vicon", "optitrack", "qualisys", "vrpn")
SYSTEMS = (*MOTIONCAPTURE_SYSTEMS, "mock")
STAMP_MODES = ("frame", "publish")


@dataclass(frozen=True)
class Frame:
    """One motion-capture frame: B bodies, positions (B, 3) m, quaternions (B, 4) wxyz."""

    stamp_ns: int
    bodies: tuple[str, ...]
    positions_m: np.ndarray
    orientations_wxyz: np.ndarray


class FrameSource(Protocol):
    def next_frame(self) -> Frame:
        """Block until the next frame and return it."""

    def close(self) -> None: ...


def _import_motioncapture() -> Any:
    try:
        import motioncapture
    except ImportError as error:
        raise BridgeError(
            "the 'motioncapture' package (libmotioncapture bindings) is needed for vicon/optitrack/"
            "qualisys/vrpn: pip install motioncapture   (the 'mock' system works without it)"
        ) from error
    return motioncapture


class MockSystem:
    """Bodies flying deterministic smooth paths, paced at ``rate_hz``.

    Body ``i`` of ``B`` circles (radius ``radius_m``, angular rate
    ``angular_rate_radps``) around its own point of a grid with ``spacing_m``,
    bobbing ±0.2 m around ``height_m``, facing along its velocity. Positions
    depend only on the frame index, so two runs give the same poses.
    """

    def __init__(
        self,
        bodies: Sequence[str],
        rate_hz: float,
        *,
        radius_m: float = 0.5,
        angular_rate_radps: float = 0.6,
        height_m: float = 1.0,
        spacing_m: float = 2.0,
        monotonic_s: Callable[[], float] = time.monotonic,
        sleep_s: Callable[[float], None] = time.sleep,
        wall_time_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        if not bodies:
            raise SettingsError("bodies: the mock system needs at least one body name")
        if not (rate_hz > 0 and math.isfinite(rate_hz)):
            raise SettingsError(f"rate_hz: must be positive, got {rate_hz}")
        self.bodies = tuple(validate_body_name(b) for b in bodies)
        if len(set(self.bodies)) != len(self.bodies):
            raise SettingsError("bodies: names must be unique")
        self.rate_hz = float(rate_hz)
        self._period_s = 1.0 / self.rate_hz
        self._radius_m = radius_m
        self._omega = angular_rate_radps
        self._height_m = height_m
        count = len(self.bodies)
        columns = math.ceil(math.sqrt(count))
        index = np.arange(count)
        grid = np.stack([index % columns, index // columns], axis=1).astype(float)
        self._centres_m = (grid - grid.mean(axis=0)) * spacing_m
        self._phases = 2.0 * np.pi * index / count
        self._monotonic_s = monotonic_s
        self._sleep_s = sleep_s
        self._wall_time_ns = wall_time_ns
        self._frame_index = 0
        self._start_s: float | None = None
        self.late_frames = 0

    def poses_at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Positions (B, 3) and quaternions (B, 4) of every body at time ``t_s``."""
        angle = self._omega * t_s + self._phases
        positions = np.empty((len(self.bodies), 3))
        positions[:, 0] = self._centres_m[:, 0] + self._radius_m * np.cos(angle)
        positions[:, 1] = self._centres_m[:, 1] + self._radius_m * np.sin(angle)
        positions[:, 2] = self._height_m + 0.2 * np.sin(0.5 * angle)
        yaw = angle + 0.5 * np.pi * np.sign(self._omega)
        orientations = np.zeros((len(self.bodies), 4))
        orientations[:, 0] = np.cos(0.5 * yaw)
        orientations[:, 3] = np.sin(0.5 * yaw)
        return positions, orientations

    def next_frame(self) -> Frame:
        now_s = self._monotonic_s()
        if self._start_s is None:
            self._start_s = now_s
        deadline_s = self._start_s + self._frame_index * self._period_s
        if now_s < deadline_s:
            self._sleep_s(deadline_s - now_s)
        elif now_s - deadline_s > self._period_s:
            # More than a frame behind: restart the schedule instead of bursting.
            self.late_frames += 1
            self._start_s = now_s - self._frame_index * self._period_s
        positions, orientations = self.poses_at(self._frame_index * self._period_s)
        self._frame_index += 1
        return Frame(self._wall_time_ns(), self.bodies, positions, orientations)

    def close(self) -> None:
        pass


class MotionCaptureSystem:
    """Frames from a real system through libmotioncapture.

    ``connect`` defaults to ``motioncapture.connect`` and can be replaced
    (tests). ``options`` are passed to libmotioncapture after ``hostname``.
    Bodies not in ``bodies`` (when given), with names that are not valid
    wire names, or with non-finite poses (occluded) are skipped and counted.
    """

    def __init__(
        self,
        system: str,
        hostname: str,
        *,
        bodies: Sequence[str] | None = None,
        options: Mapping[str, str] | None = None,
        connect: Callable[[str, dict[str, str]], Any] | None = None,
        wall_time_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        if system not in MOTIONCAPTURE_SYSTEMS:
            raise SettingsError(f"system: {system!r} is not one of {', '.join(MOTIONCAPTURE_SYSTEMS)}")
        if connect is None:
            connect = _import_motioncapture().connect
        config = {"hostname": hostname, **dict(options or {})}
        log.info("connecting to %s at %s", system, hostname)
        try:
            self._mocap = connect(system, config)
        except Exception as error:
            raise BridgeError(f"could not connect to {system} at {hostname}: {error}") from error
        self.system = system
        self._wanted = None if bodies is None else frozenset(validate_body_name(b) for b in bodies)
        self._wall_time_ns = wall_time_ns
        self._invalid_names_warned: set[str] = set()
        self.skipped = 0

    def _wire_name_ok(self, name: str) -> bool:
        try:
            validate_body_name(name)
            return True
        except ValueError:
            if name not in self._invalid_names_warned:
                self._invalid_names_warned.add(name)
                log.warning("skipping rigid body %r: not a valid body name (letters, digits, '_', '.', '-')", name)
            return False

    def next_frame(self) -> Frame:
        self._mocap.waitForNextFrame()
        stamp_ns = self._wall_time_ns()
        rigid_bodies = self._mocap.rigidBodies
        names = [name for name in rigid_bodies if (self._wanted is None or name in self._wanted) and self._wire_name_ok(name)]
        positions = np.array([np.asarray(rigid_bodies[n].position, dtype=float).reshape(3) for n in names]).reshape(-1, 3)
        orientations = np.array([(r.w, r.x, r.y, r.z) for r in (rigid_bodies[n].rotation for n in names)], dtype=float).reshape(-1, 4)
        finite = np.isfinite(positions).all(axis=1) & np.isfinite(orientations).all(axis=1)
        finite &= np.linalg.norm(orientations, axis=1) > 1e-6
        if not finite.all():
            self.skipped += int((~finite).sum())
            names = [n for n, ok in zip(names, finite.tolist(), strict=False) if ok]
            positions, orientations = positions[finite], orientations[finite]
        return Frame(stamp_ns, tuple(names), positions, orientations)

    def close(self) -> None:
        self._mocap = None


def open_source(
    system: str,
    *,
    host: str = "localhost",
    bodies: Sequence[str] | None = None,
    rate_hz: float = 120.0,
    options: Mapping[str, str] | None = None,
) -> FrameSource:
    """The frame source for ``system`` (one of :data:`SYSTEMS`)."""
    if system == "mock":
        if not bodies:
            raise SettingsError("bodies: --system mock needs --bodies, e.g. --bodies cf1,cf2")
        return MockSystem(bodies, rate_hz)
    if system in MOTIONCAPTURE_SYSTEMS:
        return MotionCaptureSystem(system, host, bodies=bodies, options=options)
    raise SettingsError(f"system: {system!r} is not one of {', '.join(SYSTEMS)}")


class PayloadSink(Protocol):
    def publish_payload(self, body: str, payload: bytes) -> None: ...

    def publish_frame(self, records: list[bytes]) -> None: ...


@dataclass
class BridgeStats:
    frames: int = 0
    published: int = 0
    throttled_frames: int = 0
    published_per_body: dict[str, int] = field(default_factory=dict)

    def to_record(self) -> dict[str, Any]:
        return {
            "frames": self.frames,
            "published": self.published,
            "throttled_frames": self.throttled_frames,
            "published_per_body": dict(self.published_per_body),
        }


class PoseBridge:
    """Reads frames from a source and publishes every body's pose.

    ``stamp_mode``: ``frame`` stamps each pose with its frame's time (the
    measurement time); ``publish`` re-stamps each pose just before it is
    sent, which isolates transport latency in measurements.
    ``max_rate_hz`` (0: no limit) skips frames arriving sooner than
    ``1 / max_rate_hz`` after the last published one. ``frame_batch``
    publishes each frame as one sample on the frame key instead of one
    sample per body (far fewer samples for many bodies).
    """

    def __init__(
        self,
        source: FrameSource,
        sink: PayloadSink,
        *,
        stamp_mode: str = "frame",
        max_rate_hz: float = 0.0,
        frame_batch: bool = False,
        wall_time_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        if stamp_mode not in STAMP_MODES:
            raise SettingsError(f"stamp_mode: {stamp_mode!r} is not one of {', '.join(STAMP_MODES)}")
        if not (max_rate_hz >= 0 and math.isfinite(max_rate_hz)):
            raise SettingsError(f"max_rate_hz: must be >= 0, got {max_rate_hz}")
        self._source = source
        self._sink = sink
        self._restamp = stamp_mode == "publish"
        self._frame_batch = frame_batch
        self._min_interval_ns = int(1e9 / max_rate_hz) if max_rate_hz > 0 else 0
        self._last_published_ns: int | None = None
        self._wall_time_ns = wall_time_ns
        self._seq: dict[str, int] = {}
        self.stats = BridgeStats()

    def step(self) -> int:
        """Read one frame and publish it; returns the number of poses sent."""
        frame = self._source.next_frame()
        self.stats.frames += 1
        if (
            self._min_interval_ns
            and self._last_published_ns is not None
            and frame.stamp_ns - self._last_published_ns < self._min_interval_ns * 0.999
        ):
            self.stats.throttled_frames += 1
            return 0
        self._last_published_ns = frame.stamp_ns
        if not frame.bodies:
            return 0
        seq = np.fromiter((self._seq.get(b, 0) for b in frame.bodies), dtype=np.int64, count=len(frame.bodies))
        per_body = self.stats.published_per_body
        if self._frame_batch:
            payloads = encode_batch(frame.bodies, frame.stamp_ns, frame.positions_m, frame.orientations_wxyz, seq)
            if self._restamp:  # after encoding: the stamp is the moment the frame is put
                stamp_ns = self._wall_time_ns()
                payloads = [with_stamp(payload, stamp_ns) for payload in payloads]
            self._sink.publish_frame(payloads)
        else:
            payloads = encode_batch(frame.bodies, frame.stamp_ns, frame.positions_m, frame.orientations_wxyz, seq)
            for body, payload in zip(frame.bodies, payloads, strict=False):
                self._sink.publish_payload(body, with_stamp(payload, self._wall_time_ns()) if self._restamp else payload)
        for body, number in zip(frame.bodies, seq.tolist(), strict=False):
            self._seq[body] = number + 1
            per_body[body] = per_body.get(body, 0) + 1
        self.stats.published += len(payloads)
        return len(payloads)

    def run(
        self,
        *,
        max_frames: int | None = None,
        duration_s: float | None = None,
        stop: threading.Event | None = None,
        monotonic_s: Callable[[], float] = time.monotonic,
    ) -> BridgeStats:
        """Publish until ``max_frames`` frames, ``duration_s`` or ``stop`` is set."""
        start_s = monotonic_s()
        while True:
            if stop is not None and stop.is_set():
                break
            if max_frames is not None and self.stats.frames >= max_frames:
                break
            if duration_s is not None and monotonic_s() - start_s >= duration_s:
                break
            self.step()
        return self.stats
