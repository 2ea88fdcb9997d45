"""A simulated motion-capture system: true poses in, the poses a real system would report out.

It subscribes to true poses (published by a simulator under a truth prefix,
default ``flysafe/sim/truth``) and republishes them under the mocap prefix
as a camera system would: at its own frame rate, with Gaussian position
noise, a fixed latency and random dropouts. Run it as its own process, so
the poses a mission flies on have crossed Zenoh between processes::

    python -m mocap.simulated --connect tcp/127.0.0.1:7447 --noise-m 0.002 --latency-ms 8 --dropout 0.01

Randomness comes from a seeded ``numpy.random.Generator``. Timestamps are
the truth's (the instant the simulated cameras saw the body).
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import itertools
import logging
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from mocap.errors import ListenError, MocapError, PoseDecodeError
from mocap.schema import DEFAULT_PREFIX, MocapPose, decode_pose, encode_pose, is_frame_key, split_frame
from mocap.shutdown import TEARDOWN_TIMEOUT_S, StopRequest, close_within, exit_now, stop_on_signals
from mocap.transport import (
    DEFAULT_ENDPOINT,
    ENDPOINT_ENV,
    PosePublisher,
    PoseSubscriber,
    Role,
    ZenohSettings,
    describe_endpoints,
    open_session,
    role_endpoints,
)

log = logging.getLogger(__name__)

TRUTH_PREFIX = "flysafe/sim/truth"


@dataclass(frozen=True)
class Imperfections:
    """What the simulated system does to the truth."""

    rate_hz: float = 100.0
    noise_m: float = 0.0
    latency_s: float = 0.0
    dropout: float = 0.0

    def __post_init__(self) -> None:
        if not self.rate_hz > 0:
            raise ValueError(f"rate_hz must be > 0, got {self.rate_hz}")
        if not (self.noise_m >= 0 and self.latency_s >= 0):
            raise ValueError("noise_m and latency_s must be >= 0")
        if not 0 <= self.dropout < 1:
            raise ValueError(f"dropout must be in [0, 1), got {self.dropout}")


class SimulatedMocap:
    """Degrades true poses and publishes them after the latency, from one worker thread."""

    def __init__(
        self, publisher: PosePublisher, imperfections: Imperfections, rng: np.random.Generator, truth_prefix: str = TRUTH_PREFIX
    ) -> None:
        self._publisher = publisher
        self._imperfections = imperfections
        self._rng = rng
        self._truth_prefix = truth_prefix
        self._period_ns = round(1e9 / imperfections.rate_hz)
        self._last_frame: dict[str, int] = {}
        self._sequence: dict[str, itertools.count] = {}
        self._due: list[tuple[int, int, bytes, str]] = []
        self._order = itertools.count()
        self._lock = threading.Condition()
        self._stopped = False
        self._worker = threading.Thread(target=self._publish_when_due, name="simulated-mocap", daemon=True)
        self.truth_received = 0
        self.truth_rejected = 0
        self.dropped = 0
        self.published = 0
        self.closed_cleanly = True

    def start(self) -> None:
        self._worker.start()

    def stop(self) -> None:
        with self._lock:
            self._stopped = True
            self._lock.notify()
        if self._worker.is_alive():
            self._worker.join(timeout=2.0)

    def on_truth(self, key: str, payload: bytes) -> None:
        """Subscriber callback (a Zenoh thread): one pose or one frame of poses."""
        records = split_frame(payload) if is_frame_key(self._truth_prefix, key) else [payload]
        for record in records:
            self.truth_received += 1
            try:
                truth = decode_pose(record)
            except PoseDecodeError as error:
                self.truth_rejected += 1
                log.debug("truth pose refused: %s", error)
                continue
            self._observe(truth)

    def _observe(self, truth: MocapPose) -> None:
        frame = round(truth.stamp_ns / self._period_ns)
        if self._last_frame.get(truth.body) == frame:
            return  # the cameras already saw this body in this frame
        self._last_frame[truth.body] = frame
        sequence = self._sequence.setdefault(truth.body, itertools.count())
        seq = next(sequence)
        imperfections = self._imperfections
        if imperfections.dropout and self._rng.random() < imperfections.dropout:
            self.dropped += 1
            return
        position = np.asarray(truth.position_m, dtype=float)
        if imperfections.noise_m:
            position = position + self._rng.normal(0.0, imperfections.noise_m, 3)
        pose = replace(truth, position_m=(float(position[0]), float(position[1]), float(position[2])), seq=seq)
        due_ns = time.monotonic_ns() + round(imperfections.latency_s * 1e9)
        with self._lock:
            heapq.heappush(self._due, (due_ns, next(self._order), encode_pose(pose), pose.body))
            self._lock.notify()

    def _publish_when_due(self) -> None:
        while True:
            with self._lock:
                while not self._stopped and (not self._due or self._due[0][0] > time.monotonic_ns()):
                    timeout_s = None if not self._due else max(0.0, (self._due[0][0] - time.monotonic_ns()) / 1e9)
                    self._lock.wait(timeout_s)
                if self._stopped:
                    return
                _, _, payload, body = heapq.heappop(self._due)
            try:
                self._publisher.publish_payload(body, payload)
                self.published += 1
            except Exception as error:  # noqa: BLE001 - zenoh raises ZError or RuntimeError as the session closes; nothing to do but say so
                log.debug("publish failed: %s", error)


def run(
    settings: ZenohSettings,
    imperfections: Imperfections,
    seed: int = 0,
    truth_prefix: str = TRUTH_PREFIX,
    mocap_prefix: str = DEFAULT_PREFIX,
    duration_s: float | None = None,
    stop: StopRequest | None = None,
    teardown_timeout_s: float = TEARDOWN_TIMEOUT_S,
) -> SimulatedMocap:
    """Run until ``duration_s`` passes, ``stop`` is set, or Ctrl-C; returns the system (for its counts).

    The teardown undeclares the subscriber first (no more truth comes in),
    then stops the publishing thread, undeclares the publishers and closes
    the session, on a worker thread: after ``teardown_timeout_s`` it is left
    behind and :attr:`SimulatedMocap.closed_cleanly` is False.
    """
    stop = stop or StopRequest()
    session = open_session(settings)
    log.info("simulated mocap %s", describe_endpoints(settings))
    steps: list[Callable[[], object]] = [session.close]
    system: SimulatedMocap | None = None
    try:
        publisher = PosePublisher(session, mocap_prefix, source="simulated")
        steps.insert(0, publisher.close)
        system = SimulatedMocap(publisher, imperfections, np.random.default_rng(seed), truth_prefix)
        system.start()
        steps.insert(0, system.stop)
        subscriber = PoseSubscriber(session, system.on_truth, truth_prefix)
        steps.insert(0, subscriber.close)
        with contextlib.suppress(KeyboardInterrupt):
            stop.wait(duration_s)
    finally:
        closed = close_within(steps, teardown_timeout_s, name="simulated mocap teardown")
        if system is not None:
            system.closed_cleanly = closed
    assert system is not None  # reached only when everything above was set up
    return system


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mocap.simulated``: 0 on a clean stop, 2 on bad options or a listen endpoint in use, 1 on errors."""
    parser = argparse.ArgumentParser(
        prog="python -m mocap.simulated",
        description=__doc__.splitlines()[0],
        epilog=f"Without --listen or --connect it listens on the mocap endpoint {DEFAULT_ENDPOINT} (${ENDPOINT_ENV} overrides it).",
    )
    parser.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to (repeatable)")
    parser.add_argument("--listen", action="append", default=[], help="Zenoh endpoint to listen on (repeatable)")
    parser.add_argument("--rate-hz", type=float, default=100.0)
    parser.add_argument("--noise-m", type=float, default=0.0)
    parser.add_argument("--latency-ms", type=float, default=0.0)
    parser.add_argument("--dropout", type=float, default=0.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--truth-prefix", default=TRUTH_PREFIX)
    parser.add_argument("--prefix", default=DEFAULT_PREFIX, help="mocap key prefix to publish under")
    parser.add_argument(
        "--duration-s", "--seconds", dest="duration_s", type=float, default=None, help="stop after this long (default: until stopped)"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    try:
        imperfections = Imperfections(args.rate_hz, args.noise_m, args.latency_ms / 1e3, args.dropout)
        listen, connect = role_endpoints(Role.PUBLISHER, args.listen, args.connect)
        settings = ZenohSettings(listen=listen, connect=connect)
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    try:
        with stop_on_signals(StopRequest()) as stop:
            system = run(settings, imperfections, args.seed, args.truth_prefix, args.prefix, args.duration_s, stop)
    except ListenError as error:
        print(f"simulated mocap: {error}", file=sys.stderr)
        return 2
    except MocapError as error:
        print(f"simulated mocap: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    if not system.closed_cleanly:
        log.warning("simulated mocap: Zenoh did not close within %g s; exiting without it", TEARDOWN_TIMEOUT_S)
        exit_now(0)
    log.info(
        "simulated mocap: %d true poses in (%d refused), %d published, %d dropped",
        system.truth_received,
        system.truth_rejected,
        system.published,
        system.dropped,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
