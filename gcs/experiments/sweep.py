"""Hyperparameter sweeps over the batched engine, locally or on a Dask cluster.

A parameter is given as ``name=start:stop:step`` (stop included) or
``name=v1,v2,...``. Names are the fields of :class:`gcs.swarm.params.SwarmParams`
or the numeric fields of :class:`gcs.experiments.protocol.StudyProtocol`;
the unit suffix may be left out (``safety_distance`` = ``safety_distance_m``).
Every point of the cartesian product runs every (algorithm, size) cell with a
seed derived from the sweep seed and the cell's identity, so a cluster run
gives the same numbers as a local one.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.experiments.batch import BatchResult
from gcs.experiments.protocol import StudyProtocol
from gcs.experiments.study import Cell, make_cells, run_cells
from gcs.experiments.summary import summarise
from gcs.swarm.params import AlgorithmName, SwarmParams

UNIT_SUFFIXES = ("", "_m", "_mps", "_s", "_hz")


class SweepSpecError(ValueError):
    """A --param specification that cannot be parsed or names no parameter."""


def _numeric_fields(cls: type) -> set[str]:
    return {item.name for item in dataclasses.fields(cls) if item.type in ("float", "int", float, int)}


PARAM_FIELDS = _numeric_fields(SwarmParams)
PROTOCOL_FIELDS = _numeric_fields(StudyProtocol) - {"max_steps"}


def resolve_name(name: str) -> tuple[str, str]:
    """``(where, field)`` for a parameter name: where is "params" or "protocol"."""
    for suffix in UNIT_SUFFIXES:
        candidate = name + suffix
        if candidate in PARAM_FIELDS:
            return "params", candidate
        if candidate in PROTOCOL_FIELDS:
            return "protocol", candidate
    known = ", ".join(sorted(PARAM_FIELDS | PROTOCOL_FIELDS))
    raise SweepSpecError(f"unknown parameter {name!r}; known: {known}")


def parse_param(spec: str) -> tuple[str, list[float]]:
    """Parse ``name=start:stop:step`` or ``name=v1,v2``."""
    name, separator, values = spec.partition("=")
    if not separator or not name or not values:
        raise SweepSpecError(f"--param {spec!r}: expected name=start:stop:step or name=v1,v2,...")
    try:
        if ":" in values:
            start, stop, step = (float(part) for part in values.split(":"))
            if step <= 0 or stop < start:
                raise SweepSpecError(f"--param {spec!r}: need start <= stop and step > 0")
            count = int(np.floor((stop - start) / step + 1e-9)) + 1
            grid = [round(start + index * step, 12) for index in range(count)]
        else:
            grid = [float(part) for part in values.split(",")]
    except ValueError:
        raise SweepSpecError(f"--param {spec!r}: values must be numbers") from None
    resolve_name(name)
    return name, grid


def sweep_points(specs: Sequence[tuple[str, list[float]]]) -> list[dict[str, float]]:
    names = [name for name, _ in specs]
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*(grid for _, grid in specs))]


def apply_point(protocol: StudyProtocol, point: dict[str, float]) -> StudyProtocol:
    param_changes: dict[str, float] = {}
    protocol_changes: dict[str, float] = {}
    for name, value in point.items():
        where, field_name = resolve_name(name)
        (param_changes if where == "params" else protocol_changes)[field_name] = value
    return protocol.with_changes(**protocol_changes).with_params(**param_changes)


@dataclass(frozen=True)
class SweepRow:
    point: dict[str, float]
    summary: dict


def run_protocols(
    protocols: Sequence[StudyProtocol],
    algorithms: Sequence[AlgorithmName],
    sizes: Sequence[int],
    runs: int,
    seed: int,
    workers: int | None = None,
    executor: Executor | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
) -> list[tuple[int, dict]]:
    """Every (protocol, algorithm, size) cell: ``(index of the protocol, summary record)`` per cell.

    A cell's seed depends on the sweep seed, the cell and its protocol's index.
    """
    cells: list[Cell] = []
    for index, protocol in enumerate(protocols):
        cells += make_cells(protocol, algorithms, sizes, runs, seed, point=index)
    results = run_cells(cells, workers=workers, executor=executor, on_done=on_done)
    return [(cell.point, summarise(cell, result).to_record()) for cell, result in results]


def run_sweep(
    protocol: StudyProtocol,
    points: Sequence[dict[str, float]],
    algorithms: Sequence[AlgorithmName],
    sizes: Sequence[int],
    runs: int,
    seed: int,
    workers: int | None = None,
    executor: Executor | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
) -> list[SweepRow]:
    protocols = [apply_point(protocol, point) for point in points]
    rows = run_protocols(protocols, algorithms, sizes, runs, seed, workers, executor, on_done)
    return [SweepRow(points[index], summary) for index, summary in rows]


def write_sweep(out_dir: Path, rows: Sequence[SweepRow]) -> None:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "sweep.json").write_text(json.dumps([{"point": row.point, **row.summary} for row in rows], indent=2) + "\n")
    names = sorted({name for row in rows for name in row.point})
    columns = ["algorithm", "swarm_size", "runs", "mean_crashes", "mean_steps", "success_rate", "mean_min_separation_m"]
    with (out_dir / "sweep.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(names + columns)
        for row in rows:
            writer.writerow([row.point.get(name, "") for name in names] + [row.summary[column] for column in columns])
