"""The batched engine against one run at a time, and the full 18,000-run protocol.

    .venv/bin/python bench/bench_batch.py [--runs 500] [--sizes 3,6,10] [--sample-every 10] [--skip-full]

Both sides run the same engine on the same runs: each run has its own
random stream, so run ``k`` alone (``run_batch(..., first_run=k)``) is run
``k`` of the batch, and the bench checks that the results are equal. The
batched side runs each swarm size as the study does, the four algorithms'
``--runs`` runs each in one batch (``run_group``); the one-at-a-time side
runs every ``--sample-every``-th of those runs alone and scales its time by
the sampling factor (``--sample-every 1`` runs them all). Both in this one process, so CPU times compare directly.

Then the whole protocol (4 algorithms x sizes 2-10 x 500 runs) on every core,
with the wall time, the CPU time of all processes, each worker's CPU time
(the wall time is the busiest worker's), and the machine's load average
before it started: the machine is shared, so a busy one stretches the wall
time.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing.queues import SimpleQueue
from multiprocessing.util import Finalize

import numpy as np

from gcs.cli_experiment import parse_sizes
from gcs.experiments.batch import run_batch
from gcs.experiments.protocol import (
    PAPER_ALGORITHMS,
    PAPER_RUNS,
    PAPER_SIZES,
    StudyProtocol,
)
from gcs.experiments.study import default_workers, make_cells, run_cells, run_group


def _cpu_s() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _report_cpu_at_exit(queue: SimpleQueue) -> None:
    """Worker initialiser: put this process's CPU time on ``queue`` when it exits."""

    def report() -> None:
        usage = resource.getrusage(resource.RUSAGE_SELF)
        queue.put(usage.ru_utime + usage.ru_stime)

    Finalize(None, report, exitpriority=10)


def batched_vs_single(protocol: StudyProtocol, sizes: list[int], runs: int, sample_every: int) -> None:
    batched_s = single_s = 0.0
    batched_cpu = single_cpu = 0.0
    sampled = 0
    for size in sizes:
        # As the study runs them: the four algorithms' cells of one size in one batch.
        cells = make_cells(protocol, PAPER_ALGORITHMS, [size], runs, seed=1)
        wall, cpu = time.perf_counter(), time.process_time()
        group = run_group(cells)
        batched_s += time.perf_counter() - wall
        batched_cpu += time.process_time() - cpu
        wall, cpu = time.perf_counter(), time.process_time()
        for cell, batch in group:
            for k in range(0, runs, sample_every):
                alone = run_batch(protocol, cell.algorithm, size, 1, cell.seed, first_run=k)
                if not (np.array_equal(alone.steps_to_goal[0], batch.steps_to_goal[k]) and alone.crashes[0] == batch.crashes[k]):
                    raise SystemExit(f"run {k} of {cell.algorithm.value} N={size} differs alone and in the batch")
                sampled += 1
        single_s += time.perf_counter() - wall
        single_cpu += time.process_time() - cpu
    scale = runs * len(sizes) * len(PAPER_ALGORITHMS) / sampled
    total = runs * len(sizes) * len(PAPER_ALGORITHMS)
    print(f"batched vs one run at a time: 4 algorithms x sizes {sizes} x {runs} runs = {total} runs, one process")
    print(
        f"  one run at a time : {single_s * scale:8.2f} s wall, {single_cpu * scale:8.2f} s CPU  ({sampled} runs timed alone, x{scale:g}; each equal to its batched twin)"
    )
    print(f"  batched           : {batched_s:8.2f} s wall, {batched_cpu:8.2f} s CPU")
    print(f"  speed-up          : {single_s * scale / batched_s:8.1f} x wall, {single_cpu * scale / batched_cpu:8.1f} x CPU")


def full_protocol(protocol: StudyProtocol) -> None:
    cells = make_cells(protocol, PAPER_ALGORITHMS, PAPER_SIZES, PAPER_RUNS, seed=1)
    workers = default_workers()
    load = os.getloadavg()[0]
    queue: SimpleQueue = multiprocessing.SimpleQueue()
    cpu = _cpu_s()
    started = time.perf_counter()
    # The pool run_cells would make, with each worker reporting its CPU time as it exits.
    with ProcessPoolExecutor(max_workers=workers, initializer=_report_cpu_at_exit, initargs=(queue,)) as pool:
        run_cells(cells, workers=workers, executor=pool)
    wall_s = time.perf_counter() - started
    cpu_s = _cpu_s() - cpu
    per_worker = sorted((queue.get() for _ in range(workers)), reverse=True)
    runs = sum(cell.runs for cell in cells)
    print(
        f"full protocol ({runs} runs: 4 algorithms x sizes 2-10 x {PAPER_RUNS}, <= {protocol.max_steps} steps) on {workers} workers: "
        f"{wall_s:.1f} s wall, {cpu_s:.1f} s CPU in all processes (workers: {', '.join(f'{s:.1f}' for s in per_worker)} s); "
        f"1-minute load average {load:.2f} before it started on {os.cpu_count()} cores"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=PAPER_RUNS, help=f"runs per cell, batched together (default {PAPER_RUNS}, the study's)")
    parser.add_argument("--sizes", type=parse_sizes, default=parse_sizes("3,6,10"))
    parser.add_argument("--sample-every", type=int, default=10, help="time every n-th run alone (default 10; 1 = all)")
    parser.add_argument("--skip-full", action="store_true", help="do not time the full protocol")
    parser.add_argument("--skip-single", action="store_true", help="do not time batched against one at a time")
    args = parser.parse_args()
    protocol = StudyProtocol()
    if not args.skip_full:
        full_protocol(protocol)
    if not args.skip_single:
        batched_vs_single(protocol, args.sizes, args.runs, max(1, args.sample_every))


if __name__ == "__main__":
    main()
