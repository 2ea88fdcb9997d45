"""Outputs of the paper study: per-run CSV, summary JSON, Table I, Fig. 4 and REPORT.md."""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from gcs.experiments.batch import BatchResult
from gcs.experiments.protocol import StudyProtocol
from gcs.experiments.study import Cell
from gcs.swarm.params import AlgorithmName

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
        crashes_ci95=(crash_low, crash_high),
        mean_steps=steps,
        steps_ci95=(steps_low, steps_high),
        success_rate=float(found.mean()),
        success_ci95=(success_low, success_high),
        mean_steps_when_found=float(result.steps_to_goal[found, -1].mean()) if found.any() else None,
        mean_min_separation_m=float(result.min_separation_m.mean()),
        paper_mean_crashes=(paper or {}).get((cell.algorithm, cell.swarm_size)),
    )


def write_runs_csv(path: Path, results: Sequence[tuple[Cell, BatchResult]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["algorithm", "swarm_size", "run", "cell_seed", "steps_goal_1", "steps_both_goals", "found_both", "crashes", "min_separation_m", "steps_run"])
        for cell, result in results:
            rows = zip(
                range(result.runs),
                result.steps_to_goal[:, 0],
                result.steps_to_goal[:, -1],
                result.found_all,
                result.crashes,
                result.min_separation_m,
                result.steps_run,
            )
            for run, goal_1, both, found, crashes, separation, steps_run in rows:
                writer.writerow([cell.algorithm.value, cell.swarm_size, run, cell.seed, goal_1, both if found else -1, int(found), crashes, f"{separation:.4f}", steps_run])


def table1_markdown(summaries: Sequence[CellSummary]) -> str:
    """Table I: mean crashes per run, ours beside the paper's."""
    algorithms = [algorithm for algorithm in AlgorithmName if any(s.algorithm == algorithm.value for s in summaries)]
    sizes = sorted({summary.swarm_size for summary in summaries})
    by_key = {(summary.algorithm, summary.swarm_size): summary for summary in summaries}
    header = "| drones | " + " | ".join(f"{algorithm.value.upper()} ours (paper)" for algorithm in algorithms) + " |"
    lines = [header, "|---:|" + "---:|" * len(algorithms)]
    for size in sizes:
        cells = []
        for algorithm in algorithms:
            summary = by_key.get((algorithm.value, size))
            if summary is None:
                cells.append("")
                continue
            paper = "n/a" if summary.paper_mean_crashes is None else f"{summary.paper_mean_crashes:g}"
            cells.append(f"{summary.mean_crashes:.3f} ({paper})")
        lines.append(f"| {size} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def plot_fig4(path: Path, summaries: Sequence[CellSummary]) -> None:
    """Fig. 4: mean steps to find both goals vs swarm size, with 95 % bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    for algorithm in AlgorithmName:
        rows = sorted((s for s in summaries if s.algorithm == algorithm.value), key=lambda s: s.swarm_size)
        if not rows:
            continue
        sizes = [row.swarm_size for row in rows]
        axes.plot(sizes, [row.mean_steps for row in rows], marker="o", label=algorithm.value.upper())
        axes.fill_between(sizes, [row.steps_ci95[0] for row in rows], [row.steps_ci95[1] for row in rows], alpha=0.2)
    axes.set_xlabel("number of drones")
    axes.set_ylabel("mean steps to find both goals")
    axes.set_title("Steps to find both goals (failures count as the step limit)")
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def write_outputs(out_dir: Path, protocol: StudyProtocol, results: Sequence[tuple[Cell, BatchResult]], elapsed_s: float) -> list[CellSummary]:
    """Write every output file of a study into ``out_dir``; return the summaries."""
    from gcs.experiments.claims import report_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    paper = paper_table1()
    summaries = [summarise(cell, result, paper) for cell, result in results]
    write_runs_csv(out_dir / "runs.csv", results)
    (out_dir / "summary.json").write_text(json.dumps([summary.to_record() for summary in summaries], indent=2) + "\n")
    (out_dir / "table1.md").write_text(table1_markdown(summaries))
    plot_fig4(out_dir / "fig4.png", summaries)
    (out_dir / "REPORT.md").write_text(report_markdown(protocol, summaries, elapsed_s))
    return summaries
