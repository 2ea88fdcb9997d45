"""The obstacle study: the batched engine over named obstacle layouts around the paper's two goals.

``flysafe experiment obstacles`` runs every (layout, algorithm, swarm size)
cell and reports, per cell, the success rate, the mean steps to find both
goals, crashes between vehicles, obstacle entries (bodies touching an
obstacle: 0 with the supervisor's obstacle rule) and how many vehicle-steps
the algorithm's own command would have flown into an obstacle's zone.
Layouts keep both goals of the paper's protocol, (3, 5, 2.5) and
(7, 5, 2.5), clear of every obstacle.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path

from gcs.experiments.batch import BatchResult
from gcs.experiments.protocol import StudyProtocol
from gcs.experiments.study import Cell
from gcs.experiments.sweep import run_protocols
from gcs.obstacles import Box, Cylinder, Shape
from gcs.swarm.params import AlgorithmName

OBSTACLE_LAYOUTS: dict[str, tuple[Shape, ...]] = {
    "none": (),
    "pillars": (
        Cylinder("pillar-west", (3.0, 3.2), 0.4, 0.0, 5.0),
        Cylinder("pillar-centre", (5.0, 5.0), 0.5, 0.0, 5.0),
        Cylinder("pillar-east", (7.0, 6.8), 0.4, 0.0, 5.0),
    ),
    "no-fly-box": (Box("no-fly-box", (4.0, 4.0, 0.0), (6.0, 6.0, 5.0)),),
    "wall-with-door": (
        Box("wall-south", (4.9, 0.0, 0.0), (5.1, 4.4, 5.0)),
        Box("wall-north", (4.9, 5.6, 0.0), (5.1, 10.0, 5.0)),
    ),
    "forest": tuple(
        Cylinder(f"tree-{index + 1}", (x, y), 0.3, 0.0, 5.0)
        for index, (x, y) in enumerate([(2, 2), (2, 8), (5, 2.5), (5, 7.5), (8, 2), (8, 8), (4, 5), (6, 5)])
    ),
}
"""Named obstacle layouts; ``none`` is the paper's empty arena, for comparison."""

LAYOUT_COLUMNS = (
    "layout",
    "algorithm",
    "swarm_size",
    "runs",
    "success_rate",
    "mean_steps",
    "mean_crashes",
    "obstacle_entries",
    "obstacle_would_enter",
)


class LayoutSpecError(ValueError):
    """A --layouts value that names no layout."""


def parse_layouts(text: str) -> list[str]:
    """Layout names from ``a,b`` or ``all``."""
    names = list(OBSTACLE_LAYOUTS) if text.strip() == "all" else [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in OBSTACLE_LAYOUTS]
    if unknown or not names:
        raise LayoutSpecError(f"--layouts {text!r}: choose from {', '.join(OBSTACLE_LAYOUTS)} (or all)")
    return names


@dataclass(frozen=True)
class LayoutRow:
    layout: str
    summary: dict

    def to_record(self) -> dict:
        return {"layout": self.layout, **self.summary}


def run_layouts(
    protocol: StudyProtocol,
    layouts: Sequence[str],
    algorithms: Sequence[AlgorithmName],
    sizes: Sequence[int],
    runs: int,
    seed: int,
    workers: int | None = None,
    executor: Executor | None = None,
    on_done: Callable[[Cell, BatchResult], None] | None = None,
) -> list[LayoutRow]:
    """Every (layout, algorithm, size) cell (:func:`gcs.experiments.sweep.run_protocols`); seeds follow the layout's place."""
    protocols = [protocol.with_changes(obstacles=OBSTACLE_LAYOUTS[name]) for name in layouts]
    rows = run_protocols(protocols, algorithms, sizes, runs, seed, workers, executor, on_done)
    return [LayoutRow(layouts[index], summary) for index, summary in rows]


def layout_table(rows: Sequence[LayoutRow]) -> str:
    """The rows as a Markdown table of :data:`LAYOUT_COLUMNS`."""
    header = "| " + " | ".join(LAYOUT_COLUMNS) + " |"
    lines = [header, "|" + "---|" * len(LAYOUT_COLUMNS)]
    for row in rows:
        record = row.to_record()
        cells = [_shown(record.get(column)) for column in LAYOUT_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _shown(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def write_layouts(out_dir: Path, rows: Sequence[LayoutRow]) -> None:
    """``obstacles.json`` (every summary field), ``obstacles.csv`` and ``obstacles.md`` (the table's columns)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "obstacles.json").write_text(json.dumps([row.to_record() for row in rows], indent=2) + "\n")
    with (out_dir / "obstacles.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(LAYOUT_COLUMNS)
        for row in rows:
            record = row.to_record()
            writer.writerow(["" if record.get(column) is None else record.get(column) for column in LAYOUT_COLUMNS])
    (out_dir / "obstacles.md").write_text(layout_table(rows) + "\n")
