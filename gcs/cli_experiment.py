"""``flysafe experiment``: the paper's study, hyperparameter sweeps, the obstacle study, and centralised against decentralised."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from gcs.experiments.protocol import StudyProtocol, WallRule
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


def _protocol(args: argparse.Namespace) -> StudyProtocol:
    return StudyProtocol(vehicle_model=args.model, walls=WallRule(args.walls), max_steps=args.max_steps)


@contextmanager
def _progress(total: float, description: str) -> Iterator:
    from tqdm import tqdm  # optional: only the experiment commands draw a progress bar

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
    from gcs.experiments.protocol import GoalSpecError, parse_goals
    from gcs.experiments.report import RunFacts, write_outputs
    from gcs.experiments.study import default_workers
    from gcs.experiments.variants import (
        VariantError,
        goal_set_names,
        plan_variants,
        reading_names,
        run_variants,
    )

    try:
        goal_name, goals = parse_goals(args.goals)
        readings = reading_names(args.compare_readings) if args.compare_readings else []
        goal_sets = goal_set_names(args.goal_sets) if args.goal_sets else []
        variants = plan_variants(args.reading, goal_name, goals, readings, goal_sets, base=_protocol(args))
    except (GoalSpecError, VariantError, ValueError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    total = len(variants) * len(args.algorithms) * len(args.sizes) * args.runs
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    started = time.perf_counter()
    with _progress(total, f"paper study ({len(variants)} variant(s))") as on_done, _executor(args.cluster) as executor:
        grouped = run_variants(variants, args.algorithms, args.sizes, args.runs, args.seed, args.workers, executor, on_done)
    elapsed_s = time.perf_counter() - started
    out_dir = Path(args.out)
    workers = args.workers if args.workers is not None else default_workers()
    write_outputs(out_dir, grouped, RunFacts(elapsed_s, workers, load), runs_csv=not args.no_runs_csv)
    print(f"Table I, reading {variants[0].reading}, goals {variants[0].goal_set}: mean crashes per run, ours (paper)")
    print((out_dir / "table1.md").read_text())
    print(
        f"{total} runs in {elapsed_s:.1f} s; results in {out_dir}/ (REPORT.md, summary.json, table1.md, fig4.png{'' if args.no_runs_csv else ', runs.csv'})"
    )
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from gcs.experiments.sweep import (
        SweepSpecError,
        parse_param,
        run_sweep,
        sweep_points,
        write_sweep,
    )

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


def _cmd_obstacles(args: argparse.Namespace) -> int:
    from gcs.experiments.layouts import LayoutSpecError, layout_table, parse_layouts, run_layouts, write_layouts

    try:
        layouts = parse_layouts(args.layouts)
    except LayoutSpecError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    protocol = _protocol(args).with_changes(obstacle_rule=not args.no_obstacle_rule)
    total = len(layouts) * len(args.algorithms) * len(args.sizes) * args.runs
    started = time.perf_counter()
    with _progress(total, f"obstacle study ({len(layouts)} layouts)") as on_done, _executor(args.cluster) as executor:
        rows = run_layouts(protocol, layouts, args.algorithms, args.sizes, args.runs, args.seed, args.workers, executor, on_done)
    write_layouts(Path(args.out), rows)
    rule = "without the obstacle rule" if args.no_obstacle_rule else "with the supervisor's obstacle rule"
    print(f"Obstacle layouts, {rule}: success rate, mean steps to both goals, crashes per run, obstacle entries, would-be entries")
    print(layout_table(rows))
    print(
        f"{len(rows)} cells, {total} runs in {time.perf_counter() - started:.1f} s; results in {args.out}/ (obstacles.csv, obstacles.json, obstacles.md)"
    )
    return 0


def parse_floats(text: str, name: str, *, low: float = 0.0, high: float = math.inf) -> list[float]:
    """``0,0.05,0.2`` -> values, each in [low, high]."""
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name} {text!r}: expected comma-separated numbers, e.g. 0,0.05,0.2") from None
    if not values or not all(low <= value <= high for value in values):
        raise argparse.ArgumentTypeError(f"{name} {text!r}: every value must be in [{low:g}, {high:g}]")
    return values


def parse_partitions(text: str) -> tuple[tuple[int, ...], ...]:
    """``0,1;2,3`` -> groups of agent indices."""
    try:
        groups = tuple(tuple(int(index) for index in group.split(",")) for group in text.split(";") if group.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--partitions {text!r}: expected agent indices like 0,1;2,3") from None
    members = [index for group in groups for index in group]
    if any(index < 0 for index in members) or len(set(members)) != len(members):
        raise argparse.ArgumentTypeError(f"--partitions {text!r}: indices must be >= 0 and in one group each")
    return groups


def _cmd_decentralised(args: argparse.Namespace) -> int:
    from gcs.experiments.decentralised import StudySettings, conditions_of, run_study, table_lines, write_report

    if args.runs < 1 or args.size < 1:
        print("error: --runs and --size must be >= 1", file=sys.stderr)
        return 2
    settings = StudySettings(args.algorithm, args.size, args.runs, args.seed, args.comm_radius_m, args.staleness_s, args.partitions)
    conditions = conditions_of(args.loss, args.latency_ms)
    started = time.perf_counter()
    rows = run_study(_protocol(args), settings, conditions)
    command = (
        "flysafe experiment decentralised"
        f" --loss {','.join(f'{value:g}' for value in args.loss)} --latency-ms {','.join(f'{value:g}' for value in args.latency_ms)}"
        f" --runs {args.runs} --size {args.size} --algorithm {args.algorithm.value} --seed {args.seed}"
        + ("" if math.isinf(args.comm_radius_m) else f" --comm-radius-m {args.comm_radius_m:g}")
        + (f' --partitions "{";".join(",".join(map(str, group)) for group in args.partitions)}"' if args.partitions else "")
    )
    report = write_report(Path(args.out), rows, _protocol(args), settings, command)
    print("\n".join(table_lines(rows)))
    print(
        f"{len(rows)} rows of {args.runs} runs in {time.perf_counter() - started:.1f} s; results in {report.parent}/ (REPORT.md, rows.json)"
    )
    return 0


def _common(parser: argparse.ArgumentParser, runs: int, sizes: str, out: str) -> None:
    parser.add_argument("--runs", type=int, default=runs, help=f"runs per algorithm and size (default {runs})")
    parser.add_argument("--sizes", type=parse_sizes, default=parse_sizes(sizes), help=f"swarm sizes, e.g. 2-10 or 2,4,8 (default {sizes})")
    parser.add_argument(
        "--algorithms",
        type=parse_algorithms,
        default=list(AlgorithmName),
        help="comma-separated: pso,pso-ca,ffpso-lin,ffpso-grav (default all)",
    )
    parser.add_argument("--seed", type=int, default=1, help="study seed (default 1)")
    parser.add_argument("--out", default=out, help=f"output folder (default {out})")
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: every core)")
    parser.add_argument("--model", default="kinematic", help="vehicle model of sim/vehicle_model.py: kinematic or first_order")
    parser.add_argument(
        "--walls",
        default=WallRule.REFLECT.value,
        choices=[rule.value for rule in WallRule],
        help="what equation 1 remembers for a vehicle a wall stopped (default reflect; see StudyProtocol.walls)",
    )
    parser.add_argument("--max-steps", type=int, default=StudyProtocol.max_steps, help="step limit of a run (default 1200, the paper's)")
    parser.add_argument("--cluster", default=None, help="Dask scheduler address (e.g. tcp://127.0.0.1:8786) to run on a cluster")


def add_experiment_commands(commands) -> None:
    experiment = commands.add_parser("experiment", help="the paper's simulation study and sweeps")
    kinds = experiment.add_subparsers(dest="experiment", required=True)
    paper = kinds.add_parser("paper", help="reproduce Table I and Fig. 4 of the paper")
    _common(paper, runs=500, sizes="2-10", out="results/paper")
    from gcs.experiments.protocol import DEFAULT_READING, GOAL_SETS, READINGS

    paper.add_argument(
        "--reading", default=DEFAULT_READING, choices=list(READINGS), help=f"reading of the paper's protocol (default {DEFAULT_READING})"
    )
    paper.add_argument("--goals", default="paper", help=f"goal set ({', '.join(GOAL_SETS)}) or x,y,z;x,y,z (default paper)")
    paper.add_argument("--compare-readings", default="", help="other readings to compare beside it, comma-separated or all")
    paper.add_argument("--goal-sets", default="", help="held-out goal sets to check the claims on, comma-separated or all")
    paper.add_argument("--no-runs-csv", action="store_true", help="do not write runs.csv")
    paper.set_defaults(func=_cmd_paper)
    sweep = kinds.add_parser("sweep", help="sweep hyperparameters over the batched engine")
    sweep.add_argument("--param", action="append", required=True, help="name=start:stop:step or name=v1,v2 (repeatable)")
    _common(sweep, runs=100, sizes="3,5,10", out="results/sweep")
    sweep.set_defaults(func=_cmd_sweep)
    obstacles = kinds.add_parser("obstacles", help="the batched study over obstacle layouts (beyond the paper)")
    from gcs.experiments.layouts import OBSTACLE_LAYOUTS

    obstacles.add_argument("--layouts", default="all", help=f"comma-separated layouts: {', '.join(OBSTACLE_LAYOUTS)}, or all (default all)")
    obstacles.add_argument(
        "--no-obstacle-rule",
        action="store_true",
        help="leave the supervisor's obstacle rule out: the algorithm alone (entries are then counted)",
    )
    _common(obstacles, runs=100, sizes="5", out="results/obstacles")
    obstacles.set_defaults(func=_cmd_obstacles)
    decentralised = kinds.add_parser("decentralised", help="the same runs centralised and decentralised, under message loss and latency")
    decentralised.add_argument("--loss", type=lambda text: parse_floats(text, "--loss", high=1.0), default=[0.0, 0.05, 0.2],
                               help="message loss probabilities, comma-separated (default 0,0.05,0.2)")  # fmt: skip
    decentralised.add_argument("--latency-ms", type=lambda text: parse_floats(text, "--latency-ms"), default=[0.0, 50.0, 200.0],
                               help="latencies in ms, comma-separated (default 0,50,200)")  # fmt: skip
    decentralised.add_argument("--runs", type=int, default=100, help="runs per row (default 100)")
    decentralised.add_argument("--size", type=int, default=5, help="vehicles per run (default 5)")
    decentralised.add_argument("--algorithm", type=AlgorithmName, default=AlgorithmName.FFPSO_GRAV,
                               choices=list(AlgorithmName), help="default ffpso-grav")  # fmt: skip
    decentralised.add_argument("--comm-radius-m", type=float, default=math.inf, help="the agents' range (default unlimited)")
    decentralised.add_argument("--partitions", type=parse_partitions, default=(),
                               help="groups of agent indices that cannot hear the others, e.g. '0,1;2,3,4' (default none)")  # fmt: skip
    decentralised.add_argument("--staleness-s", type=float, default=1.0, help="neighbour data older than this is dropped (default 1)")
    decentralised.add_argument("--seed", type=int, default=1, help="study seed (default 1)")
    decentralised.add_argument("--out", default="results/decentralised", help="output folder (default results/decentralised)")
    decentralised.add_argument("--model", default="kinematic", help="vehicle model of sim/vehicle_model.py: kinematic or first_order")
    decentralised.add_argument("--walls", default=WallRule.REFLECT.value, choices=[rule.value for rule in WallRule],
                               help="what equation 1 remembers for a vehicle a wall stopped (default reflect)")  # fmt: skip
    decentralised.add_argument("--max-steps", type=int, default=StudyProtocol.max_steps, help="step limit of a run (default 1200)")
    decentralised.set_defaults(func=_cmd_decentralised)
