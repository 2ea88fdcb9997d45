"""Readings, goal sets and the checks on a protocol."""

import pytest

from gcs.cli import main
from gcs.experiments.protocol import (
    DEFAULT_READING,
    GOAL_SETS,
    READINGS,
    EquationUnits,
    GoalSpecError,
    StudyProtocol,
    parse_goals,
)
from gcs.experiments.variants import (
    VariantError,
    goal_set_names,
    plan_variants,
    reading_names,
)


def test_the_default_protocol_is_the_default_reading():
    assert StudyProtocol() == READINGS[DEFAULT_READING]


def test_per_step_reading_scales_every_theta_by_the_rate():
    per_step = StudyProtocol(units=EquationUnits.PER_STEP, rate_hz=10.0).algorithm_params
    assert (per_step.theta1, per_step.theta2, per_step.theta3, per_step.omega) == (10.0, 10.0, 10.0, 1.0)
    assert StudyProtocol(units="per-second").algorithm_params == StudyProtocol().params


def test_goals_by_name_or_coordinates():
    assert parse_goals("corners") == ("corners", GOAL_SETS["corners"])
    assert parse_goals(" 1,2,3 ; 4,5,1.5 ") == ("1,2,3 ; 4,5,1.5", ((1.0, 2.0, 3.0), (4.0, 5.0, 1.5)))
    for bad, message in (("1,2", "has 2 numbers"), ("a,b,c", "three numbers"), ("", "goal set"), ("nowhere", "three numbers")):
        with pytest.raises(GoalSpecError, match=message):
            parse_goals(bad)


def test_a_protocol_refuses_goals_outside_the_arena():
    with pytest.raises(ValueError, match=r"goals_m\[1\].*inside the arena"):
        StudyProtocol(goals_m=((1.0, 1.0, 1.0), (1.0, 1.0, 6.0)))


def test_variants_put_the_main_study_first_and_skip_duplicates():
    variants = plan_variants(DEFAULT_READING, "paper", GOAL_SETS["paper"], reading_names("all"), goal_set_names("paper,corners"))
    assert [(v.reading, v.goal_set) for v in variants] == [
        (DEFAULT_READING, "paper"),
        *[(name, "paper") for name in READINGS if name != DEFAULT_READING],
        (DEFAULT_READING, "corners"),
    ]
    assert variants[-1].protocol.goals_m == GOAL_SETS["corners"]
    with pytest.raises(VariantError, match="unknown goal set nowhere"):
        goal_set_names("paper,nowhere")


def test_the_cli_names_a_bad_goal(capsys):
    assert main(["experiment", "paper", "--goals", "1,2;3,4,5", "--runs", "2", "--sizes", "2"]) == 2
    assert "goal 1 ('1,2') has 2 numbers" in capsys.readouterr().err
    assert main(["experiment", "paper", "--goals", "1,2,30", "--runs", "2", "--sizes", "2"]) == 2
    assert "inside the arena" in capsys.readouterr().err
