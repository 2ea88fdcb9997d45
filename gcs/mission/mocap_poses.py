"""Poses from motion capture over Zenoh for the mission loop.

:class:`MocapPoses` opens the mocap hub on the mission's Zenoh settings and
hands the loop the latest position and its age per vehicle. By default the
GCS connects to the mocap endpoint ``tcp/127.0.0.1:7447``, where the bridge
listens (:func:`zenoh_settings`). For simulated vehicles with
``mocap.simulate.enabled`` it also publishes the simulator's true poses
(:class:`TruthFeed`) and, with ``spawn``, starts the simulated mocap system
(``python -m mocap.simulated``) as a separate process that takes the
bridge's place (:func:`mocap.meeting.simulated_mocap_meeting_point`), so the
poses the mission flies on have crossed Zenoh between processes.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from typing import IO

import numpy as np

from drivers.base import Driver
from drivers.state import Pose
from gcs.config.models import MissionConfig
from mocap.errors import MocapError, SettingsError
from mocap.hub import MocapHub
from mocap.meeting import MeetingPoint, check_spawnable, is_loopback_endpoint, simulated_mocap_meeting_point
from mocap.schema import encode_batch
from mocap.service import MocapLink
from mocap.simulated import TRUTH_PREFIX
from mocap.transport import PosePublisher, Role, ZenohFields, ZenohSettings, describe_endpoints, settings_for, tcp_endpoint_taken
from sim.kernel.clock import Clock

log = logging.getLogger(__name__)

FIRST_POSE_POLL_S = 0.05


class MocapUnavailable(RuntimeError):
    """No mocap pose arrived for some vehicles before the timeout, or the simulated mocap system could not start."""


def zenoh_settings(config: ZenohFields, adminspace: bool = False) -> ZenohSettings:
    """The mission's Zenoh section as the transport's settings.

    With no ``listen``, ``connect`` or ``router`` the GCS, a pose subscriber,
    connects to the mocap endpoint (:func:`mocap.transport.default_endpoint`).
    """
    return settings_for(Role.SUBSCRIBER, dataclasses.asdict(config), adminspace=adminspace)


def body_map(config: MissionConfig) -> dict[str, str]:
    """Rigid-body name -> vehicle id (a vehicle's own id when it names no body)."""
    return {vehicle.mocap_body or vehicle.id: vehicle.id for vehicle in config.vehicles}


class TruthFeed:
    """Publishes the simulated world's true poses, one frame per telemetry tick."""

    def __init__(self, world, session, bodies: dict[str, str], rate_hz: float) -> None:
        self._world = world
        self._publisher = PosePublisher(session, TRUTH_PREFIX, source="sim")
        vehicle_to_body = {vehicle_id: body for body, vehicle_id in bodies.items()}
        tracked = [
            (index, vehicle_to_body[vehicle_id]) for index, vehicle_id in enumerate(world.vehicle_ids) if vehicle_id in vehicle_to_body
        ]
        self._rows = np.array([index for index, _ in tracked], dtype=np.intp)
        self._bodies = [body for _, body in tracked]
        self._identity_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (len(self._bodies), 1))
        self._subscription = world.add_telemetry_listener(self._on_frame, rate_hz=rate_hz)

    def _on_frame(self, frame) -> None:
        if not self._bodies:
            return
        positions = np.asarray(self._world.positions_m, dtype=float)[self._rows]
        self._publisher.publish_frame(encode_batch(self._bodies, time.time_ns(), positions, self._identity_wxyz))

    def close(self) -> None:
        self._subscription.cancel()
        self._publisher.close()


class MocapPoses:
    """The mission's mocap hub, its Zenoh link and, in simulation, the truth feed and mocap process."""

    def __init__(self, config: MissionConfig, clock: Clock, seed: int) -> None:
        self.config = config
        self.clock = clock
        self._seed = seed
        mocap = config.mocap
        self.hub = MocapHub(
            clock,
            bodies=body_map(config),
            prefix=mocap.prefix,
            max_speed_mps=mocap.max_speed_mps,
            jump_tolerance_m=mocap.jump_tolerance_m,
        )
        self.link = MocapLink(self.hub, zenoh_settings(mocap.zenoh, adminspace=mocap.simulate.enabled and mocap.simulate.spawn))
        self._truth: TruthFeed | None = None
        self._process: subprocess.Popen | None = None
        self._process_stderr: IO[bytes] | None = None
        self._forward_tasks: set[asyncio.Task] = set()

    async def start(self, world, drivers: Sequence[Driver]) -> None:
        """Open the link (and the simulation's feed and process); wait for a pose of every vehicle."""
        mocap = self.config.mocap
        if mocap.simulate.enabled and mocap.simulate.spawn and not self._needs_bound_endpoint():
            # Where the GCS connects to the process it spawns, a squatter there is found before the link
            # opens: Zenoh would otherwise spend its whole handshake timeout on a listener that is not Zenoh.
            self._meeting_point([])
        try:
            await self.link.open_async()
        except MocapError as error:
            raise MocapUnavailable(f"mocap link ({describe_endpoints(self.link.settings)}): {error}") from error
        if mocap.simulate.enabled:
            if world is None:
                raise MocapUnavailable("mocap.simulate needs simulated vehicles (driver: sim)")
            self._truth = TruthFeed(world, self.link.session, body_map(self.config), mocap.simulate.rate_hz)
            if mocap.simulate.spawn:
                self._process = await asyncio.to_thread(self._spawn_simulated_mocap)
        if mocap.forward_to_vehicles:
            self._forward_to(drivers)
        await self._wait_for_first_poses(mocap.first_pose_timeout_s)

    def _spawn_simulated_mocap(self) -> subprocess.Popen:
        """Start ``python -m mocap.simulated`` where it meets the GCS (blocking: run it off the loop)."""
        bound = [endpoint for endpoint in self.link.endpoints() if is_loopback_endpoint(endpoint)] if self._needs_bound_endpoint() else []
        meeting = self._meeting_point(bound)
        simulate = self.config.mocap.simulate
        command = [
            sys.executable, "-m", "mocap.simulated",
            *meeting.arguments(),
            "--rate-hz", str(simulate.rate_hz),
            "--noise-m", str(simulate.noise_m),
            "--latency-ms", str(simulate.latency_ms),
            "--dropout", str(simulate.dropout),
            "--seed", str(self._seed),
            "--prefix", self.config.mocap.prefix,
        ]  # fmt: skip
        log.info("starting the simulated mocap system: %s", " ".join(command))
        self._process_stderr = tempfile.TemporaryFile()  # noqa: SIM115 - kept open for the process; closed in close()
        return subprocess.Popen(command, stdin=subprocess.DEVNULL, stderr=self._process_stderr)

    def _needs_bound_endpoint(self) -> bool:
        """The GCS listens (no loopback endpoint to connect to): the process connects to where it is bound."""
        return not any(is_loopback_endpoint(endpoint) for endpoint in self.link.settings.connect)

    def _meeting_point(self, bound: Sequence[str]) -> MeetingPoint:
        """Where the spawned process listens or connects; a clear error if it cannot, or if another process holds it."""
        settings = self.link.settings
        try:
            check_spawnable(settings)
            meeting = simulated_mocap_meeting_point(settings, bound)
        except SettingsError as error:
            raise MocapUnavailable(f"mocap.zenoh.{error}") from error
        taken = [endpoint for endpoint in meeting.listen if tcp_endpoint_taken(endpoint)]
        if taken:  # the GCS itself only connects there: another process listens, and its poses would mix in
            raise MocapUnavailable(
                f"{taken[0]} is already taken by another process (a bridge, or another mission's simulated mocap?), "
                "so the simulated mocap system cannot listen there; stop it, or give this mission other mocap.zenoh.connect endpoints"
            )
        return meeting

    def _process_failure(self, returncode: int) -> str:
        """Why the simulated mocap process stopped: its exit code and last stderr line."""
        last_line = ""
        if self._process_stderr is not None:
            self._process_stderr.seek(0)
            lines = [line.strip() for line in self._process_stderr.read().decode(errors="replace").splitlines() if line.strip()]
            last_line = lines[-1] if lines else ""
        return f"the simulated mocap process exited with code {returncode}" + (f": {last_line}" if last_line else "")

    def _forward_to(self, drivers: Sequence[Driver]) -> None:
        """Send every accepted pose on to its vehicle's estimator."""
        by_vehicle = {driver.vehicle_id: driver for driver in drivers}

        def forward(accepted) -> None:
            loop = asyncio.get_running_loop()
            for index, vehicle_id in enumerate(accepted.vehicle_ids):  # one estimator message per accepted pose
                driver = by_vehicle.get(vehicle_id)
                if driver is None:
                    continue
                pose = Pose(accepted.positions_m[index], tuple(accepted.orientations_wxyz[index]), float(accepted.receive_time_s[index]))
                task = loop.create_task(driver.send_external_pose(pose))
                self._forward_tasks.add(task)
                task.add_done_callback(self._forward_tasks.discard)

        self.hub.add_listener(forward)

    async def _wait_for_first_poses(self, timeout_s: float) -> None:
        vehicle_ids = tuple(vehicle.id for vehicle in self.config.vehicles)
        deadline_s = self.clock.now_s() + timeout_s
        while True:
            positions, _ = self.hub.snapshot(vehicle_ids)
            missing = [
                vehicle_id for vehicle_id, known in zip(vehicle_ids, np.all(np.isfinite(positions), axis=-1), strict=True) if not known
            ]
            if not missing:
                return
            if self.clock.now_s() >= deadline_s:
                raise MocapUnavailable(
                    f"no mocap pose within {timeout_s:g} s for: {', '.join(missing)} "
                    f"({describe_endpoints(self.link.settings)}; is the bridge running?)"
                )
            if self._process is not None and self._process.poll() is not None:
                raise MocapUnavailable(self._process_failure(self._process.returncode))
            await self.clock.sleep(FIRST_POSE_POLL_S)

    @property
    def process(self) -> subprocess.Popen | None:
        """The simulated mocap process, when the mission started one."""
        return self._process

    def snapshot(self, vehicle_ids: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
        """Latest positions (N, 3) (NaN: none yet) and their ages (N,) in seconds."""
        positions, ages = self.hub.snapshot(vehicle_ids)
        return positions, ages

    def stats_record(self) -> dict:
        stats = self.hub.stats()
        return {"received": stats.received, "accepted": stats.accepted, "rejected": dict(stats.rejected)}

    def close(self) -> None:
        if self._truth is not None:
            self._truth.close()
            self._truth = None
        if self._process is not None:
            self._process.terminate()
            try:
                self._process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
            self._process = None
        if self._process_stderr is not None:
            self._process_stderr.close()
            self._process_stderr = None
        self.link.close()
