"""Batched engine vs one run at a time, on the same subset of the paper's protocol.

    .venv/bin/python bench/bench_batch.py [--runs 50] [--sizes 3,6,10]

Both sides run the same engine (``run_batch``): the batched side with all
runs of a cell in one batch, the straightforward side one run per call.
Prints both times and the ratio; then the full protocol's time on every core.
"""

from __future__ import annotations

import argparse
import time

from gcs.cli_experiment import parse_sizes
from gcs.experiments.batch import run_batch
from gcs.experiments.protocol import PAPER_ALGORITHMS, StudyProtocol
from gcs.experiments.study import make_cells, run_cells


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--sizes", type=parse_sizes, default=parse_sizes("3,6,10"))
    parser.add_argument("--skip-full", action="store_true", help="do not time the full protocol")
    args = parser.parse_args()
    protocol = StudyProtocol()

    started = time.perf_counter()
    for algorithm in PAPER_ALGORITHMS:
        for size in args.sizes:
            run_batch(protocol, algorithm, size, args.runs, seed=1)
    batched_s = time.perf_counter() - started

    started = time.perf_counter()
    for algorithm in PAPER_ALGORITHMS:
        for size in args.sizes:
            for run in range(args.runs):
                run_batch(protocol, algorithm, size, 1, seed=run)
    single_s = time.perf_counter() - started

    runs = len(PAPER_ALGORITHMS) * len(args.sizes) * args.runs
    print(f"subset: 4 algorithms x sizes {args.sizes} x {args.runs} runs = {runs} runs, one process")
    print(f"  one run at a time : {single_s:8.2f} s")
    print(f"  batched           : {batched_s:8.2f} s")
    print(f"  speed-up          : {single_s / batched_s:8.1f} x")
    if not args.skip_full:
        cells = make_cells(protocol, PAPER_ALGORITHMS, range(2, 11), 500, seed=1)
        started = time.perf_counter()
        run_cells(cells)
        print(f"full protocol (4 x 9 sizes x 500 runs, <= 1200 steps), every core: {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
