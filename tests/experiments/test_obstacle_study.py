"""The batched study with obstacles: starts outside them, no entry with the obstacle rule, and the layout sweep."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.experiments.batch import run_batch
from gcs.experiments.layouts import OBSTACLE_LAYOUTS, LayoutSpecError, parse_layouts
from gcs.experiments.obstacle_course import ObstacleCourse
from gcs.experiments.protocol import StudyProtocol
from gcs.obstacles import Box, ObstacleSet
from gcs.swarm.params import AlgorithmName
from gcs.swarm.streams import RunStreams

PILLARS = StudyProtocol(obstacles=OBSTACLE_LAYOUTS["pillars"], max_steps=300)


@pytest.mark.parametrize("algorithm", [AlgorithmName.PSO, AlgorithmName.FFPSO_LIN])
def test_with_the_obstacle_rule_no_body_ever_touches_an_obstacle(algorithm):
    result = run_batch(PILLARS, algorithm, 5, 12, seed=3)
    assert result.obstacle_entries is not None and result.obstacle_would_enter is not None
    assert result.obstacle_entries.sum() == 0
    if algorithm is AlgorithmName.PSO:
        assert result.obstacle_would_enter.sum() > 0, "PSO alone flies at the pillars: the rule has work to do"


def test_the_algorithm_alone_enters_and_is_counted():
    alone = run_batch(PILLARS.with_changes(obstacle_rule=False), AlgorithmName.PSO, 5, 12, seed=3)
    assert alone.obstacle_entries.sum() > 0


def test_a_run_is_the_same_alone_and_in_a_batch_with_obstacles():
    batch = run_batch(PILLARS, AlgorithmName.FFPSO_GRAV, 4, 6, seed=11)
    alone = run_batch(PILLARS, AlgorithmName.FFPSO_GRAV, 4, 1, seed=11, first_run=4)
    assert np.array_equal(batch.steps_to_goal[4:5], alone.steps_to_goal)
    assert np.array_equal(batch.obstacle_would_enter[4:5], alone.obstacle_would_enter)


def test_no_obstacles_leave_the_paper_study_as_it_was():
    result = run_batch(StudyProtocol(max_steps=50), AlgorithmName.FFPSO_GRAV, 3, 4, seed=1)
    assert result.obstacle_entries is None and result.obstacle_would_enter is None


def test_starts_are_drawn_outside_the_zones():
    wall = ObstacleSet.of([Box("block", (0.0, 0.0, 0.0), (10.0, 3.0, 5.0))])  # 30 % of the arena
    course = ObstacleCourse.of(wall, 0.015, 0.05, 0.1, True, 0.3)
    starts = course.starts(RunStreams.for_runs(5, 20), np.full(3, 0.015), np.array([9.985, 9.985, 4.985]), 6)
    assert starts.shape == (20, 6, 3)
    assert not course.zones.inside(starts).any()


def test_a_goal_inside_an_obstacle_is_refused_by_the_protocol():
    with pytest.raises(ValueError, match=r"goals_m\[1\].*inside the obstacle block"):
        StudyProtocol(obstacles=(Box("block", (6.5, 4.5, 2.0), (7.5, 5.5, 3.0)),))


def test_layout_names_are_checked():
    assert parse_layouts("pillars, forest") == ["pillars", "forest"]
    assert parse_layouts("all") == list(OBSTACLE_LAYOUTS)
    with pytest.raises(LayoutSpecError, match="choose from none, pillars"):
        parse_layouts("pillar")


def test_flysafe_experiment_obstacles_writes_its_table(tmp_path, capsys):
    out = tmp_path / "obstacles"
    arguments = ["experiment", "obstacles", "--layouts", "none,pillars", "--runs", "3", "--sizes", "4", "--max-steps", "80"]
    assert main([*arguments, "--algorithms", "ffpso-grav", "--workers", "1", "--out", str(out)]) == 0
    rows = json.loads((out / "obstacles.json").read_text())
    assert [(row["layout"], row["algorithm"]) for row in rows] == [("none", "ffpso-grav"), ("pillars", "ffpso-grav")]
    assert rows[0]["obstacle_entries"] is None and rows[1]["obstacle_entries"] == 0
    assert (out / "obstacles.csv").read_text().startswith("layout,algorithm,swarm_size")
    assert "| pillars | ffpso-grav | 4 | 3 |" in capsys.readouterr().out
    assert main(["experiment", "obstacles", "--layouts", "nowhere", "--out", str(out)]) == 2
