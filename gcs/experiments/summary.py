"""Per-cell summaries of the paper study (means with 95 % intervals) and the paper's Table I."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any

import numpy as np

from gcs.experiments.batch import BatchResult
from gcs.experiments.study import Cell
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import NOT_FOUND

Z_95 = 1.959963984540054

PAPER_COLUMNS = {
    AlgorithmName.PSO: "pso",
    AlgorithmName.PSO_CA: "pso_ca",
    AlgorithmName.FFPSO_LIN: "ffpso_lin",
    AlgorithmName.FFPSO_GRAV: "ffpso_grav",
}
PAPER_LIN_SPEEDUP = 1.42


def paper_table1() -> dict[tuple[AlgorithmName, int], float]:
    """The paper's Table I (mean crashes per run), shipped with the package."""
    text = resources.files("gcs.experiments").joinpath("data/paper_table1_mean_crashes.csv").read_text()
    table: dict[tuple[AlgorithmName, int], float] = {}
    for row in csv.DictReader(text.splitlines()):
        for algorithm, column in PAPER_COLUMNS.items():
            table[(algorithm, int(row["swarm_size"]))] = float(row[column])
    return table


def mean_interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and its 95 % normal-approximation confidence interval."""
    values = np.asarray(values, dtype=float)
    mean = float(values.mean())
    if len(values) < 2:
        return mean, mean, mean
    half = Z_95 * float(values.std(ddof=1)) / math.sqrt(len(values))
    return mean, mean - half, mean + half


def wilson_interval(successes: int, trials: int) -> tuple[float, float]:
    """95 % Wilson score interval of a proportion."""
    if trials == 0:
        return 0.0, 1.0
    p = successes / trials
    denominator = 1 + Z_95**2 / trials
    centre = (p + Z_95**2 / (2 * trials)) / denominator
    half = Z_95 * math.sqrt(p * (1 - p) / trials + Z_95**2 / (4 * trials**2)) / denominator
    return max(0.0, centre - half), min(1.0, centre + half)


@dataclass(frozen=True)
class CellSummary:
    algorithm: str
    swarm_size: int
    runs: int
    mean_crashes: float
    crashes_ci95: tuple[float, float]
    mean_steps: float
    steps_ci95: tuple[float, float]
    success_rate: float
    success_ci95: tuple[float, float]
    mean_steps_when_found: float | None
    mean_min_separation_m: float
    paper_mean_crashes: float | None
    found_first_rate: float = float("nan")  # fraction of runs that found the first goal
    wall_crash_share: float | None = None  # fraction of crashes with a vehicle at a wall (None: no crash)
    stranded_runs: int = 0  # runs that ended unfinished with the whole swarm on one face of the box
    stranded_crashes: int = 0  # crashes in those runs
    failed_runs: int = 0  # runs that did not find every goal
    obstacle_entries: int | None = None  # with obstacles: bodies that touched an obstacle, over every run
    obstacle_would_enter: int | None = None  # with obstacles: vehicle-steps the algorithm's command flew into an obstacle's zone

    def to_record(self) -> dict[str, Any]:
        return {key: (list(value) if isinstance(value, tuple) else value) for key, value in self.__dict__.items()}


def summarise(cell: Cell, result: BatchResult, paper: dict[tuple[AlgorithmName, int], float] | None = None) -> CellSummary:
    max_steps = cell.protocol.max_steps
    crashes, crash_low, crash_high = mean_interval(result.crashes)
    steps, steps_low, steps_high = mean_interval(result.steps_to_all(max_steps))
    found = result.found_all
    success_low, success_high = wilson_interval(int(found.sum()), result.runs)
    return CellSummary(
        algorithm=cell.algorithm.value,
        swarm_size=cell.swarm_size,
        runs=result.runs,
        mean_crashes=crashes,
        crashes_ci95=(max(0.0, crash_low), crash_high),
        mean_steps=steps,
        steps_ci95=(steps_low, steps_high),
        success_rate=float(found.mean()),
        success_ci95=(success_low, success_high),
        mean_steps_when_found=float(result.steps_to_goal[found, -1].mean()) if found.any() else None,
        mean_min_separation_m=float(result.min_separation_m.mean()),
        paper_mean_crashes=(paper or {}).get((cell.algorithm, cell.swarm_size)),
        found_first_rate=float(np.mean(result.steps_to_goal[:, 0] != NOT_FOUND)),
        wall_crash_share=_wall_share(result),
        stranded_runs=int(result.stranded.sum()) if result.stranded is not None else 0,
        stranded_crashes=int(result.crashes[result.stranded].sum()) if result.stranded is not None else 0,
        failed_runs=int((~found).sum()),
        obstacle_entries=int(result.obstacle_entries.sum()) if result.obstacle_entries is not None else None,
        obstacle_would_enter=int(result.obstacle_would_enter.sum()) if result.obstacle_would_enter is not None else None,
    )


def _wall_share(result: BatchResult) -> float | None:
    total = int(result.crashes.sum())
    if result.wall_crashes is None or total == 0:
        return None
    return float(result.wall_crashes.sum()) / total
