"""The top-down map: where vehicles and goals are drawn, and how crowds and unknowns show."""

from __future__ import annotations

import numpy as np

from gcs.obstacles import Box, Cylinder, ObstacleSet
from gcs.tui.arena_map import CROWDED, FOUND, GOAL, OBSTACLE, cells_of, labels_of, render_arena

ARENA_MIN = np.zeros(3)
ARENA_MAX = np.array([10.0, 10.0, 5.0])


def lines(text) -> list[str]:
    return text.plain.split("\n")


def draw(positions, states=None, goals=((3.0, 5.0, 2.5), (7.0, 5.0, 2.5)), found=0, width=22, height=12):
    positions = np.array(positions, dtype=float).reshape(-1, 3)
    states = np.array(states if states is not None else ["flying"] * len(positions))
    return lines(render_arena(positions, states, np.array(goals), found, ARENA_MIN, ARENA_MAX, width, height))


def test_the_map_has_the_size_asked_with_a_border():
    rows = draw([])
    assert len(rows) == 12 and all(len(row) == 22 for row in rows)
    assert rows[0].startswith("┌") and rows[-1].endswith("┘") and all(row[0] == "│" for row in rows[1:-1])


def test_x_runs_right_and_y_runs_up():
    rows = draw([(0.0, 0.0, 1.0), (10.0, 10.0, 1.0)], goals=np.zeros((0, 3)))
    assert rows[-2][1] == "1", "the arena's low corner is bottom left"
    assert rows[1][-2] == "2", "the high corner is top right"


def test_vehicles_in_one_cell_show_a_crowd():
    rows = draw([(5.0, 5.0, 1.0), (5.01, 5.01, 2.0)], goals=np.zeros((0, 3)))
    assert sum(row.count(CROWDED) for row in rows) == 1
    assert not any("1" in row[1:-1] or "2" in row[1:-1] for row in rows)


def test_goals_show_found_and_searched():
    rows = draw([], found=1)
    body = "".join(rows)
    assert body.count(FOUND) == 1 and body.count(GOAL) == 1
    (row,), (column,), _ = cells_of(np.array([[3.0, 5.0, 0.0]]), ARENA_MIN, ARENA_MAX, 20, 10)
    assert rows[1 + row][1 + column] == FOUND, "the first goal, found, at x 3 m"
    assert rows[1 + row].index(GOAL) > 1 + column, "the second, searched for, right of it at x 7 m"


def test_unknown_positions_are_not_drawn_and_outside_ones_sit_on_the_edge():
    rows = draw([(np.nan, np.nan, np.nan), (-3.0, 12.0, 1.0)], goals=np.zeros((0, 3)))
    assert "1" not in "".join(rows)
    assert rows[1][1] == "2"


def test_labels_run_digits_then_letters_then_dots():
    assert labels_of(np.array([0, 8, 9, 34, 35, 999])).tolist() == ["1", "9", "a", "z", "•", "•"]


def test_a_thousand_vehicles_draw_in_one_pass():
    rng = np.random.default_rng(3)
    positions = rng.uniform(0.0, 10.0, (1000, 3))
    states = rng.choice(["flying", "holding", "landing"], 1000)
    rows = draw(positions, states, width=60, height=30)
    assert len(rows) == 30 and all(len(row) == 60 for row in rows)
    assert sum(row.count(CROWDED) + row.count("•") for row in rows) > 100


def test_obstacles_fill_their_footprint_under_vehicles_and_goals():
    pillar = Cylinder("pillar", (5.0, 5.0), 1.0, 0.0, 5.0)
    wall = Box("wall", (0.0, 9.0, 0.0), (10.0, 10.0, 5.0))
    obstacles = ObstacleSet.of([pillar, wall])
    text = render_arena(
        np.array([[5.0, 5.0, 1.0]]), np.array(["flying"]), np.array([[5.0, 9.5, 1.0]]), 0, ARENA_MIN, ARENA_MAX, 22, 12, obstacles
    )
    rows = lines(text)
    assert rows[1][1:-1].count(OBSTACLE) == 19, "the wall fills the top row but for the goal drawn over it"
    pillar_cells = sum(row.count(OBSTACLE) for row in rows[2:-1])
    assert 3 <= pillar_cells <= 8, "the pillar (2 m across in 0.5 m x 1 m cells) fills a few cells around its vehicle"
    assert "1" in "".join(rows[2:-1]) and GOAL in rows[1]
    assert lines(render_arena(np.zeros((0, 3)), np.array([]), np.zeros((0, 3)), 0, ARENA_MIN, ARENA_MAX, 22, 12)) == draw(
        [], goals=np.zeros((0, 3))
    )
