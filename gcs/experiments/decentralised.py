"""Centralised against decentralised FFPSO in the batched simulator, under message loss and latency.

The same runs (same seeds, so the same start positions, goals and algorithm
draws) fly, under each network condition, once centralised with the loss and
latency on every vehicle's link to the GCS (:class:`CentralOverNetwork`) and
once with the decentralised model (:class:`gcs.swarm.decentral.DecentralSwarm`),
both through :class:`gcs.experiments.batch.Steering`: every agent steers on
its own view of the global best, spread by gossip, and a force field from the
neighbours it heard. With no loss and no latency both are exactly the
centralised update.

Traffic is counted from the model and sized with the real encoder
(:data:`gcs.agent.messages.SIZES_BYTES`): each agent publishes one state
message per step, which a peer-to-peer Zenoh mesh puts on the wire once per
other agent; the decentralised mode also keeps the GCS hop (a tick and a
setpoint per vehicle per step), the centralised one its own (a pose in and
a setpoint out per vehicle per step, sized here as the tick and setpoint
are, for a like-for-like count).
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.agent.messages import SIZES_BYTES, MessageKind
from gcs.config.models import AlgorithmMode
from gcs.experiments.batch import BatchResult, run_batch
from gcs.experiments.protocol import StudyProtocol
from gcs.swarm.decentral import DecentralSwarm, NetworkCounters
from gcs.swarm.fields import close_pairs
from gcs.swarm.network import NetworkModel, Staleness
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import SwarmSearch
from gcs.swarm.update import next_velocity

CENTRALISED = AlgorithmMode.CENTRALISED
DECENTRALISED = AlgorithmMode.DECENTRALISED


class DecentralSteering:
    """The decentralised model as a batch's :class:`~gcs.experiments.batch.Steering`."""

    def __init__(self, swarm: DecentralSwarm) -> None:
        self.swarm = swarm

    def steer(self, step: int, search: SwarmSearch, position_m: np.ndarray, memory_mps: np.ndarray) -> np.ndarray:
        bests = search.bests
        if bests is None:
            raise RuntimeError("steer() needs the search to have observed the step")
        return self.swarm.velocities(
            step, position_m, memory_mps, bests.personal_fitness, bests.personal_position_m, search.goal_index, search.rng
        )

    def select(self, runs: np.ndarray) -> None:
        self.swarm.select(runs)


@dataclass(frozen=True)
class Condition:
    """One network condition of the study (loss probability, latency)."""

    loss: float
    latency_ms: float

    @property
    def label(self) -> str:
        return f"loss {self.loss:.0%}, latency {self.latency_ms:g} ms"


@dataclass(frozen=True)
class Row:
    """One line of the tables: a mode under a network condition."""

    mode: AlgorithmMode
    condition: Condition
    runs: int
    success_rate: float
    search_time_s: float  # mean over runs; a run that did not find both goals counts as the step limit
    crashes_per_run: float
    min_separation_m: float
    sent_per_vehicle_s: float
    received_per_vehicle_s: float
    wire_bytes_per_vehicle_s: float
    max_staleness_s: float
    mean_staleness_s: float

    def to_record(self) -> dict[str, Any]:
        record = dict(self.__dict__)
        record["mode"] = self.mode.value
        record["condition"] = {"loss": self.condition.loss, "latency_ms": self.condition.latency_ms}
        return record


@dataclass(frozen=True)
class StudySettings:
    algorithm: AlgorithmName = AlgorithmName.FFPSO_GRAV
    swarm_size: int = 5
    runs: int = 100
    seed: int = 1
    comm_radius_m: float = math.inf
    staleness_s: float = 1.0
    partitions: tuple[tuple[int, ...], ...] = ()  # groups of agent indices that cannot hear the others


def gcs_hop_bytes_per_step() -> int:
    """One vehicle's GCS traffic per step: a tick (pose in) and a setpoint (velocity out)."""
    return SIZES_BYTES[MessageKind.TICK] + SIZES_BYTES[MessageKind.SETPOINT]


class CentralOverNetwork:
    """The centralised update with the same loss and latency on each vehicle's link to the GCS.

    Each step every vehicle sends its pose and the GCS sends it a setpoint;
    each message is delayed by the latency (whole steps) and lost with the
    loss probability. The GCS steers on the last pose it has of each vehicle
    (so its force field and its ``x_i`` are stale), and a vehicle flies the
    last setpoint it received (a lost one leaves it on its previous command).
    The bests are the search's own: the fitness readings are taken to reach
    the GCS at once, which favours this side. With no loss and no latency it
    is the plain centralised update.
    """

    def __init__(self, algorithm: AlgorithmName, network: NetworkModel, protocol: StudyProtocol, rng: np.random.Generator) -> None:
        self.algorithm = algorithm
        self.params = protocol.algorithm_params
        self.network = network
        self.dt_s = protocol.dt_s
        self.delay_steps = network.delay_steps(protocol.dt_s)
        self.rng = rng
        self.watch_radius_m = self.params.safety_distance_m
        self.counters = NetworkCounters()
        self._poses: deque[np.ndarray] = deque(maxlen=self.delay_steps + 1)
        self._commands: deque[np.ndarray] = deque(maxlen=self.delay_steps + 1)
        self._known: np.ndarray | None = None  # (R, N, 3): the GCS's last pose of each vehicle
        self._pose_time: np.ndarray | None = None  # (R, N): when that pose was sent
        self._flown: np.ndarray | None = None  # (R, N, 3): the last setpoint each vehicle received

    def _delivered(self, line: deque[np.ndarray], shape: tuple[int, int]) -> tuple[np.ndarray | None, np.ndarray]:
        """The message of ``delay_steps`` ago, and who got it (every vehicle's link on its own)."""
        if len(line) <= self.delay_steps:
            return None, np.zeros(shape, dtype=bool)
        got = np.ones(shape, dtype=bool) if self.network.loss == 0.0 else self.rng.random(shape) >= self.network.loss
        self.counters.delivered += int(got.sum())
        return line[0], got

    def steer(self, step: int, search: SwarmSearch, position_m: np.ndarray, memory_mps: np.ndarray) -> np.ndarray:
        bests = search.bests
        if bests is None:
            raise RuntimeError("steer() needs the search to have observed the step")
        runs, agents = position_m.shape[:2]
        if self._known is None or self._pose_time is None or self._flown is None:
            self._known, self._pose_time, self._flown = position_m.copy(), np.zeros((runs, agents)), np.array(memory_mps, dtype=float)
        self.counters.agent_steps += runs * agents
        self.counters.sent += 2 * runs * agents  # a pose up and a setpoint down
        self._poses.append(np.array(position_m, dtype=float))
        pose, got = self._delivered(self._poses, (runs, agents))
        if pose is not None:
            self._known = np.where(got[..., None], pose, self._known)
            self._pose_time = np.where(got, (step - self.delay_steps) * self.dt_s, self._pose_time)
        self.counters.add_staleness(Staleness.of(step * self.dt_s - self._pose_time, np.ones((runs, agents), dtype=bool), math.inf))
        pairs = close_pairs(self._known, self.watch_radius_m)
        command = next_velocity(
            self.algorithm, memory_mps, self._known, bests.personal_position_m, bests.global_position_m, self.params, search.rng, pairs
        )
        self._commands.append(command)
        setpoint, got = self._delivered(self._commands, (runs, agents))
        if setpoint is not None:
            self._flown = np.where(got[..., None], setpoint, self._flown)
        return self._flown.copy()

    def select(self, runs: np.ndarray) -> None:
        if self._known is None or self._pose_time is None or self._flown is None:
            return
        self._known, self._pose_time, self._flown = self._known[runs], self._pose_time[runs], self._flown[runs]
        self._poses = deque((pose[runs] for pose in self._poses), maxlen=self._poses.maxlen)
        self._commands = deque((command[runs] for command in self._commands), maxlen=self._commands.maxlen)


def _row(mode: AlgorithmMode, condition: Condition, result: BatchResult, protocol: StudyProtocol, counters: NetworkCounters) -> Row:
    time_s = float(np.mean(result.steps_to_all(protocol.max_steps))) / protocol.rate_hz
    gcs_bytes_s = gcs_hop_bytes_per_step() * protocol.rate_hz
    per_step = protocol.rate_hz / max(counters.agent_steps, 1)
    sent, received = counters.sent * per_step, counters.delivered * per_step
    if mode == CENTRALISED:
        wire = gcs_bytes_s
    else:
        copies = result.swarm_size - 1  # a peer mesh puts each state message on the wire once per other agent
        wire = sent * copies * SIZES_BYTES[MessageKind.STATE] + gcs_bytes_s
    return Row(
        mode, condition, result.runs, float(np.mean(result.found_all)), time_s, float(np.mean(result.crashes)),
        float(np.min(result.min_separation_m)), sent, received, wire, counters.max_staleness_s, counters.mean_staleness_s,
    )  # fmt: skip


def run_study(protocol: StudyProtocol, settings: StudySettings, conditions: Sequence[Condition]) -> list[Row]:
    """For each condition a centralised and a decentralised row, on the same runs."""
    rows = []
    for number, condition in enumerate(conditions):
        latency_s = condition.latency_ms / 1000.0
        link = NetworkModel(loss=condition.loss, latency_s=latency_s)
        central = CentralOverNetwork(settings.algorithm, link, protocol, np.random.default_rng([settings.seed, number, 0]))
        result = run_batch(protocol, settings.algorithm, settings.swarm_size, settings.runs, settings.seed, steering=central)
        rows.append(_row(CENTRALISED, condition, result, protocol, central.counters))
        network = NetworkModel(
            comm_radius_m=settings.comm_radius_m,
            loss=condition.loss,
            latency_s=latency_s,
            staleness_bound_s=settings.staleness_s,
            partitions=settings.partitions,
        )
        swarm = DecentralSwarm(
            settings.algorithm, protocol.algorithm_params, network, protocol.dt_s, np.random.default_rng([settings.seed, number, 1])
        )
        result = run_batch(
            protocol, settings.algorithm, settings.swarm_size, settings.runs, settings.seed, steering=DecentralSteering(swarm)
        )
        rows.append(_row(DECENTRALISED, condition, result, protocol, swarm.counters))
    return rows


# -- the report -----------------------------------------------------------------------


def table_lines(rows: Sequence[Row]) -> list[str]:
    lines = [
        "| mode | loss | latency (ms) | success | search time (s) | crashes / run | min sep. (m) | msg/s sent / vehicle | msg/s received / vehicle | bytes/s / vehicle (wire) | staleness max / mean (s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines.extend(
        f"| {row.mode.value} | {row.condition.loss:.0%} | {row.condition.latency_ms:g} | {row.success_rate:.0%} | {row.search_time_s:.1f} | "
        f"{row.crashes_per_run:.2f} | {row.min_separation_m:.3f} | {row.sent_per_vehicle_s:.1f} | {row.received_per_vehicle_s:.1f} | "
        f"{row.wire_bytes_per_vehicle_s:,.0f} | {row.max_staleness_s:.2f} / {row.mean_staleness_s:.2f} |"
        for row in rows
    )
    return lines


def verdicts(rows: Sequence[Row]) -> list[str]:
    """Where each decentralised row wins and loses against the centralised row of the same condition, from the numbers."""
    central_of = {row.condition: row for row in rows if row.mode == CENTRALISED}
    lines = []
    for row in rows:
        central = central_of.get(row.condition)
        if row.mode != DECENTRALISED or central is None:
            continue
        better: list[str] = []
        worse: list[str] = []
        for name, mine, theirs, higher_is_better in (
            ("success", row.success_rate, central.success_rate, True),
            ("search time", row.search_time_s, central.search_time_s, False),
            ("crashes", row.crashes_per_run, central.crashes_per_run, False),
            ("min separation", row.min_separation_m, central.min_separation_m, True),
        ):
            if math.isclose(mine, theirs, rel_tol=0.02, abs_tol=1e-9):
                continue
            (better if (mine > theirs) == higher_is_better else worse).append(name)
        verdict = "as centralised" if not better and not worse else ""
        if better:
            verdict += "wins on " + ", ".join(better)
        if worse:
            verdict += ("; " if better else "") + "loses on " + ", ".join(worse)
        lines.append(f"- {row.condition.label}: {verdict} (success {row.success_rate:.0%} vs {central.success_rate:.0%}, "
                     f"search time {row.search_time_s:.1f} s vs {central.search_time_s:.1f} s).")  # fmt: skip
    return lines


def write_report(out_dir: Path, rows: Sequence[Row], protocol: StudyProtocol, settings: StudySettings, command: str) -> Path:
    """REPORT.md (the table and the verdicts) and rows.json in ``out_dir``; returns the report's path."""
    out_dir.mkdir(parents=True, exist_ok=True)
    decentral_bytes = max((row.wire_bytes_per_vehicle_s for row in rows if row.mode == DECENTRALISED), default=0.0)
    central_bytes = max((row.wire_bytes_per_vehicle_s for row in rows if row.mode == CENTRALISED), default=0.0)
    radius = "unlimited" if math.isinf(settings.comm_radius_m) else f"{settings.comm_radius_m:g} m"
    if settings.partitions:
        radius += ", partitions " + "; ".join(",".join(str(index) for index in group) for group in settings.partitions)
    lines = [
        "# Centralised and decentralised FFPSO under message loss and latency",
        "",
        f"Produced by `{command}`.",
        "",
        (
            f"{settings.runs} runs of {settings.algorithm.value} with {settings.swarm_size} vehicles, seed {settings.seed}, "
            f"in the paper's protocol ({protocol.arena_max_m[0]:g} x {protocol.arena_max_m[1]:g} x {protocol.arena_max_m[2]:g} m, "
            f"two goals, at most {protocol.max_steps} steps at {protocol.rate_hz:g} Hz, vehicle model {protocol.vehicle_model}). "
            f"The same runs (start positions, goals, random draws) fly in every row. Each condition's loss and latency act, "
            "centralised, on every vehicle's link to the GCS (its pose up, its setpoint down: the GCS steers on stale poses "
            "and a lost setpoint leaves the vehicle on its last one; the fitness readings are taken to arrive at once) and, "
            "decentralised, on the state messages between agents (each agent knows its own pose and flies its own setpoint). "
            f"Decentralised: range {radius}, neighbour data older than {settings.staleness_s:g} s dropped. Search time counts "
            "a run that did not find both goals as the step limit. Messages per vehicle: centralised, on its GCS link (pose "
            "and setpoint); decentralised, the state messages it sends and receives. Bytes on the wire per vehicle: the GCS "
            "link (a tick and a setpoint per step) plus, decentralised, each state message once per other agent (a Zenoh peer "
            "mesh), sized by the real encoder (gcs/agent/messages.py), before Zenoh's framing. Staleness: centralised, the "
            "age of the GCS's poses; decentralised, of the neighbour data used."
        ),
        "",
        *table_lines(rows),
        "",
        "## Where decentralised wins and loses",
        "",
        *verdicts(rows),
        "",
        "What the table cannot show:",
        "",
        (
            "- Decentralised wins on what happens without the GCS: the velocity loop runs on the vehicles, each agent applies "
            "the fence, downdraft and separation rules itself, and a lost agent lands only its own vehicle while the others "
            "search on (tests/mission/test_decentralised.py kills one mid-flight)."
        ),
        (
            f"- It loses on traffic: {decentral_bytes:,.0f} bytes/s per vehicle against {central_bytes:,.0f} "
            "centralised, growing with the swarm (each state message goes to every other agent in a full mesh), and on the "
            "GCS's view: it no longer knows each agent's global best, only what the agents report."
        ),
        (
            "- Latency costs whole steps (the latency rounded up to the control period) in both modes, but not the same ones: "
            "centralised, every pose the GCS steers on and every setpoint it sends is that old, so the force field acts on "
            "where the vehicles were and they fly late commands; decentralised, only the neighbours' data is old, and each "
            "agent steers on its own current position at once. A lost setpoint leaves a centralised vehicle on its last "
            "command; a lost state message costs an agent one neighbour's update."
        ),
        "",
    ]
    report = out_dir / "REPORT.md"
    report.write_text("\n".join(lines), encoding="utf-8")
    (out_dir / "rows.json").write_text(json.dumps([row.to_record() for row in rows], indent=2, allow_nan=False), encoding="utf-8")
    return report


def conditions_of(losses: Sequence[float], latencies_ms: Sequence[float]) -> list[Condition]:
    """Every (loss, latency) pair, loss major."""
    return [Condition(loss, latency) for loss in losses for latency in latencies_ms]
