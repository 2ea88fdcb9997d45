"""``flysafe experiment``: the paper's study and hyperparameter sweeps."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gcs.swarm.params import AlgorithmName


def parse_sizes(text: str) -> list[int]:
    """``2-10`` or ``2,4,8`` -> swarm sizes."""
    sizes: list[int] = []
    for part in text.split(","):
        low, dash, high = part.partition("-")
        try:
            sizes += list(range(int(low), int(high) + 1)) if dash else [int(low)]
        except ValueError:
            raise argparse.ArgumentTypeError(f"--sizes {text!r}: expected e.g. 2-10 or 2,4,8") from None
    if not sizes or min(sizes) < 1:
        raise argparse.ArgumentTypeError(f"--sizes {text!r}: sizes must be >= 1")
    return sizes


def parse_algorithms(text: str) -> list[AlgorithmName]:
    try:
        return [AlgorithmName(name.strip().lower()) for name in text.split(",")]
    except ValueError:
        known = ",".join(algorithm.value for algorithm in AlgorithmName)
        raise argparse.ArgumentTypeError(f"--algorithms {text!r}: choose from {known}") from None


def _protocol(args: argparse.Namespace):
    from gcs.experiments.protocol import StudyProtocol

    return StudyProtocol(vehicle_model=args.model)


@contextmanager
def _progress(total: float, description: str) -> Iterator:
    from tqdm import tqdm

    with tqdm(total=total, desc=description, unit="run", file=sys.stderr, dynamic_ncols=True) as bar:
        yield lambda cell, result: bar.update(cell.runs)


@contextmanager
def _executor(cluster: str | None) -> Iterator:
    if cluster is None:
        yield None
        return
    from distributed import Client

    with Client(cluster) as client:
        yield client.get_executor()


def _cmd_paper(args: argparse.Namespace) -> int:
    from gcs.experiments.report import write_outputs
    from gcs.experiments.study import make_cells, run_cells

    protocol = _protocol(args)
    cells = make_cells(protocol, args.algorithms, args.sizes, args.runs, args.seed)
    started = time.perf_counter()
    with _progress(sum(cell.runs for cell in cells), "paper study") as on_done, _executor(args.cluster) as executor:
        results = run_cells(cells, workers=args.workers, executor=executor, on_done=on_done)
    elapsed_s = time.perf_counter() - started
    out_dir = Path(args.out)
    write_outputs(out_dir, protocol, results, elapsed_s)
    print((out_dir / "table1.md").read_text())
    print(f"{sum(cell.runs for cell in cells)} runs in {elapsed_s:.1f} s; results in {out_dir}/ (REPORT.md, summary.json, runs.csv, table1.md, fig4.png)")
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gcs.experiments.sweep import SweepSpecError, parse_param, run_sweep, sweep_points, write_sweep

    try:
        specs = [parse_param(spec) for spec in args.param]
    except SweepSpecError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    points = sweep_points(specs)
    total = len(points) * len(args.algorithms) * len(args.sizes) * args.runs
    started = time.perf_counter()
    with _progress(total, f"sweep of {len(points)} points") as on_done, _executor(args.cluster) as executor:
        rows = run_sweep(_protocol(args), points, args.algorithms, args.sizes, args.runs, args.seed, args.workers, executor, on_done)
    write_sweep(Path(args.out), rows)
    print(f"{len(rows)} cells, {total} runs in {time.perf_counter() - started:.1f} s; results in {args.out}/ (sweep.csv, sweep.json)")
    return 0


def _common(parser: argparse.ArgumentParser, runs: int, sizes: str, out: str) -> None:
    parser.add_argument("--runs", type=int, default=runs, help=f"runs per algorithm and size (default {runs})")
    parser.add_argument("--sizes", type=parse_sizes, default=parse_sizes(sizes), help=f"swarm sizes, e.g. 2-10 or 2,4,8 (default {sizes})")
    parser.add_argument("--algorithms", type=parse_algorithms, default=list(AlgorithmName), help="comma-separated: pso,pso-ca,ffpso-lin,ffpso-grav (default all)")
    parser.add_argument("--seed", type=int, default=1, help="study seed (default 1)")
    parser.add_argument("--out", default=out, help=f"output folder (default {out})")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    parser.add_argument("--model", default="kinematic", help="vehicle model of sim/vehicle_model.py: kinematic or first_order")
    parser.add_argument("--cluster", default=None, help="Dask scheduler address (e.g. tcp://127.0.0.1:8786) to run on a cluster")


def add_experiment_commands(commands) -> None:
    experiment = commands.add_parser("experiment", help="the paper's simulation study and sweeps")
    kinds = experiment.add_subparsers(dest="experiment", required=True)
    paper = kinds.add_parser("paper", help="reproduce Table I and Fig. 4 of the paper")
    _common(paper, runs=500, sizes="2-10", out="results/paper")
    paper.set_defaults(func=_cmd_paper)
    sweep = kinds.add_parser("sweep", help="sweep hyperparameters over the batched engine")
    sweep.add_argument("--param", action="append", required=True, help="name=start:stop:step or name=v1,v2 (repeatable)")
    _common(sweep, runs=100, sizes="3,5,10", out="results/sweep")
    sweep.set_defaults(func=_cmd_sweep)
