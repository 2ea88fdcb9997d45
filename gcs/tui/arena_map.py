"""A top-down map of the arena in text: vehicles, goals, the walls.

x runs right, y runs up (world ENU seen from above). Every vehicle is drawn
with its label (its table number: 1-9, then a-z, then ``•``) in the colour of
its flight state; two or more in one cell show ``*``. Goals are ``◎``
(the one being searched for, bright), found goals ``✓``; obstacles fill
the cells whose centre lies in their footprint with ``▒`` (vehicles and
goals are drawn over them). The cell arithmetic is vectorised, so a
thousand vehicles cost what ten do.
"""

from __future__ import annotations

import itertools
import string

import numpy as np
from rich.text import Text

from gcs.obstacles import ObstacleSet

LABELS = np.array([*string.digits[1:], *string.ascii_lowercase, "•"], dtype="<U1")
"""Labels by table row; every row past the last letter is drawn ``•``."""
CROWDED = "*"
GOAL = "◎"
FOUND = "✓"
OBSTACLE = "▒"
STYLE_OF_STATE = {
    "flying": "bold green",
    "holding": "bold cyan",
    "taking_off": "bold cyan",
    "landing": "bold yellow",
    "failsafe": "bold red",
    "stopped": "bold red reverse",
    "armed": "white",
    "landed": "dim",
    "unknown": "dim",
}


def labels_of(indices: np.ndarray) -> np.ndarray:
    """The map labels of the vehicles in table rows ``indices``."""
    return LABELS[np.minimum(np.asarray(indices, dtype=int), len(LABELS) - 1)]


def styles_of(flight_states: np.ndarray) -> np.ndarray:
    """The map style of each flight state (one lookup per distinct state, not per vehicle)."""
    distinct, inverse = np.unique(np.asarray(flight_states, dtype=str), return_inverse=True)
    return np.array([STYLE_OF_STATE.get(state, "") for state in distinct] + [""], dtype=object)[inverse]


def cells_of(
    positions_m: np.ndarray, arena_min_m: np.ndarray, arena_max_m: np.ndarray, width: int, height: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Map rows and columns of x-y positions inside a ``width`` x ``height`` interior; and which are known."""
    positions = np.asarray(positions_m, dtype=float).reshape(-1, 3)
    known = np.all(np.isfinite(positions[:, :2]), axis=1)
    low = np.asarray(arena_min_m, dtype=float)[:2]
    span = np.maximum(np.asarray(arena_max_m, dtype=float)[:2] - low, 1e-9)
    fraction = np.clip((np.where(known[:, None], positions[:, :2], low) - low) / span, 0.0, 1.0)
    columns = np.minimum((fraction[:, 0] * width).astype(int), width - 1)
    rows = (height - 1) - np.minimum((fraction[:, 1] * height).astype(int), height - 1)
    return rows, columns, known


def cell_centres(arena_min_m: np.ndarray, arena_max_m: np.ndarray, width: int, height: int) -> np.ndarray:
    """The x-y centre of every map cell ``(height, width, 2)``, row 0 at the top (the arena's high y)."""
    low = np.asarray(arena_min_m, dtype=float)[:2]
    span = np.asarray(arena_max_m, dtype=float)[:2] - low
    x = low[0] + (np.arange(width) + 0.5) * span[0] / width
    y = low[1] + (height - 1 - np.arange(height) + 0.5) * span[1] / height
    return np.stack(np.meshgrid(x, y, indexing="xy"), axis=-1)


def render_arena(
    positions_m: np.ndarray,
    flight_states: np.ndarray,
    goals_m: np.ndarray,
    goals_found: int,
    arena_min_m: np.ndarray,
    arena_max_m: np.ndarray,
    width: int,
    height: int,
    obstacles: ObstacleSet | None = None,
) -> Text:
    """The map as rich text, ``width`` x ``height`` characters including the border."""
    inner_w, inner_h = max(width - 2, 1), max(height - 2, 1)
    grid = np.full((inner_h, inner_w), " ", dtype="<U1")
    styles = np.full((inner_h, inner_w), "", dtype=object)
    if obstacles is not None and len(obstacles):
        covered = np.any(obstacles.covers_xy(cell_centres(arena_min_m, arena_max_m, inner_w, inner_h)), axis=-1)
        grid[covered] = OBSTACLE
        styles[covered] = "red"
    goal_rows, goal_columns, _ = cells_of(goals_m, arena_min_m, arena_max_m, inner_w, inner_h)
    goal_index = np.arange(len(goal_rows))
    grid[goal_rows, goal_columns] = np.where(goal_index < goals_found, FOUND, GOAL)
    styles[goal_rows, goal_columns] = np.where(goal_index == goals_found, "bold magenta", "dim magenta")
    rows, columns, known = cells_of(positions_m, arena_min_m, arena_max_m, inner_w, inner_h)
    indices = np.flatnonzero(known)
    rows, columns = rows[indices], columns[indices]
    counts = np.zeros((inner_h, inner_w), dtype=int)
    np.add.at(counts, (rows, columns), 1)
    crowded = counts[rows, columns] > 1
    grid[rows, columns] = np.where(crowded, CROWDED, labels_of(indices))
    styles[rows, columns] = np.where(crowded, "bold red", styles_of(np.asarray(flight_states, dtype=str)[indices]) if indices.size else "")
    text = Text(no_wrap=True)
    text.append("┌" + "─" * inner_w + "┐\n", style="dim")
    for row in range(inner_h):
        text.append("│", style="dim")
        for column_text, style in _runs(grid[row], styles[row]):
            text.append(column_text, style=style or None)
        text.append("│\n", style="dim")
    text.append("└" + "─" * inner_w + "┘", style="dim")
    return text


def _runs(characters: np.ndarray, styles: np.ndarray) -> list[tuple[str, str]]:
    """Consecutive characters of one style, joined (one text span each)."""
    changes = np.flatnonzero(styles[1:] != styles[:-1]) + 1
    bounds = np.concatenate([[0], changes, [len(characters)]])
    return [("".join(characters[start:end]), styles[start]) for start, end in itertools.pairwise(bounds.tolist())]
