"""Run many (algorithm, swarm size) cells of the batched engine, on both cores.

Each cell's seed is derived from the study seed, the algorithm and the swarm
size alone, so results do not depend on the order cells run in, the number
of workers, or the machine (a Dask cluster gives the same numbers).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from gcs.experiments.batch import BatchResult, run_batch
from gcs.experiments.protocol import StudyProtocol
from gcs.swarm.params import AlgorithmName

ALGORITHM_CODES = {algorithm: index for index, algorithm in enumerate(AlgorithmName)}


@dataclass(frozen=True)
class Cell:
    """One batch: ``runs`` runs of ``algorithm`` with ``swarm_size`` vehicles under ``protocol``."""

    protocol: StudyProtocol
    algorithm: AlgorithmName
    swarm_size: int
    runs: int
    seed: int
    point: int = 0  # index of the sweep point (0 for the paper study)

    @property
    def cost(self) -> float:
        """Rough relative cost, for ordering work (biggest first)."""
        return float(self.runs * self.swarm_size**2)


def cell_seed(study_seed: int, algorithm: AlgorithmName, swarm_size: int, point: int = 0) -> int:
    """A seed that depends only on the study seed and the cell's identity."""
    sequence = np.random.SeedSequence([study_seed, ALGORITHM_CODES[algorithm], swarm_size, point])
    return int(sequence.generate_state(1, dtype=np.uint64)[0])


def make_cells(
    protocol: StudyProtocol, algorithms: Iterable[AlgorithmName], sizes: Iterable[int], runs: int, seed: int, point: int = 0
) -> list[Cell]:
    return [
        Cell(protocol, algorithm, size, runs, cell_seed(seed, algorithm, size, point), point) for algorithm in algorithms for size in sizes
    ]


def run_cell(cell: Cell) -> tuple[Cell, BatchResult]:
    """Run one cell (a top-level function, so process pools and Dask can ship it)."""
    return cell, run_batch(cell.protocol, cell.algorithm, cell.swarm_size, cell.runs, cell.seed)


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run_cells(
    cells: Sequence[Cell],
    workers: int | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
    executor: Executor | None = None,
) -> list[tuple[Cell, BatchResult]]:
    """Run ``cells`` on ``workers`` processes (1: in this process); results in the order of ``cells``."""
    workers = default_workers() if workers is None else workers
    order = sorted(range(len(cells)), key=lambda index: -cells[index].cost)
    results: dict[int, tuple[Cell, BatchResult]] = {}
    if executor is None and workers <= 1:
        for index in order:
            results[index] = run_cell(cells[index])
            if on_done:
                on_done(*results[index])
        return [results[index] for index in range(len(cells))]
    owned = executor is None
    pool = executor or ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {pool.submit(run_cell, cells[index]): index for index in order}
        for future in as_completed(futures):
            index = futures[future]
            results[index] = future.result()
            if on_done:
                on_done(*results[index])
    finally:
        if owned:
            pool.shutdown()
    return [results[index] for index in range(len(cells))]
