"""Centralised against decentralised FFPSO in the batched simulator, under message loss and latency.

The same runs (same seeds, so the same start positions, goals and algorithm
draws) fly once with the centralised update and once per network condition
with the decentralised model (:class:`gcs.swarm.decentral.DecentralSwarm`,
through :class:`gcs.experiments.batch.Steering`): every agent steers on its
own view of the global best, spread by gossip, and a force field from the
neighbours it heard. The centralised runs assume what the GCS assumes: every
position known at once; loss and latency apply to the agents' network only.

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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.agent.messages import SIZES_BYTES, MessageKind
from gcs.experiments.batch import BatchResult, run_batch
from gcs.experiments.protocol import StudyProtocol
from gcs.swarm.decentral import DecentralSwarm, NetworkCounters
from gcs.swarm.network import NetworkModel
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import SwarmSearch

CENTRALISED = "centralised"
DECENTRALISED = "decentralised"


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
    """One line of the tables: a mode under a condition (the centralised row has none)."""

    mode: str
    condition: Condition | None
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
        record["condition"] = None if self.condition is None else {"loss": self.condition.loss, "latency_ms": self.condition.latency_ms}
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


def _row(mode: str, condition: Condition | None, result: BatchResult, protocol: StudyProtocol, counters: NetworkCounters | None) -> Row:
    time_s = float(np.mean(result.steps_to_all(protocol.max_steps))) / protocol.rate_hz
    gcs_bytes_s = gcs_hop_bytes_per_step() * protocol.rate_hz
    if counters is None or counters.agent_steps == 0:
        sent = received = 0.0
        wire = gcs_bytes_s
        max_staleness = mean_staleness = 0.0
    else:
        per_step = protocol.rate_hz / counters.agent_steps
        sent = counters.sent * per_step
        received = counters.delivered * per_step
        copies = result.swarm_size - 1  # a peer mesh puts each state message on the wire once per other agent
        wire = sent * copies * SIZES_BYTES[MessageKind.STATE] + gcs_bytes_s
        max_staleness, mean_staleness = counters.max_staleness_s, counters.mean_staleness_s
    return Row(
        mode, condition, result.runs, float(np.mean(result.found_all)), time_s, float(np.mean(result.crashes)),
        float(np.min(result.min_separation_m)), sent, received, wire, max_staleness, mean_staleness,
    )  # fmt: skip


def run_study(protocol: StudyProtocol, settings: StudySettings, conditions: Sequence[Condition]) -> list[Row]:
    """The centralised row, then one decentralised row per condition, on the same runs."""
    central = run_batch(protocol, settings.algorithm, settings.swarm_size, settings.runs, settings.seed)
    rows = [_row(CENTRALISED, None, central, protocol, None)]
    for number, condition in enumerate(conditions):
        network = NetworkModel(
            comm_radius_m=settings.comm_radius_m,
            loss=condition.loss,
            latency_s=condition.latency_ms / 1000.0,
            staleness_bound_s=settings.staleness_s,
            partitions=settings.partitions,
        )
        swarm = DecentralSwarm(
            settings.algorithm, protocol.algorithm_params, network, protocol.dt_s, np.random.default_rng([settings.seed, number])
        )
        result = run_batch(
            protocol, settings.algorithm, settings.swarm_size, settings.runs, settings.seed, steering=DecentralSteering(swarm)
        )
        rows.append(_row(DECENTRALISED, condition, result, protocol, swarm.counters))
    return rows


# -- the report -----------------------------------------------------------------------


def table_lines(rows: Sequence[Row]) -> list[str]:
    lines = [
        "| mode | loss | latency (ms) | success | search time (s) | crashes / run | min sep. (m) | agent msg/s sent / vehicle | agent msg/s received / vehicle | bytes/s / vehicle (wire) | staleness max / mean (s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        loss = "-" if row.condition is None else f"{row.condition.loss:.0%}"
        latency = "-" if row.condition is None else f"{row.condition.latency_ms:g}"
        lines.append(
            f"| {row.mode} | {loss} | {latency} | {row.success_rate:.0%} | {row.search_time_s:.1f} | {row.crashes_per_run:.2f} | "
            f"{row.min_separation_m:.3f} | {row.sent_per_vehicle_s:.1f} | {row.received_per_vehicle_s:.1f} | "
            f"{row.wire_bytes_per_vehicle_s:,.0f} | {row.max_staleness_s:.2f} / {row.mean_staleness_s:.2f} |"
        )
    return lines


def verdicts(rows: Sequence[Row]) -> list[str]:
    """Where the decentralised rows win and lose against the centralised one, from the numbers."""
    central = next(row for row in rows if row.mode == CENTRALISED)
    lines = []
    for row in rows:
        if row.condition is None:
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
    central = next(row for row in rows if row.mode == CENTRALISED)
    decentral = [row for row in rows if row.mode == DECENTRALISED]
    most_traffic = max((row.wire_bytes_per_vehicle_s for row in decentral), default=central.wire_bytes_per_vehicle_s)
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
            f"The same runs (start positions, goals, random draws) fly in every row. Decentralised: range {radius}, "
            f"neighbour data older than {settings.staleness_s:g} s dropped. Search time counts a run that did not find both "
            "goals as the step limit. Traffic per vehicle: state messages between agents (sent, and received after loss) and "
            "the bytes on the wire including the GCS hop (a tick and a setpoint per step), sized by the real encoder "
            "(gcs/agent/messages.py), before Zenoh's framing."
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
            f"- It loses on traffic: up to {most_traffic:,.0f} bytes/s per vehicle against {central.wire_bytes_per_vehicle_s:,.0f} "
            "centralised, growing with the swarm (each state message goes to every other agent in a full mesh), and on the "
            "GCS's view: it no longer knows each agent's global best, only what the agents report."
        ),
        (
            "- Latency costs whole steps: a view, and the positions the force field uses, are as old as the latency rounded up "
            "to the control period."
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
