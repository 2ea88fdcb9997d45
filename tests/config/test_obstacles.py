"""The ``obstacles:`` section: strict parsing with key paths, and what ``flysafe validate`` refuses about obstacles."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest

from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import MissionFileError, parse_mission
from gcs.obstacles import Box, Cylinder

BASE = """
arena: {min_m: [0, 0, 0], max_m: [10, 10, 5]}
vehicles:
  - {id: a, driver: sim, initial_position_m: [1, 1, 0]}
  - {id: b, driver: sim, initial_position_m: [1, 3, 0]}
goals:
  positions_m: [[3, 5, 2.5], [8, 5, 2.5]]
takeoff: {height_m: 1.0}
"""


def mission_text(obstacles: str, base: str = BASE) -> str:
    return base + "obstacles:\n" + textwrap.indent(textwrap.dedent(obstacles).strip("\n"), "  ") + "\n"


def _written(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "accepted.yaml"
    path.write_text(text)
    return path


def problems_of(tmp_path: Path, text: str) -> list[str]:
    path = tmp_path / "mission.yaml"
    path.write_text(text)
    with pytest.raises(MissionFileError) as caught:
        load_checked_mission(path)
    return caught.value.problems


def test_boxes_and_cylinders_parse_into_named_shapes():
    config = parse_mission(
        mission_text("""
        - {name: pillar, cylinder: {center_m: [5, 5], radius_m: 0.5, z_min_m: 0, z_max_m: 5}}
        - {box: {min_m: [6, 1, 0], max_m: [7, 2, 3]}}
        """)
    )
    shapes = [item.shape(index) for index, item in enumerate(config.obstacles)]
    assert shapes == [Cylinder("pillar", (5.0, 5.0), 0.5, 0.0, 5.0), Box("obstacles[1]", (6.0, 1.0, 0.0), (7.0, 2.0, 3.0))]
    assert parse_mission(BASE).obstacles == []


def test_every_bad_obstacle_key_is_named_by_its_path():
    with pytest.raises(MissionFileError) as caught:
        parse_mission(
            mission_text("""
            - {box: {min_m: [5, 1, 1], max_m: [4, 11]}}
            - {cylinder: {center_m: [2, 2], radius_m: -0.5, z_min_m: 0, z_max_m: 2}}
            - {name: nothing}
            - {box: {min_m: [1, 1, 1], max_m: [2, 2, 2]}, cylinder: {center_m: [2, 2], radius_m: 0.5, z_min_m: 0, z_max_m: 5}}
            - {cylinder: {centre_m: [2, 2], radius_m: 0.5, z_min_m: 0, z_max_m: 5}}
            - {cylinder: {center_m: [2, 2], radius_m: 0.5, z_min_m: 3, z_max_m: 2}}
            - {box: {min_m: [3, 1, 1], max_m: [2, 2, 2]}}
            """)
        )
    assert caught.value.problems == [
        "obstacles[0].box.max_m: expected a list of 3 numbers, got [4, 11]",
        "obstacles[1].cylinder.radius_m: must be > 0, got -0.5",
        "obstacles[4].cylinder.center_m: missing (required)",
        "obstacles[4].cylinder.centre_m: unknown key (did you mean 'center_m'?)",
        "obstacles[2].box: missing: give the obstacle's shape, a box (min_m, max_m) or a cylinder (center_m, radius_m, z_min_m, z_max_m)",
        "obstacles[3].cylinder: an obstacle has one shape: give either box or cylinder, not both",
        "obstacles[5].cylinder.z_max_m: must be greater than z_min_m (3), got 2",
        "obstacles[6].box.max_m[0]: must be greater than min_m[0] (3), got 2",
    ]


def test_validate_refuses_goals_starts_and_take_offs_inside_obstacles(tmp_path):
    base = BASE.replace("[1, 3, 0]}", "[4, 4.1, 0]}").replace("[[3, 5, 2.5], [8, 5, 2.5]]", "[[3, 5, 2.5], [8.1, 8, 2]]")
    problems = problems_of(
        tmp_path,
        mission_text(
            """
            - {name: pillar, cylinder: {center_m: [4, 4], radius_m: 0.3, z_min_m: 0, z_max_m: 5}}
            - {name: lamp, box: {min_m: [0.5, 0.5, 0.6], max_m: [1.5, 1.5, 0.8]}}
            - {box: {min_m: [7.5, 7.5, 1], max_m: [8.5, 8.5, 3]}}
            """,
            base,
        ),
    )
    assert problems == [
        (
            "goals.positions_m[1]: [8.1, 8, 2] is inside obstacles[2] grown by 0.2 m "
            "(the largest vehicle radius_m plus safety.obstacle_margin_m 0.15 m): no vehicle may fly there"
        ),
        (
            "vehicles[0].initial_position_m: [1, 1, 0]: its take-off to takeoff.height_m (1 m) climbs into obstacles[1] (lamp) "
            "grown by 0.2 m (its radius_m plus safety.obstacle_margin_m 0.15 m)"
        ),
        "vehicles[1].initial_position_m: [4, 4.1, 0] is inside obstacles[0] (pillar) grown by 0.2 m (its radius_m plus safety.obstacle_margin_m 0.15 m)",
    ]


def test_validate_takes_a_simulated_vehicle_without_a_start_beside_obstacles(tmp_path):
    text = BASE.replace("  - {id: b, driver: sim, initial_position_m: [1, 3, 0]}", "  - {id: b, driver: sim}")
    path = tmp_path / "mission.yaml"
    path.write_text(mission_text("- {box: {min_m: [6, 6, 0], max_m: [7, 7, 5]}}", text))
    assert [vehicle.id for vehicle in load_checked_mission(path).vehicles] == ["a", "b"]


def test_validate_refuses_a_wall_that_cuts_a_goal_off_and_names_it(tmp_path):
    problems = problems_of(
        tmp_path,
        mission_text("""
        - {name: pillar, cylinder: {center_m: [2, 8], radius_m: 0.3, z_min_m: 0, z_max_m: 5}}
        - {name: wall, box: {min_m: [5, -1, -1], max_m: [5.5, 11, 6]}}
        """),
    )
    assert problems == [
        (
            "goals.positions_m[1]: [8, 5, 2.5] cannot be reached from vehicles[0] (a)'s take-off point [1, 1, 1]: obstacles[1] (wall) "
            "grown by 0.2 m (the largest vehicle radius_m plus safety.obstacle_margin_m 0.15 m) cut the flight volume into parts"
        )
    ]


def test_validate_asks_for_the_start_of_a_simulated_vehicle_when_a_wall_cuts_the_flight_volume_in_two(tmp_path):
    text = BASE.replace("  - {id: b, driver: sim, initial_position_m: [1, 3, 0]}", "  - {id: b, driver: sim}")
    text = text.replace("[[3, 5, 2.5], [8, 5, 2.5]]", "[[3, 5, 2.5], [2, 8, 2.5]]")  # both goals on the first vehicle's side
    low_wall = "- {name: wall, box: {min_m: [5, -1, -1], max_m: [5.5, 11, 1.5]}}"  # over it, the two halves of the floor meet
    assert [vehicle.id for vehicle in load_checked_mission(_written(tmp_path, mission_text(low_wall, text))).vehicles] == ["a", "b"]
    wall = "- {name: wall, box: {min_m: [5, -1, -1], max_m: [5.5, 11, 6]}}"
    assert problems_of(tmp_path, mission_text(wall, text)) == [
        (
            "vehicles[1].initial_position_m: missing: obstacles[0] (wall) grown by 0.2 m (the largest vehicle radius_m plus "
            "safety.obstacle_margin_m 0.15 m) cut the flight volume into parts, and a random start could fall in one "
            "vehicles[0] (a)'s take-off point cannot reach: give this vehicle its start"
        )
    ]


def test_a_wall_with_a_gap_the_vehicles_fit_through_is_accepted(tmp_path):
    path = tmp_path / "mission.yaml"
    path.write_text(
        mission_text("""
        - {name: south, box: {min_m: [5, -1, -1], max_m: [5.5, 4.5, 6]}}
        - {name: north, box: {min_m: [5, 5.5, -1], max_m: [5.5, 11, 6]}}
        """)
    )
    assert len(load_checked_mission(path).obstacles) == 2
