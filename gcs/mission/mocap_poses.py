"""Poses from motion capture over Zenoh for the mission loop.

:class:`MocapPoses` opens the mocap hub on the mission's Zenoh settings and
hands the loop the latest position and its age per vehicle. For simulated
vehicles with ``mocap.simulate.enabled`` it also publishes the simulator's
true poses (:class:`TruthFeed`) and, with ``spawn``, starts the simulated
mocap system (``python -m mocap.simulated``) as a separate process, so the
poses the mission flies on have crossed Zenoh between processes.
"""

from __future__ import annotations

import asyncio
import logging
import subprocess
import sys
import time
from collections.abc import Sequence

import numpy as np

from drivers.base import Driver
from drivers.state import Pose
from gcs.config.models import MissionConfig, ZenohConfig
from sim.clock import Clock

log = logging.getLogger(__name__)

FIRST_POSE_POLL_S = 0.05


class MocapUnavailable(RuntimeError):
    """No mocap pose arrived for some vehicles before the timeout."""


def zenoh_settings(config: ZenohConfig, adminspace: bool = False):
    """The mission's Zenoh section as the transport's settings (the same fields)."""
    from mocap.transport import ZenohSettings

    fields = config.model_dump()
    return ZenohSettings(**{**fields, "listen": tuple(fields["listen"]), "connect": tuple(fields["connect"])}, adminspace=adminspace)


def body_map(config: MissionConfig) -> dict[str, str]:
    """Rigid-body name -> vehicle id (a vehicle's own id when it names no body)."""
    return {vehicle.mocap_body or vehicle.id: vehicle.id for vehicle in config.vehicles}


class TruthFeed:
    """Publishes the simulated world's true poses, one frame per telemetry tick."""

    def __init__(self, world, session, bodies: dict[str, str], rate_hz: float) -> None:
        from mocap.simulated import TRUTH_PREFIX
        from mocap.transport import PosePublisher

        self._world = world
        self._publisher = PosePublisher(session, TRUTH_PREFIX, source="sim")
        vehicle_to_body = {vehicle_id: body for body, vehicle_id in bodies.items()}
        self._bodies = [vehicle_to_body.get(vehicle_id) for vehicle_id in world.vehicle_ids]
        self._subscription = world.add_telemetry_listener(self._on_frame, rate_hz=rate_hz)

    def _on_frame(self, frame) -> None:
        from mocap.schema import MocapPose, encode_pose

        stamp_ns = time.time_ns()
        positions = self._world.positions_m
        records = [
            encode_pose(MocapPose(body, stamp_ns, tuple(float(value) for value in positions[index])))
            for index, body in enumerate(self._bodies)
            if body is not None
        ]
        if records:
            self._publisher.publish_frame(records)

    def close(self) -> None:
        self._subscription.cancel()
        self._publisher.close()


class MocapPoses:
    """The mission's mocap hub, its Zenoh link and, in simulation, the truth feed and mocap process."""

    def __init__(self, config: MissionConfig, clock: Clock, seed: int) -> None:
        from mocap.hub import MocapHub
        from mocap.service import MocapLink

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
        self._forward_tasks: set[asyncio.Task] = set()

    async def start(self, world, drivers: Sequence[Driver]) -> None:
        """Open the link (and the simulation's feed and process); wait for a pose of every vehicle."""
        mocap = self.config.mocap
        self.link.open(asyncio.get_running_loop())
        if mocap.simulate.enabled:
            if world is None:
                raise MocapUnavailable("mocap.simulate needs simulated vehicles (driver: sim)")
            self._truth = TruthFeed(world, self.link.session, body_map(self.config), mocap.simulate.rate_hz)
            if mocap.simulate.spawn:
                self._process = self._spawn_simulated_mocap()
        if mocap.forward_to_vehicles:
            self._forward_to(drivers)
        await self._wait_for_first_poses(mocap.first_pose_timeout_s)

    def _spawn_simulated_mocap(self) -> subprocess.Popen:
        endpoints = [endpoint for endpoint in self.link.endpoints() if endpoint.startswith("tcp/127.0.0.1:")]
        if not endpoints:
            raise MocapUnavailable("the GCS's Zenoh session listens on no tcp/127.0.0.1 endpoint for the simulated mocap process")
        simulate = self.config.mocap.simulate
        command = [
            sys.executable, "-m", "mocap.simulated",
            "--connect", endpoints[0],
            "--rate-hz", str(simulate.rate_hz),
            "--noise-m", str(simulate.noise_m),
            "--latency-ms", str(simulate.latency_ms),
            "--dropout", str(simulate.dropout),
            "--seed", str(self._seed),
            "--prefix", self.config.mocap.prefix,
        ]  # fmt: skip
        log.info("starting the simulated mocap system: %s", " ".join(command))
        return subprocess.Popen(command, stdin=subprocess.DEVNULL)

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
            missing = [vehicle_id for vehicle_id, known in zip(vehicle_ids, np.all(np.isfinite(positions), axis=-1)) if not known]
            if not missing:
                return
            if self.clock.now_s() >= deadline_s:
                raise MocapUnavailable(f"no mocap pose within {timeout_s:g} s for: {', '.join(missing)}")
            if self._process is not None and self._process.poll() is not None:
                raise MocapUnavailable(f"the simulated mocap process exited with code {self._process.returncode}")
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
        self.link.close()
