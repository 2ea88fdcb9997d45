"""Run many (algorithm, swarm size) cells of the batched engine, on both cores.

Each cell's seed is derived from the study seed, the algorithm and the swarm
size alone, so results do not depend on the order cells run in, the number
of workers, or the machine (a Dask cluster gives the same numbers).

Cells of one protocol and swarm size run as one batch, every algorithm
together (:func:`gcs.experiments.batch.run_mixed_batch`): a step's numpy calls
are then paid once per size, not once per cell, and since every run keeps
its own random stream and algorithm the numbers are those of each cell run
alone. The groups go to the workers smallest swarms first (their runs search
longest), and the last group is shared out between the workers, so they end
together.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass

import numpy as np

from gcs.experiments.batch import BatchPart, BatchResult, run_batch, run_mixed_batch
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


def run_group(cells: Sequence[Cell]) -> list[tuple[Cell, BatchResult]]:
    """Run cells of one protocol and swarm size as one batch (a top-level function, for process pools and Dask)."""
    protocol, size = cells[0].protocol, cells[0].swarm_size
    if any(cell.protocol != protocol or cell.swarm_size != size for cell in cells):
        raise ValueError("run_group: every cell of a group needs the same protocol and swarm size")
    parts = [BatchPart(cell.algorithm, cell.runs, cell.seed) for cell in cells]
    return list(zip(cells, run_mixed_batch(protocol, size, parts), strict=True))


def group_cells(cells: Sequence[Cell], workers: int = 1) -> list[list[int]]:
    """Indices of ``cells`` grouped by (protocol, swarm size), in the order to hand them to ``workers`` workers.

    Smallest swarms first: their runs search longest (on the paper's
    protocol most runs of PSO-CA and FFPSO-GRAV with two drones reach the
    step limit; at five or more drones nearly every run ends within 400
    steps), so their groups cost most, and with the costliest first the
    workers run out of work at about the same time. The last group is
    split by cells into up to ``workers`` groups, which run side by side at
    the end instead of one worker running it alone while the others wait.
    Each run keeps its own random stream, so grouping never changes a result.
    """
    groups: dict[tuple[StudyProtocol, int], list[int]] = {}
    for index, cell in enumerate(cells):
        groups.setdefault((cell.protocol, cell.swarm_size), []).append(index)

    def key(indices: list[int]) -> tuple[int, int, int]:
        first = cells[indices[0]]
        runs = sum(cells[index].runs for index in indices)
        return first.swarm_size, -first.protocol.max_steps * runs, indices[0]

    ordered = sorted(groups.values(), key=key)
    if workers > 1 and ordered and len(ordered[-1]) > 1:
        last = ordered.pop()
        parts = min(workers, len(last))
        ordered.extend(chunk.tolist() for chunk in np.array_split(np.asarray(last), parts))
    return ordered


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run_cells(
    cells: Sequence[Cell],
    workers: int | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
    executor: Executor | None = None,
) -> list[tuple[Cell, BatchResult]]:
    """Run ``cells`` on ``workers`` processes (1: in this process); results in the order of ``cells``.

    Cells of one protocol and swarm size run as one batch (:func:`run_group`).
    """
    workers = default_workers() if workers is None else workers
    groups = group_cells(cells, 1 if executor is None and workers <= 1 else workers)
    results: dict[int, tuple[Cell, BatchResult]] = {}

    def collect(indices: list[int], done: list[tuple[Cell, BatchResult]]) -> None:
        for index, pair in zip(indices, done, strict=True):
            results[index] = pair
            if on_done:
                on_done(*pair)

    if executor is None and workers <= 1:
        for indices in groups:
            collect(indices, run_group([cells[index] for index in indices]))
        return [results[index] for index in range(len(cells))]
    owned = executor is None
    pool = executor or ProcessPoolExecutor(max_workers=workers)
    try:
        futures = {pool.submit(run_group, [cells[index] for index in indices]): indices for indices in groups}
        for future in as_completed(futures):
            collect(futures[future], future.result())
    finally:
        if owned:
            pool.shutdown()
    return [results[index] for index in range(len(cells))]
