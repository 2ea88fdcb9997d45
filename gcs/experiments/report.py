"""Outputs of the paper study: per-run CSV, summary JSON, Table I, Fig. 4 and REPORT.md.

Every sentence of REPORT.md that states a result is built from the
summaries; the fixed sentences describe the protocol or the equations only.
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.experiments.batch import BatchResult
from gcs.experiments.claims import (
    TABLE_FACTOR,
    Claim,
    Verdict,
    by_algorithm,
    check_claims,
    lin_speedup,
    lin_table_factors,
)
from gcs.experiments.protocol import DEFAULT_READING, READING_NOTES, StudyProtocol, WallRule
from gcs.experiments.study import Cell
from gcs.experiments.summary import CellSummary, paper_table1
from gcs.experiments.variants import VariantResult
from gcs.swarm.params import AlgorithmName

WALL_NOTES = {
    WallRule.REFLECT: "the command with the component that pointed through the wall reversed",
    WallRule.STOP: "the command with the component that pointed through the wall dropped",
    WallRule.COMMAND: "the command as given, pushing into the wall again",
}

SHORT = {
    AlgorithmName.PSO: "PSO",
    AlgorithmName.PSO_CA: "PSO-CA",
    AlgorithmName.FFPSO_LIN: "FFPSO-LIN",
    AlgorithmName.FFPSO_GRAV: "FFPSO-GRAV",
}


@dataclass(frozen=True)
class RunFacts:
    """How the study was run, for the report's first lines."""

    elapsed_s: float
    workers: int
    load_average: float | None = None  # 1-minute load average when the study started


def write_runs_csv(path: Path, results: Sequence[tuple[Cell, BatchResult]]) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(
            [
                "algorithm",
                "swarm_size",
                "run",
                "cell_seed",
                "steps_goal_1",
                "steps_both_goals",
                "found_both",
                "crashes",
                "min_separation_m",
                "steps_run",
            ]
        )
        for cell, result in results:
            rows = zip(
                range(result.runs),
                result.steps_to_goal[:, 0],
                result.steps_to_goal[:, -1],
                result.found_all,
                result.crashes,
                result.min_separation_m,
                result.steps_run,
                strict=True,
            )
            for run, goal_1, both, found, crashes, separation, steps_run in rows:
                writer.writerow(
                    [
                        cell.algorithm.value,
                        cell.swarm_size,
                        run,
                        cell.seed,
                        goal_1,
                        both if found else -1,
                        int(found),
                        crashes,
                        f"{separation:.4f}",
                        steps_run,
                    ]
                )


def _algorithms(summaries: Sequence[CellSummary]) -> list[AlgorithmName]:
    return [algorithm for algorithm in AlgorithmName if any(s.algorithm == algorithm.value for s in summaries)]


def _sizes(summaries: Sequence[CellSummary]) -> list[int]:
    return sorted({summary.swarm_size for summary in summaries})


def _size_table(summaries: Sequence[CellSummary], heading: str, cell: Callable[[CellSummary], str]) -> str:
    """A markdown table with a row per swarm size and a column per algorithm (``heading`` after its name)."""
    algorithms = _algorithms(summaries)
    by_key = {(summary.algorithm, summary.swarm_size): summary for summary in summaries}
    lines = ["| drones | " + " | ".join(f"{SHORT[a]} {heading}" for a in algorithms) + " |", "|---:|" + "---:|" * len(algorithms)]
    for size in _sizes(summaries):
        found = [by_key.get((algorithm.value, size)) for algorithm in algorithms]
        cells = ["" if summary is None else cell(summary) for summary in found]
        lines.append(f"| {size} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _crashes_cell(summary: CellSummary) -> str:
    paper = "n/a" if summary.paper_mean_crashes is None else f"{summary.paper_mean_crashes:g}"
    return f"{summary.mean_crashes:.3f} ({paper})"


def table1_markdown(summaries: Sequence[CellSummary]) -> str:
    """Table I: mean crashes per run, ours beside the paper's."""
    return _size_table(summaries, "ours (paper)", _crashes_cell)


def steps_markdown(summaries: Sequence[CellSummary]) -> str:
    """Fig. 4 as numbers: mean steps to both goals (success rate) per algorithm and size."""
    return _size_table(summaries, "steps (found)", lambda summary: f"{summary.mean_steps:.0f} ({summary.success_rate:.0%})")


def plot_fig4(path: Path, summaries: Sequence[CellSummary], title: str = "") -> None:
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
        axes.plot(sizes, [row.mean_steps for row in rows], marker="o", label=SHORT[algorithm])
        axes.fill_between(sizes, [row.steps_ci95[0] for row in rows], [row.steps_ci95[1] for row in rows], alpha=0.2)
    axes.set_xlabel("number of drones")
    axes.set_ylabel("mean steps to find both goals")
    axes.set_title(title or "Steps to find both goals (failures count as the step limit)", fontsize=9)
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path)
    plt.close(figure)


def claims_markdown(claims: Sequence[Claim]) -> list[str]:
    lines = ["| source | claim | verdict | evidence |", "|---|---|---|---|"]
    lines += [f"| {claim.source} | {claim.text} | {claim.verdict.value} | {claim.evidence} |" for claim in claims]
    failing = [claim for claim in claims if claim.verdict is Verdict.DISAGREES]
    if failing:
        lines += ["", "Where the disagreeing claims fail:", ""]
        lines += [f"- {claim.text}: {claim.reason}" for claim in failing]
    return lines


def _agree_count(claims: Sequence[Claim]) -> str:
    tested = [claim for claim in claims if claim.verdict is not Verdict.NOT_TESTED]
    return f"{sum(claim.verdict is Verdict.AGREES for claim in tested)} of {len(tested)}"


def _reading_score(summaries: Sequence[CellSummary]) -> tuple[int, int, float]:
    """(sizes within the factor, sizes compared, worst |log factor|) of FFPSO-LIN against Table I."""
    factors = lin_table_factors(by_algorithm(summaries, AlgorithmName.FFPSO_LIN), paper_table1())
    within = sum(1 / TABLE_FACTOR <= f <= TABLE_FACTOR for f in factors.values())
    worst = max((abs(math.log(f)) if 0 < f < np.inf else np.inf for f in factors.values()), default=np.inf)
    return within, len(factors), worst


def readings_section(readings: Sequence[VariantResult], default_reading: str) -> list[str]:
    """The readings side by side: Table I and Fig. 4 numbers, and which is the default and why."""
    sizes = _sizes(readings[0].summaries)
    paper = paper_table1()
    lines = ["## Readings of the protocol, side by side", ""]
    lines += [
        "| reading | what it means | FFPSO-LIN within x3 of Table I (sizes 3+) | worst factor | PSO/LIN step ratio (paper 1.42) | GRAV steps at N=3 (paper ~1200) | claims agreeing |",
        "|---|---|---|---|---|---|---|",
    ]
    scores = {}
    for item in readings:
        summaries = item.summaries
        within, compared, worst = _reading_score(summaries)
        scores[item.variant.reading] = (within, -worst)
        ratio, _ = lin_speedup(by_algorithm(summaries, AlgorithmName.PSO), by_algorithm(summaries, AlgorithmName.FFPSO_LIN))
        grav = by_algorithm(summaries, AlgorithmName.FFPSO_GRAV)
        grav3 = f"{grav[3].mean_steps:.0f}" if 3 in grav else "n/a"
        worst_text = f"x{math.exp(worst):.2f}" if np.isfinite(worst) else "x0 (no crash at some size)"
        lines.append(
            f"| `{item.variant.reading}` | {READING_NOTES.get(item.variant.reading, '')} | {within} of {compared} | {worst_text} | {ratio:.2f} | {grav3} | {_agree_count(check_claims(summaries))} |"
        )
    lines += ["", "Mean crashes per run (Table I) by reading; the paper's row last:", ""]
    lines += ["| reading | algorithm | " + " | ".join(f"N={n}" for n in sizes) + " |", "|---|---|" + "---:|" * len(sizes)]
    for item in readings:
        for algorithm in _algorithms(item.summaries):
            table = by_algorithm(item.summaries, algorithm)
            lines.append(
                f"| `{item.variant.reading}` | {SHORT[algorithm]} | "
                + " | ".join(f"{table[n].mean_crashes:.3f}" if n in table else "" for n in sizes)
                + " |"
            )
    for algorithm in _algorithms(readings[0].summaries):
        lines.append(
            f"| paper | {SHORT[algorithm]} | "
            + " | ".join(f"{paper[(algorithm, n)]:g}" if (algorithm, n) in paper else "" for n in sizes)
            + " |"
        )
    lines += ["", "Mean steps to find both goals (Fig. 4) by reading (failures count as the step limit):", ""]
    lines += ["| reading | algorithm | " + " | ".join(f"N={n}" for n in sizes) + " |", "|---|---|" + "---:|" * len(sizes)]
    for item in readings:
        for algorithm in _algorithms(item.summaries):
            table = by_algorithm(item.summaries, algorithm)
            lines.append(
                f"| `{item.variant.reading}` | {SHORT[algorithm]} | "
                + " | ".join(f"{table[n].mean_steps:.0f}" if n in table else "" for n in sizes)
                + " |"
            )
    best = max(scores, key=lambda name: scores[name])
    default_within, default_compared, default_worst = _reading_score(
        next(i.summaries for i in readings if i.variant.reading == default_reading)
    )
    lines += [
        "",
        (
            "Rule for the default: the reading that puts FFPSO-LIN within a factor of "
            f"{TABLE_FACTOR:g} of Table I at the most sizes of 3 and more, ties broken by the smaller worst factor "
            "(Table I is the study's main result; Fig. 4 has no numbers in the paper's text to compare with)."
        ),
        f"The default, `{default_reading}`, is within the factor at {default_within} of {default_compared} sizes"
        + (f" (worst x{math.exp(default_worst):.2f})." if np.isfinite(default_worst) else "."),
    ]
    if best == default_reading:
        lines.append("By that rule it is the best of the readings compared here.")
    else:
        b_within, b_compared, b_worst = _reading_score(next(i.summaries for i in readings if i.variant.reading == best))
        lines.append(
            f"By that rule `{best}` does better here ({b_within} of {b_compared} sizes, worst x{math.exp(b_worst):.2f}); the default should be revisited."
        )
    return [*lines, ""]


def goal_sets_section(goal_sets: Sequence[VariantResult]) -> list[str]:
    """The claims table for every goal set, with the reasons of the failures."""
    names = [item.variant.goal_set for item in goal_sets]
    claims = {item.variant.goal_set: check_claims(item.summaries) for item in goal_sets}
    first = claims[names[0]]
    lines = ["## Held-out goal sets", ""]
    lines += [
        f"- `{item.variant.goal_set}`: goals " + " then ".join(f"({g[0]:g}, {g[1]:g}, {g[2]:g})" for g in item.variant.protocol.goals_m)
        for item in goal_sets
    ]
    lines += ["", "| claim | " + " | ".join(f"`{n}`" for n in names) + " |", "|---|" + "---|" * len(names)]
    for index, claim in enumerate(first):
        lines.append(f"| {claim.text} | " + " | ".join(claims[n][index].verdict.value for n in names) + " |")
    lines.append("| claims agreeing | " + " | ".join(_agree_count(claims[n]) for n in names) + " |")
    failures = [(n, c) for n in names for c in claims[n] if c.verdict is Verdict.DISAGREES]
    if failures:
        lines += ["", "Why each failing claim fails, per goal set:", ""]
        lines += [f"- `{n}`, {c.text}: {c.reason}" for n, c in failures]
    lines += ["", "Mean crashes per run by goal set:", ""]
    sizes = _sizes(goal_sets[0].summaries)
    lines += ["| goal set | algorithm | " + " | ".join(f"N={n}" for n in sizes) + " |", "|---|---|" + "---:|" * len(sizes)]
    for item in goal_sets:
        for algorithm in _algorithms(item.summaries):
            table = by_algorithm(item.summaries, algorithm)
            lines.append(
                f"| `{item.variant.goal_set}` | {SHORT[algorithm]} | "
                + " | ".join(f"{table[n].mean_crashes:.3f}" if n in table else "" for n in sizes)
                + " |"
            )
    lines += [
        "",
        "Share of crashes with a vehicle of the pair at a wall (all sizes pooled; walls stop a vehicle, and it cannot yield to a push into them):",
        "",
    ]
    crashing = [a for a in _algorithms(goal_sets[0].summaries) if a in (AlgorithmName.PSO, AlgorithmName.FFPSO_LIN)]
    lines += ["| goal set | " + " | ".join(f"{SHORT[a]}" for a in crashing) + " |", "|---|" + "---:|" * len(crashing)]
    for item in goal_sets:
        lines.append(
            f"| `{item.variant.goal_set}` | " + " | ".join(_wall_share_text(by_algorithm(item.summaries, a)) for a in crashing) + " |"
        )
    lines += ["", "Success rate (both goals within the step limit) by goal set:", ""]
    lines += ["| goal set | algorithm | " + " | ".join(f"N={n}" for n in sizes) + " |", "|---|---|" + "---:|" * len(sizes)]
    for item in goal_sets:
        for algorithm in _algorithms(item.summaries):
            table = by_algorithm(item.summaries, algorithm)
            lines.append(
                f"| `{item.variant.goal_set}` | {SHORT[algorithm]} | "
                + " | ".join(f"{table[n].success_rate:.0%}" if n in table else "" for n in sizes)
                + " |"
            )
    return [*lines, ""]


def _wall_share_text(table: dict[int, CellSummary]) -> str:
    crashes = sum(s.mean_crashes * s.runs for s in table.values())
    at_walls = sum(s.wall_crash_share * s.mean_crashes * s.runs for s in table.values() if s.wall_crash_share is not None)
    if crashes <= 0:
        return "no crashes"
    return f"{at_walls / crashes:.0%} of {crashes:.0f}"


def _compare(ours: float, paper: float) -> str:
    if math.isclose(ours, paper, rel_tol=0.05, abs_tol=1e-9):
        return "about the paper's"
    return "above the paper's" if ours > paper else "below the paper's"


def two_drones_section(main: VariantResult, readings: Sequence[VariantResult]) -> list[str]:
    """N = 2, with numbers: PSO's stagnation and FFPSO-LIN's crashes; each reading's N = 2 row against the paper's."""
    pso = by_algorithm(main.summaries, AlgorithmName.PSO)
    lin = by_algorithm(main.summaries, AlgorithmName.FFPSO_LIN)
    ca = by_algorithm(main.summaries, AlgorithmName.PSO_CA)
    grav = by_algorithm(main.summaries, AlgorithmName.FFPSO_GRAV)
    if 2 not in pso and 2 not in lin:
        return []
    paper = paper_table1()
    omega = main.variant.protocol.params.omega
    lines = [
        "## Two drones",
        "",
        (
            "With two agents the global best is always one of the two personal bests. The agent that holds it has "
            "p = g, so its update is v <- "
            f"{omega:g} v + (theta1 r1 + theta2 r2)(g - x): with omega = {omega:g} nothing damps it, and it swings through "
            "g with an amplitude that only the speed limit bounds. g improves only when a swing happens to pass closer "
            "to the goal, and the other agent is pulled towards the same point. Measured:"
        ),
        "",
    ]
    for name, table in (("PSO", pso), ("FFPSO-LIN", lin), ("PSO-CA", ca), ("FFPSO-GRAV", grav)):
        if 2 in table and 3 in table:
            two, three = table[2], table[3]
            lines.append(
                f"- {name}: both goals found in {two.success_rate:.0%} of two-drone runs (three drones: {three.success_rate:.0%}); "
                f"the first goal in {two.found_first_rate:.0%}; mean {two.mean_steps:.0f} steps (three drones: {three.mean_steps:.0f})."
            )
    if 2 in pso:
        lines.append(
            f"- PSO's two-drone crashes: {pso[2].mean_crashes:.3f} per run, {_compare(pso[2].mean_crashes, paper[(AlgorithmName.PSO, 2)])} {paper[(AlgorithmName.PSO, 2)]:g}."
        )
    if 2 in lin and 3 in lin:
        lines.append(
            f"- FFPSO-LIN's two-drone crashes: {lin[2].mean_crashes:.3f} per run against {lin[3].mean_crashes:.3f} with three "
            f"(paper {paper[(AlgorithmName.FFPSO_LIN, 2)]:g} against {paper[(AlgorithmName.FFPSO_LIN, 3)]:g}). The linear field is at most "
            f"{main.variant.protocol.algorithm_params.theta3 * main.variant.protocol.params.safety_distance_m:g} m/s here, the speed limit "
            f"{main.variant.protocol.params.speed_limit_mps:g} m/s."
        )
    lines += ["", "Each reading's two-drone row against the paper's (mean crashes per run):", ""]
    algorithms = list(AlgorithmName)
    lines += ["| reading | " + " | ".join(SHORT[a] for a in algorithms) + " |", "|---|" + "---:|" * len(algorithms)]
    for item in readings:
        row = []
        for algorithm in algorithms:
            table = by_algorithm(item.summaries, algorithm)
            row.append(f"{table[2].mean_crashes:.3f}" if 2 in table else "")
        lines.append(f"| `{item.variant.reading}` | " + " | ".join(row) + " |")
    lines.append("| paper | " + " | ".join(f"{paper[(a, 2)]:g}" for a in algorithms) + " |")
    if len(readings):
        closest = min(readings, key=lambda item: _two_drone_distance(item.summaries))
        lines += [
            "",
            f"Closest to the paper's two-drone row (sum of |log((ours + 0.01) / (paper + 0.01))| over the four algorithms): `{closest.variant.reading}`.",
        ]
    return [*lines, ""]


def _two_drone_distance(summaries: Sequence[CellSummary]) -> float:
    paper = paper_table1()
    total = 0.0
    for algorithm in AlgorithmName:
        table = by_algorithm(summaries, algorithm)
        if 2 in table:
            total += abs(math.log((table[2].mean_crashes + 0.01) / (paper[(algorithm, 2)] + 0.01)))
    return total


def stranded_section(main: VariantResult) -> list[str]:
    """FFPSO-LIN's crashes against Table I with and without the stranded runs, and how many failed runs are stranded."""
    lin = by_algorithm(main.summaries, AlgorithmName.FFPSO_LIN)
    if not lin:
        return []
    paper = paper_table1()
    lines = ["## Stranded swarms", ""]
    lines.append(
        "A run is *stranded* when it ends without finding both goals with every agent on one face of the box (batch.py, "
        "`swarm_on_one_face`). The goal and every best the swarm has found then lie on or beyond that face, the wall stops "
        "each component of a command that points through it, and nothing in equation 1 points back into the room, so the "
        "swarm stays on the face until the step limit, its agents close together. "
        f"This study's wall rule is `{main.variant.protocol.walls.value}` (`StudyProtocol.walls`): {WALL_NOTES[main.variant.protocol.walls]}."
    )
    lines += [
        "",
        "| N | FFPSO-LIN crashes/run (paper) | stranded runs | their crashes | crashes/run without them | failed runs |",
        "|---:|---|---:|---:|---:|---:|",
    ]
    for n, summary in sorted(lin.items()):
        total = summary.mean_crashes * summary.runs
        rest = summary.runs - summary.stranded_runs
        without = (total - summary.stranded_crashes) / rest if rest else float("nan")
        reference = paper.get((AlgorithmName.FFPSO_LIN, n))
        lines.append(
            f"| {n} | {summary.mean_crashes:.3f} ({reference:g}) | {summary.stranded_runs} | {summary.stranded_crashes} | {without:.3f} | {summary.failed_runs} |"
            if reference is not None
            else f"| {n} | {summary.mean_crashes:.3f} | {summary.stranded_runs} | {summary.stranded_crashes} | {without:.3f} | {summary.failed_runs} |"
        )
    over = [
        (n, s)
        for n, s in sorted(lin.items())
        if n >= 3
        and (paper.get((AlgorithmName.FFPSO_LIN, n)) or 0) > 0
        and s.mean_crashes > TABLE_FACTOR * paper[(AlgorithmName.FFPSO_LIN, n)]
    ]
    lines.append("")
    for n, s in over:
        total = round(s.mean_crashes * s.runs)
        lines.append(
            f"- N = {n} is more than {TABLE_FACTOR:g}x Table I; {s.stranded_crashes} of its {total} crashes come from "
            f"{s.stranded_runs} stranded run(s)."
        )
    big = [s for n, s in lin.items() if n >= 3]
    failed, stranded = sum(s.failed_runs for s in big), sum(s.stranded_runs for s in big)
    lines.append(f"- At N >= 3, {stranded} of FFPSO-LIN's {failed} failed runs are stranded.")
    return [*lines, ""]


def differences_section(main: VariantResult) -> list[str]:
    """Why our numbers can differ from the paper's: the comparisons computed, the model described."""
    protocol: StudyProtocol = main.variant.protocol
    paper = paper_table1()
    pso = by_algorithm(main.summaries, AlgorithmName.PSO)
    lower = [n for n in sorted(pso) if pso[n].mean_crashes < paper[(AlgorithmName.PSO, n)]]
    higher = [n for n in sorted(pso) if pso[n].mean_crashes >= paper[(AlgorithmName.PSO, n)]]
    lines = ["## Why results can differ from the paper's", ""]
    if pso:
        parts = []
        if lower:
            parts.append(f"below the paper's at N = {', '.join(map(str, lower))}")
        if higher:
            parts.append(f"at or above it at N = {', '.join(map(str, higher))}")
        lines.append(
            f"- Crash counting: a crash is a contact onset, counted once (protocol.py). Our PSO counts are {' and '.join(parts)}. "
            "The paper does not define a crash; a count per time step in contact, or per physics contact in ARGoS, would give other numbers."
        )
    params = protocol.algorithm_params
    lines.append(
        f"- Dynamics: the paper flew ARGoS's quadrotor; we fly `{protocol.vehicle_model}` (sim/vehicle_model.py) with a speed limit of "
        f"{params.speed_limit_mps:g} m/s (the paper gives none; with omega = 1 velocities otherwise grow without bound) and walls that stop a vehicle; "
        f"the velocity equation 1 remembers for it is `{protocol.walls.value}`: {WALL_NOTES[protocol.walls]}."
    )
    lines.append(
        f"- Field strength: under this reading theta1 = {params.theta1:g}, theta2 = {params.theta2:g}, theta3 = {params.theta3:g} per second, so the "
        f"linear field peaks at {params.theta3 * params.safety_distance_m:g} m/s against a speed limit of {params.speed_limit_mps:g} m/s."
    )
    return [*lines, ""]


def report_markdown(main: VariantResult, readings: Sequence[VariantResult], goal_sets: Sequence[VariantResult], facts: RunFacts) -> str:
    """REPORT.md: the main study, the readings side by side, the held-out goal sets, two drones, differences."""
    protocol = main.variant.protocol
    runs = sum(summary.runs for item in (main, *readings[1:], *goal_sets[1:]) for summary in item.summaries)
    load = f"; 1-minute load average {facts.load_average:.2f} at the start" if facts.load_average is not None else ""
    claims = check_claims(main.summaries)
    lines = [
        "# Reproduction of the FFPSO simulation study",
        "",
        (
            f"{runs} simulated runs in {facts.elapsed_s:.1f} s on {facts.workers} worker process(es){load}. "
            "The committed copy is regenerated with `flysafe experiment paper --compare-readings all --goal-sets all --out docs/paper-study --no-runs-csv`."
        ),
        "",
        f"Main study: reading `{main.variant.reading}` ({READING_NOTES.get(main.variant.reading, 'custom')}), goals `{main.variant.goal_set}` "
        + " then ".join(f"({g[0]:g}, {g[1]:g}, {g[2]:g})" for g in protocol.goals_m)
        + f"; vehicle model `{protocol.vehicle_model}`, speed limit {protocol.params.speed_limit_mps:g} m/s, body radius {protocol.collision_radius_m:g} m, "
        f"detection radius {protocol.detection_radius_m:g} m, at most {protocol.max_steps} steps at {protocol.rate_hz:g} Hz. "
        f"The study's default reading is `{DEFAULT_READING}`. Every choice the paper leaves open is listed in `gcs/experiments/protocol.py`.",
        "",
        "## Table I: mean crashes per run, ours (paper)",
        "",
        table1_markdown(main.summaries),
        "## Fig. 4: mean steps to find both goals (share of runs that found both)",
        "",
        steps_markdown(main.summaries),
        "## The paper's claims",
        "",
        *claims_markdown(claims),
        "",
    ]
    if len(readings) > 1:
        lines += readings_section(
            readings, DEFAULT_READING if any(i.variant.reading == DEFAULT_READING for i in readings) else main.variant.reading
        )
    if len(goal_sets) > 1:
        lines += goal_sets_section(goal_sets)
    lines += stranded_section(main)
    lines += two_drones_section(main, readings)
    lines += differences_section(main)
    lines += [
        (
            "Files: `runs.csv` (every run of the main study), `summary.json` (every cell of every variant, with 95 % confidence "
            "intervals: normal approximation for means, Wilson for the success rate), `table1.md`, `fig4.png`."
        ),
        "",
    ]
    return "\n".join(lines)


def write_outputs(out_dir: Path, variants: Sequence[VariantResult], facts: RunFacts, runs_csv: bool = True) -> list[CellSummary]:
    """Write every output file of a study into ``out_dir``; the first variant is the main study. Returns its summaries."""
    main = variants[0]
    readings = [main] + [item for item in variants[1:] if item.variant.goal_set == main.variant.goal_set]
    goal_sets = [main] + [
        item for item in variants[1:] if item.variant.reading == main.variant.reading and item.variant.goal_set != main.variant.goal_set
    ]
    out_dir.mkdir(parents=True, exist_ok=True)
    if runs_csv:
        write_runs_csv(out_dir / "runs.csv", main.results)
    records = [
        {"reading": item.variant.reading, "goal_set": item.variant.goal_set, **summary.to_record()}
        for item in variants
        for summary in item.summaries
    ]
    (out_dir / "summary.json").write_text(json.dumps(records, indent=2) + "\n")
    (out_dir / "table1.md").write_text(table1_markdown(main.summaries))
    plot_fig4(out_dir / "fig4.png", main.summaries, f"Steps to find both goals ({main.variant.label}; failures count as the limit)")
    (out_dir / "REPORT.md").write_text(report_markdown(main, readings, goal_sets, facts))
    return main.summaries
