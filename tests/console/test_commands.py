"""Operator commands and the mission description: built, checked, and carried as records."""

import math
from pathlib import Path

import pytest

from gcs.config.loader import load_mission
from gcs.console.commands import VEHICLE_KINDS, CommandError, CommandKind, CommandResult, OperatorCommand
from gcs.console.link import MissionDescription

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"

EVERY_COMMAND = [
    OperatorCommand.land_all(),
    OperatorCommand.emergency_stop(),
    OperatorCommand.land("sim2"),
    OperatorCommand.hold("sim2"),
    OperatorCommand.resume("sim2"),
    OperatorCommand.pause_search(),
    OperatorCommand.resume_search(),
    OperatorCommand.set_goal(2, (1.0, 2.0, 1.5)),
]


def test_there_is_a_builder_for_every_kind_and_each_command_survives_its_record():
    assert {command.kind for command in EVERY_COMMAND} == set(CommandKind)
    for command in EVERY_COMMAND:
        assert OperatorCommand.from_record(command.to_record()) == command
        assert (command.vehicle_id is not None) == (command.kind in VEHICLE_KINDS)


def test_descriptions_name_the_vehicle_and_the_goal_as_the_operator_counts_them():
    assert OperatorCommand.land("sim2").describe() == "land sim2"
    assert OperatorCommand.land_all().describe() == "land all"
    assert OperatorCommand.set_goal(2, (1.0, 2.0, 1.5)).describe() == "set goal 3 to (1.00, 2.00, 1.50) m"
    refused = CommandResult(OperatorCommand.hold("sim4"), False, "sim4 is not flying", 3.0)
    assert refused.describe() == "hold sim4 refused: sim4 is not flying"
    assert CommandResult(OperatorCommand.hold("sim4"), True, "", 3.0).describe() == "hold sim4"


def test_a_command_result_survives_its_record_and_a_bad_one_is_refused():
    result = CommandResult(OperatorCommand.set_goal(1, (2.0, 2.0, 1.0)), False, "goal 2 was already found", 12.5)
    assert CommandResult.from_record(result.to_record()) == result
    with pytest.raises(CommandError, match="accepted: expected true or false"):
        CommandResult.from_record({"command": {"kind": "land_all"}, "accepted": "yes"})
    with pytest.raises(CommandError, match="a 'command' mapping"):
        CommandResult.from_record({"accepted": True})


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: OperatorCommand(CommandKind.LAND), "land: needs a vehicle id"),
        (lambda: OperatorCommand(CommandKind.LAND, vehicle_id=""), "the vehicle id is empty"),
        (lambda: OperatorCommand(CommandKind.LAND_ALL, vehicle_id="sim1"), "land_all: takes no vehicle id"),
        (lambda: OperatorCommand(CommandKind.SET_GOAL, goal_index=0), "needs a goal index and a position"),
        (lambda: OperatorCommand.set_goal(-1, (1.0, 1.0, 1.0)), "goal index must be >= 0"),
        (lambda: OperatorCommand.set_goal(0, (1.0, math.nan, 1.0)), "three finite numbers"),
        (lambda: OperatorCommand(CommandKind.PAUSE_SEARCH, goal_index=1), "pause_search: takes no goal"),
    ],
)
def test_a_malformed_command_is_a_clear_error(build, message):
    with pytest.raises(CommandError, match=message):
        build()


@pytest.mark.parametrize(
    ("record", "message"),
    [
        ({"kind": "fly_away"}, "kind: expected one of land_all, emergency_stop"),
        ({"kind": "land", "vehicle_id": "sim1", "speed": 3}, "unknown operator command field"),
        ({"kind": "set_goal", "goal_index": 0, "position_m": [1.0, 2.0]}, "position_m: expected three numbers"),
        ({"kind": "set_goal", "goal_index": 0, "position_m": ["a", 2.0, 1.0]}, "bad operator command"),
        ("land", "must be a mapping"),
    ],
)
def test_a_malformed_record_is_refused_naming_the_field(record, message):
    with pytest.raises(CommandError, match=message):
        OperatorCommand.from_record(record)


def test_the_description_of_a_mission_has_its_fence_goals_and_thresholds_and_survives_its_record():
    config = load_mission(EXAMPLE)
    description = MissionDescription.of_config(config)
    assert description.vehicle_ids == ("sim1", "sim2", "sim3", "sim4", "sim5")
    assert description.fence_min_m == (0.2, 0.2, 0.3) and description.fence_max_m == (9.8, 9.8, 4.8)
    assert description.goals_m == ((3.0, 5.0, 2.5), (7.0, 5.0, 2.5))
    assert description.thresholds.battery == config.safety.battery
    assert MissionDescription.from_record(description.to_record()) == description
    assert description.goal_problem((5.0, 5.0, 2.0)) is None
    assert description.goal_problem((5.0, 5.0, 0.1)) == "z 0.10 m is below the floor margin (z must be within 0.30 .. 4.80 m)"
    assert description.goal_problem((9.9, 5.0, 2.0)) == "x 9.90 m is outside the fence (x must be within 0.20 .. 9.80 m)"


def test_the_description_carries_the_obstacles_and_refuses_a_goal_inside_one():
    config = load_mission(EXAMPLE.with_name("sim-obstacles.yaml"))
    description = MissionDescription.of_config(config)
    assert [shape.name for shape in description.obstacles] == ["pillar-west", "pillar-centre", "no-fly-box"]
    assert MissionDescription.from_record(description.to_record()) == description
    assert description.goal_problem((5.0, 5.2, 2.0)) == "inside the obstacle pillar-centre"
    assert description.goal_problem((3.0, 5.0, 2.5)) is None
