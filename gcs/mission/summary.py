"""The run summary printed at the end of a mission and written to its log."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from gcs.mission.timing import TickStats
from gcs.outcome import Outcome
from gcs.safety.rules import Rule


@dataclass(frozen=True)
class RunSummary:
    """What a mission achieved and how safely.

    ``crashes`` counts contact onsets between vehicles (simulated ground
    truth); it is ``None`` when no vehicle is simulated, since a real swarm
    has no ground truth to count them from.
    """

    mission: str
    algorithm: str
    vehicles: int
    outcome: Outcome
    steps: int
    mission_time_s: float
    goals_total: int
    steps_to_goal: list[int]
    crashes: int | None
    min_separation_m: float
    interventions_by_rule: dict[Rule, int]
    events_by_kind: dict[str, int]
    tick: TickStats
    log_path: str | None = None
    notes: list[str] = field(default_factory=list)
    mocap: dict[str, Any] | None = None
    link_counters: dict[str, dict[str, int]] = field(default_factory=dict)  # vehicle -> counter -> count
    preflight: dict[str, Any] | None = None
    hand_overs: list[dict[str, Any]] = field(default_factory=list)  # each: from_vehicle, to_vehicle, cause, time_s

    @property
    def goals_found(self) -> int:
        return len(self.steps_to_goal)

    def to_record(self) -> dict[str, Any]:
        record = asdict(self)
        record["outcome"] = self.outcome.value
        record["interventions_by_rule"] = {rule.value: count for rule, count in self.interventions_by_rule.items()}
        record["goals_found"] = self.goals_found
        return record

    def format(self) -> str:
        """A human-readable block for the terminal."""
        goals = ", ".join(f"goal {index + 1} at step {step}" for index, step in enumerate(self.steps_to_goal)) or "none"
        interventions = ", ".join(f"{rule} {count}" for rule, count in sorted(self.interventions_by_rule.items())) or "none"
        crashes = "n/a (no ground truth)" if self.crashes is None else str(self.crashes)
        lines = [
            f"mission      {self.mission} ({self.algorithm}, {self.vehicles} vehicles)",
            f"outcome      {self.outcome.value} after {self.steps} steps, {self.mission_time_s:.1f} s of mission time",
            f"goals found  {self.goals_found}/{self.goals_total}: {goals}",
            f"crashes      {crashes}",
            f"min sep.     {self.min_separation_m:.3f} m"
            if math.isfinite(self.min_separation_m)
            else "min sep.     n/a (never two vehicles in the air)",
            f"safety       {interventions}",
            (
                f"tick time    mean {self.tick.mean_ms:.2f} ms, p50 {self.tick.p50_ms:.2f}, p95 {self.tick.p95_ms:.2f}, "
                f"p99 {self.tick.p99_ms:.2f}, max {self.tick.max_ms:.2f} ms; {self.tick.overruns} of {self.tick.ticks} ticks overran"
            ),
        ]
        if self.tick.late_ticks:
            skipped = f", {self.tick.skipped_ticks} skipped after a stall" if self.tick.skipped_ticks else ""
            lines.append(f"real time    {self.tick.late_ticks} ticks late{skipped}, at most {self.tick.max_lag_ms:.1f} ms behind schedule")
        if self.link_counters:
            totals: dict[str, int] = {}
            for counts in self.link_counters.values():
                for counter, count in counts.items():
                    totals[counter] = totals.get(counter, 0) + count
            per_vehicle = "; ".join(
                f"{vehicle} " + ", ".join(f"{counter} {count}" for counter, count in sorted(counts.items()) if count)
                for vehicle, counts in sorted(self.link_counters.items())
            )
            lines.append(f"link errors  {', '.join(f'{counter} {count}' for counter, count in sorted(totals.items()))} ({per_vehicle})")
        if self.mocap is not None:
            rejected = ", ".join(f"{reason} {count}" for reason, count in sorted(self.mocap["rejected"].items()) if count) or "none"
            lines.append(f"mocap        {self.mocap['accepted']} of {self.mocap['received']} poses accepted; rejected: {rejected}")
        if self.hand_overs:
            done = ", ".join(
                f"{item['from_vehicle']} -> {item['to_vehicle']} ({item['cause']}, {item['time_s']:.1f} s)" for item in self.hand_overs
            )
            lines.append(f"hand-overs   {len(self.hand_overs)}: {done}")
        if self.log_path:
            lines.append(f"flight log   {self.log_path}")
        lines.extend(f"note         {note}" for note in self.notes)
        return "\n".join(lines)
