"""The GCS's side of decentralised mode: one agent process per vehicle, ticked in lockstep.

:meth:`AgentFleet.start` writes the mission as JSON, opens the GCS's Zenoh
peer session on 127.0.0.1 (or through the configured router), starts one
``python -m gcs.agent`` per vehicle with the current interpreter, each
listening on its own free loopback port and connecting to the GCS and to
the agents before it (a full mesh), and waits until every agent says it is
connected. With a router, nobody listens: the GCS and every agent connect to
the router alone, as on several hosts. With ``spawn: false`` it starts none: the agents run on the
vehicles' companion computers (``python -m gcs.agent --mission FILE
--vehicle ID --router ENDPOINT``) and meet the GCS through the router.
``algorithm.decentralised.zenoh`` puts every one of these sessions behind
TLS (``tls/`` endpoints) or user/password; the agents it starts read the
mission without its secrets and the password from ``$FLYSAFE_ZENOH_PASSWORD``.

Each search tick, :meth:`AgentFleet.exchange` sends every live agent its
vehicle's pose estimate, last velocity and fitness reading, and waits (at
most ``reply_timeout_s`` of wall-clock time) for the setpoints of that step.
An agent whose process has ended, or that missed ``lost_after_ticks`` ticks
in a row, is lost: the mission lands its vehicle (:class:`gcs.events.AgentLost`)
and the others go on. Zenoh's threads only hand payloads to the loop
(``call_soon_threadsafe``); the loop never blocks on them.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import shutil
import socket
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gcs.agent.keys import ALL_SETPOINTS, check_vehicle_id, setpoint_key, tick_key
from gcs.agent.link import AgentLink, agent_password, link_scheme, peer_settings
from gcs.agent.messages import (
    NO_STEP,
    READY_STEP,
    AgentCommand,
    MessageError,
    SetpointMessage,
    TickFlags,
    TickMessage,
    answered_mask,
    decode,
)
from gcs.config.models import MissionConfig
from gcs.config.public import public_record
from mocap.cli_options import PASSWORD_ENV
from mocap.errors import MocapError
from sim.ports import free_port_range

log = logging.getLogger(__name__)

STOP_WAIT_S = 3.0
"""How long :meth:`AgentFleet.close` waits for the agents to end after the stop tick before terminating them."""


class AgentStartError(RuntimeError):
    """The agent processes did not all start and connect in time."""


@dataclass(frozen=True)
class LostAgent:
    index: int
    missed_ticks: int
    exit_code: int | None


@dataclass(frozen=True)
class Replies:
    """One tick's answers: setpoints ``(N, 3)`` (zero where none came), who answered, who asked to land, who was lost now."""

    setpoints_mps: np.ndarray
    replied: np.ndarray
    land_requested: np.ndarray
    lost: tuple[LostAgent, ...]


@dataclass
class FleetStats:
    """What the agents reported (their latest counters) and what the GCS saw."""

    ticks: int = 0
    late_replies: int = 0
    malformed: int = 0
    max_staleness_s: float = 0.0
    received: dict[int, int] = field(default_factory=dict)
    injected_drops: dict[int, int] = field(default_factory=dict)
    agent_malformed: dict[int, int] = field(default_factory=dict)

    def describe(self) -> str:
        received, drops = sum(self.received.values()), sum(self.injected_drops.values())
        return (
            f"agents: {self.ticks} ticks, {received} state messages received ({drops} dropped by the injected network), "
            f"max staleness {self.max_staleness_s:.2f} s, {self.late_replies} late replies, "
            f"{self.malformed + sum(self.agent_malformed.values())} malformed"
        )


class AgentFleet:
    """The running agents of one mission. Build with :meth:`start` on the running loop; :meth:`close` at the end."""

    def __init__(self, config: MissionConfig, loop: asyncio.AbstractEventLoop, workdir: Path) -> None:
        self.config = config
        self.settings = config.algorithm.decentralised
        self.vehicle_ids = tuple(check_vehicle_id(vehicle.id) for vehicle in config.vehicles)
        count = len(self.vehicle_ids)
        self._loop = loop
        self._workdir = workdir
        self.processes: list[subprocess.Popen[bytes]] = []
        self.link: AgentLink | None = None
        self.stats = FleetStats()
        self.lost = np.zeros(count, dtype=bool)
        self._missed = np.zeros(count, dtype=int)
        self._ready: set[int] = set()
        self._ready_event = asyncio.Event()
        self._step = -1
        self._previous_step = NO_STEP
        self._answered = answered_mask(np.zeros(count, dtype=bool))
        self._awaited = np.zeros(count, dtype=bool)
        self._replies: dict[int, SetpointMessage] = {}
        self._all_replied = asyncio.Event()
        self._land_requests = np.zeros(count, dtype=bool)
        self._closed = False

    # -- start ---------------------------------------------------------------------

    @classmethod
    async def start(cls, config: MissionConfig) -> AgentFleet:
        """Start every agent and wait until all are connected (:class:`AgentStartError` otherwise; nothing is left running)."""
        workdir = Path(tempfile.mkdtemp(prefix="flysafe-agents-"))
        fleet = cls(config, asyncio.get_running_loop(), workdir)
        try:
            await fleet._start()
            await fleet.wait_ready(fleet.settings.start_timeout_s)
        except MocapError as error:  # the GCS's Zenoh session could not be opened
            await fleet.close()
            raise AgentStartError(f"Zenoh: {error}") from error
        except BaseException:
            await fleet.close()
            raise
        return fleet

    async def _start(self) -> None:
        count = len(self.vehicle_ids)
        router = self.settings.router
        config_path = self._workdir / "mission.json"
        # no password in the file: the agents take it from their environment
        config_path.write_text(json.dumps(public_record(self.config)), encoding="utf-8")
        auth = self.settings.zenoh
        password = agent_password(auth)
        if router is None:  # peers on 127.0.0.1: the GCS and every agent listen on a free port, each agent connects to those before it
            base = free_port_range(count + 1, socket.SOCK_STREAM)
            endpoints: list[str | None] = [f"{link_scheme(auth)}/127.0.0.1:{base + offset}" for offset in range(count + 1)]
        else:  # everyone meets at the router only, as on several hosts
            endpoints = [None] * (count + 1)
        gcs_endpoint, agent_endpoints = endpoints[0], endpoints[1:]
        self.link = await asyncio.to_thread(
            AgentLink,
            peer_settings(gcs_endpoint, (), router, auth),
            [tick_key(vehicle_id) for vehicle_id in self.vehicle_ids],
            [ALL_SETPOINTS],
            self._on_payload,
        )
        if not self.settings.spawn:  # the agents run on the companion computers and meet the GCS at the router
            return
        for index, vehicle_id in enumerate(self.vehicle_ids):
            command = [sys.executable, "-m", "gcs.agent", "--config", str(config_path), "--vehicle", vehicle_id]
            if router is None:
                command += ["--listen", str(agent_endpoints[index]), "--connect", str(gcs_endpoint), "--peers", str(count)]
                command += [argument for other in agent_endpoints[:index] for argument in ("--connect", str(other))]
            else:
                command += ["--router", router]
            # a session of its own: the terminal's Ctrl-C goes to the GCS, which lands the swarm and then stops the agents
            agent = subprocess.Popen(
                command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, env=_agent_environment(password), start_new_session=True
            )
            self.processes.append(agent)

    async def wait_ready(self, timeout_s: float) -> None:
        try:
            await asyncio.wait_for(self._ready_event.wait(), timeout_s)
        except TimeoutError:
            missing = [vehicle_id for index, vehicle_id in enumerate(self.vehicle_ids) if index not in self._ready]
            # with spawn: false the agents are not ours: no processes to look at
            ended = [
                vehicle_id for vehicle_id, process in zip(self.vehicle_ids, self.processes, strict=False) if process.poll() is not None
            ]
            detail = f"; ended: {', '.join(ended)}" if ended else ""
            raise AgentStartError(
                f"agents not connected within {timeout_s:g} s: {', '.join(missing)}{detail} (algorithm.decentralised.start_timeout_s)"
            ) from None

    @property
    def land_requests(self) -> np.ndarray:
        """Per vehicle: its agent asked for a landing (its own rules, or it lost the GCS)."""
        return self._land_requests.copy()

    # -- payloads, on the loop -------------------------------------------------------

    def _on_payload(self, key: str, payload: bytes) -> None:
        """On a Zenoh thread: hand the payload to the loop."""
        with contextlib.suppress(RuntimeError):  # the loop has closed: the mission is over
            self._loop.call_soon_threadsafe(self._received, key, payload)

    def _received(self, key: str, payload: bytes) -> None:
        """One setpoint message; malformed ones, and ones on another vehicle's key, are counted and dropped."""
        try:
            message = decode(payload)
        except MessageError as error:
            self.stats.malformed += 1
            log.debug("malformed agent message dropped: %s", error)
            return
        if (
            not isinstance(message, SetpointMessage)
            or not 0 <= message.vehicle_index < len(self.vehicle_ids)
            or key != setpoint_key(self.vehicle_ids[message.vehicle_index])
        ):
            self.stats.malformed += 1
            return
        index = message.vehicle_index
        if message.step == READY_STEP:
            self._ready.add(index)
            if len(self._ready) == len(self.vehicle_ids):
                self._ready_event.set()
            return
        if message.command is AgentCommand.LAND:
            self._land_requests[index] = True
        if message.step != self._step or not self._awaited[index]:
            self.stats.late_replies += message.command is not AgentCommand.LAND
            return
        self._replies[index] = message
        self.stats.received[index] = message.received
        self.stats.injected_drops[index] = message.injected_drops
        self.stats.agent_malformed[index] = message.malformed
        self.stats.max_staleness_s = max(self.stats.max_staleness_s, message.max_staleness_s)
        if all(int(other) in self._replies for other in np.flatnonzero(self._awaited)):
            self._all_replied.set()

    # -- one tick --------------------------------------------------------------------

    async def exchange(
        self, step: int, time_s: float, goal_epoch: int, positions_m: np.ndarray, velocities_mps: np.ndarray, fitness: np.ndarray
    ) -> Replies:
        """Tick every live agent and wait (bounded) for their setpoints of ``step``."""
        if self.link is None:
            raise RuntimeError("the agent fleet is not started")
        count = len(self.vehicle_ids)
        lost_now: list[LostAgent] = []
        for index, process in enumerate(self.processes):
            code = process.poll()
            if code is not None and not self.lost[index]:
                self.lost[index] = True
                lost_now.append(LostAgent(index, int(self._missed[index]), code))
        self._step = step
        self._awaited = ~self.lost
        self._replies = {}
        self._all_replied.clear()
        self.stats.ticks += 1
        for index in np.flatnonzero(self._awaited).tolist():
            tick = TickMessage(step, time_s, goal_epoch, positions_m[index], velocities_mps[index], float(fitness[index]),
                               previous_step=self._previous_step, answered=self._answered)  # fmt: skip
            self.link.put(tick_key(self.vehicle_ids[index]), tick.encode())
        if self._awaited.any():
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._all_replied.wait(), self.settings.reply_timeout_s)
        replied = np.zeros(count, dtype=bool)
        setpoints = np.zeros((count, 3))
        for index, message in self._replies.items():
            replied[index] = True
            setpoints[index] = message.velocity_mps
        self._missed = np.where(replied, 0, self._missed + self._awaited)
        self._previous_step, self._answered = step, answered_mask(replied)
        for index in np.flatnonzero(self._awaited & (self._missed >= self.settings.lost_after_ticks)).tolist():
            self.lost[index] = True
            lost_now.append(LostAgent(index, int(self._missed[index]), self.processes[index].poll()))
        self._awaited = np.zeros(count, dtype=bool)
        return Replies(setpoints, replied, self._land_requests.copy(), tuple(lost_now))

    # -- end ---------------------------------------------------------------------------

    async def close(self) -> None:
        """Tell every agent to stop, wait for them (bounded), terminate what remains, close the session."""
        if self._closed:
            return
        self._closed = True
        if self.link is not None:
            stop = TickMessage(0, 0.0, 0, np.zeros(3), np.zeros(3), -np.inf, TickFlags.STOP).encode()
            for vehicle_id in self.vehicle_ids:
                self.link.put(tick_key(vehicle_id), stop)
        for index, process in enumerate(self.processes):
            if index not in self._ready and process.poll() is None:  # not listening yet: it cannot hear the stop tick
                process.terminate()
        await asyncio.gather(*(asyncio.to_thread(_end, process) for process in self.processes))
        if self.link is not None:
            await asyncio.to_thread(self.link.close)
        shutil.rmtree(self._workdir, ignore_errors=True)


def _agent_environment(password: str | None) -> dict[str, str]:
    """This environment, with the folder this ``gcs`` package was imported from first on the path (the agents run the
    same code) and the agents' Zenoh password, if any, in ``$FLYSAFE_ZENOH_PASSWORD`` (never on a command line)."""
    source = str(Path(__file__).resolve().parents[2])
    path = os.environ.get("PYTHONPATH", "")
    environment = {**os.environ, "PYTHONPATH": source + (os.pathsep + path if path else "")}
    if password is not None:
        environment[PASSWORD_ENV] = password
    return environment


def _end(process: subprocess.Popen[bytes]) -> None:
    """Wait for one agent process we started to end; terminate it (then kill it) if it does not."""
    try:
        process.wait(STOP_WAIT_S)
        return
    except subprocess.TimeoutExpired:
        process.terminate()
    try:
        process.wait(STOP_WAIT_S)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
