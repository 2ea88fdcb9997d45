"""Variants of the paper study: readings of its protocol and goal sets, run as cells of one batch of work.

The main variant (the reading and goals asked for) gives Table I, Fig. 4 and
``runs.csv``; the others are compared beside it in REPORT.md. Every variant
uses the same cell seeds (common random numbers), so differences between
variants come from the protocol, not from the draw.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass

from gcs.experiments.batch import BatchResult
from gcs.experiments.protocol import GOAL_SETS, READINGS, StudyProtocol
from gcs.experiments.study import Cell, cell_seed, run_cells
from gcs.experiments.summary import CellSummary, paper_table1, summarise
from gcs.swarm.params import AlgorithmName


class VariantError(ValueError):
    """An unknown reading or goal set."""


@dataclass(frozen=True)
class Variant:
    reading: str
    goal_set: str
    protocol: StudyProtocol

    @property
    def label(self) -> str:
        return f"{self.reading} / {self.goal_set}"


@dataclass(frozen=True)
class VariantResult:
    variant: Variant
    results: list[tuple[Cell, BatchResult]]
    summaries: list[CellSummary]


def _names(text: str, known: dict, what: str) -> list[str]:
    if text.strip() == "all":
        return list(known)
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in known]
    if unknown:
        raise VariantError(f"unknown {what} {', '.join(unknown)}; known: {', '.join(known)} (or all)")
    return names


def reading_names(text: str) -> list[str]:
    """``a,b`` or ``all`` -> reading names, checked."""
    return _names(text, READINGS, "reading")


def goal_set_names(text: str) -> list[str]:
    """``a,b`` or ``all`` -> goal set names, checked."""
    return _names(text, GOAL_SETS, "goal set")


def plan_variants(
    reading: str,
    goal_set: str,
    goals_m: tuple[tuple[float, float, float], ...],
    compare_readings: Sequence[str] = (),
    goal_sets: Sequence[str] = (),
    base: StudyProtocol | None = None,
) -> list[Variant]:
    """The main variant first, then other readings on its goals, then other goal sets under its reading.

    ``base`` carries protocol fields that are not part of a reading (vehicle model, ...).
    """
    if reading not in READINGS:
        raise VariantError(f"unknown reading {reading!r}; known: {', '.join(READINGS)}")

    def protocol(name: str, goals: tuple[tuple[float, float, float], ...]) -> StudyProtocol:
        chosen = READINGS[name]
        extra = {} if base is None else {"vehicle_model": base.vehicle_model, "max_steps": base.max_steps, "walls": base.walls}
        return chosen.with_changes(goals_m=goals, **extra)

    variants = [Variant(reading, goal_set, protocol(reading, goals_m))]
    variants += [Variant(name, goal_set, protocol(name, goals_m)) for name in dict.fromkeys(compare_readings) if name != reading]
    variants += [Variant(reading, name, protocol(reading, GOAL_SETS[name])) for name in dict.fromkeys(goal_sets) if name != goal_set]
    return variants


def variant_cells(
    variants: Sequence[Variant], algorithms: Sequence[AlgorithmName], sizes: Sequence[int], runs: int, seed: int
) -> list[Cell]:
    """Cells of every variant; ``Cell.point`` is the variant's index, the seed the same across variants."""
    return [
        Cell(variant.protocol, algorithm, size, runs, cell_seed(seed, algorithm, size), point=index)
        for index, variant in enumerate(variants)
        for algorithm in algorithms
        for size in sizes
    ]


def run_variants(
    variants: Sequence[Variant],
    algorithms: Sequence[AlgorithmName],
    sizes: Sequence[int],
    runs: int,
    seed: int,
    workers: int | None = None,
    executor: Executor | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
) -> list[VariantResult]:
    """Run every variant's cells together (both cores, or a cluster) and group the results by variant."""
    cells = variant_cells(variants, algorithms, sizes, runs, seed)
    results = run_cells(cells, workers=workers, executor=executor, on_done=on_done)
    paper = paper_table1()
    grouped = []
    for index, variant in enumerate(variants):
        mine = [(cell, result) for cell, result in results if cell.point == index]
        grouped.append(VariantResult(variant, mine, [summarise(cell, result, paper) for cell, result in mine]))
    return grouped
