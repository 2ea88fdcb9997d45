"""Every kind of bad mission file gives a problem line naming its key path."""

from __future__ import annotations

import textwrap
from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import BaseModel, ValidationError

from gcs.config.loader import MissionFileError, _rule_lines, load_mission, parse_mission
from gcs.config.models import AlgorithmName, MissionConfig
from mocap.errors import SettingsError
from mocap.transport import ZenohFields, ZenohSettings

VALID = """\
name: test
seed: 3
arena:
  max_m: [10, 10, 5]
vehicles:
  - {id: a, driver: sim}
  - {id: b, driver: sim}
goals:
  positions_m: [[3, 5, 2.5]]
"""


def problems_of(text: str) -> list[str]:
    with pytest.raises(MissionFileError) as caught:
        parse_mission(textwrap.dedent(text), "test.yaml")
    assert caught.value.source == "test.yaml"
    return caught.value.problems


def with_lines(*extra: str) -> str:
    return VALID + "\n".join(extra) + "\n"


def test_valid_text_gives_a_mission() -> None:
    mission = parse_mission(VALID)
    assert isinstance(mission, MissionConfig)
    assert mission.name == "test"
    assert mission.seed == 3
    assert [vehicle.id for vehicle in mission.vehicles] == ["a", "b"]
    assert mission.goals.positions_m == [(3.0, 5.0, 2.5)]


def test_unknown_key_suggests_the_close_field_name() -> None:
    assert problems_of(with_lines("algorithm: {omga: 0.5}")) == ["algorithm.omga: unknown key (did you mean 'omega'?)"]


def test_unknown_key_without_a_close_name_lists_the_allowed_keys() -> None:
    [problem] = problems_of(with_lines("loop: {zzz: 1}"))
    assert problem == "loop.zzz: unknown key (allowed: rate_hz, max_steps)"


def test_key_in_the_wrong_section_names_its_section() -> None:
    assert problems_of(with_lines("rate_hz: 20")) == ["rate_hz: unknown key here (it belongs under 'loop' or 'mocap.simulate')"]
    assert problems_of(with_lines("detection_radius_m: 1")) == ["detection_radius_m: unknown key here (it belongs under 'goals')"]


def test_an_entry_of_a_list_lists_its_own_keys_not_a_section_elsewhere() -> None:
    text = VALID + "obstacles:\n  - box: {min_m: [4, 4, 0], max_m: [5, 5, 5], radius_m: 1}\n"
    assert problems_of(text) == ["obstacles[0].box.radius_m: unknown key (allowed: min_m, max_m)"]


def test_unknown_key_in_a_list_entry() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: b, driver: sim, adress: x}")
    assert problems_of(text) == ["vehicles[1].adress: unknown key (did you mean 'address'?)"]


def test_wrong_type_names_what_was_expected() -> None:
    text = VALID.replace("max_m: [10, 10, 5]", "max_m: ten")
    assert problems_of(text) == ["arena.max_m: expected a list of 3 numbers, got 'ten'"]


def test_vector_of_the_wrong_length() -> None:
    text = VALID.replace("max_m: [10, 10, 5]", "max_m: [10, 10]")
    assert problems_of(text) == ["arena.max_m: expected a list of 3 numbers, got [10, 10]"]


def test_bad_number_inside_a_vector_names_its_index() -> None:
    text = VALID.replace("[[3, 5, 2.5]]", "[[3, five, 2.5]]")
    assert problems_of(text) == ["goals.positions_m[0][1]: expected a number, got 'five'"]


def test_enum_value_with_a_typo_suggests_the_value() -> None:
    [problem] = problems_of(with_lines("algorithm: {name: ffpso_grav}"))
    allowed = ", ".join(repr(name.value) for name in AlgorithmName)
    assert problem == f"algorithm.name: expected one of {allowed}, got 'ffpso_grav' (did you mean 'ffpso-grav'?)"


def test_whole_number_expected() -> None:
    assert problems_of(with_lines("loop: {max_steps: 1.5}")) == ["loop.max_steps: expected a whole number, got 1.5"]


def test_goal_outside_the_arena() -> None:
    text = VALID.replace("[[3, 5, 2.5]]", "[[3, 5, 2.5], [3, 5, 9]]")
    assert problems_of(text) == ["goals.positions_m[1]: [3, 5, 9] is outside the arena [0,0,0]..[10,10,5]"]


def test_negative_distance() -> None:
    assert problems_of(with_lines("safety: {geofence_margin_m: -1}")) == ["safety.geofence_margin_m: must be >= 0, got -1"]


def test_zero_where_positive_required_in_a_nested_section() -> None:
    assert problems_of(with_lines("safety: {downdraft: {radius_m: 0}}")) == ["safety.downdraft.radius_m: must be > 0, got 0"]


def test_missing_vehicles_list() -> None:
    text = VALID.replace("vehicles:\n  - {id: a, driver: sim}\n  - {id: b, driver: sim}\n", "")
    assert problems_of(text) == ["vehicles: missing (required)"]


def test_empty_vehicle_list() -> None:
    text = VALID.replace("vehicles:\n  - {id: a, driver: sim}\n  - {id: b, driver: sim}\n", "vehicles: []\n")
    assert problems_of(text) == ["vehicles: must have at least 1 item, got an empty list"]


def test_vehicle_without_a_driver() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: b}")
    assert problems_of(text) == ["vehicles[1].driver: missing (required)"]


def test_duplicate_vehicle_ids() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: a, driver: sim}")
    assert problems_of(text) == ["vehicles[1].id: 'a' is used twice (first by vehicles[0])"]


def test_vehicle_id_with_a_space() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: 'b 2', driver: sim}")
    assert problems_of(text) == ["vehicles[1].id: may contain only letters, digits, '_', '.' and '-', got 'b 2'"]


def test_initial_position_outside_the_arena() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: b, driver: sim, initial_position_m: [11, 1, 0]}")
    assert problems_of(text) == ["vehicles[1].initial_position_m: [11, 1, 0] is outside the arena [0,0,0]..[10,10,5]"]


def test_takeoff_above_the_arena() -> None:
    assert problems_of(with_lines("takeoff: {height_m: 6}")) == ["takeoff.height_m: must be at most the arena height (5 m), got 6"]


def test_arena_max_not_above_min() -> None:
    text = VALID.replace("max_m: [10, 10, 5]", "max_m: [10, 10, 5]\n  min_m: [0, 0, 5]")
    assert problems_of(text) == ["arena.max_m[2]: must be greater than arena.min_m[2] (5), got 5"]


def test_unknown_log_path_placeholder() -> None:
    [problem] = problems_of(with_lines("log: {path: 'logs/{date}.mcap'}"))
    assert problem == "log.path: unknown placeholder '{date}' (allowed: {name}, {time})"


def test_non_text_key() -> None:
    assert problems_of(with_lines("5: x")) == ["(top level): key 5 must be text"]


def test_every_problem_of_a_file_is_reported_at_once() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: b}").replace("[[3, 5, 2.5]]", "[[3, 5, 9]]")
    text += "algorithm: {omga: 1}\nsafety: {max_speed_mps: -2}\n"
    assert problems_of(text) == [
        "vehicles[1].driver: missing (required)",
        "algorithm.omga: unknown key (did you mean 'omega'?)",
        "safety.max_speed_mps: must be > 0, got -2",
        "goals.positions_m[0]: [3, 5, 9] is outside the arena [0,0,0]..[10,10,5]",
    ]


def test_duplicate_yaml_key_names_path_and_lines() -> None:
    text = VALID + "safety:\n  max_speed_mps: 1.0\n  floor_m: 0.3\n  max_speed_mps: 2.0\n"
    assert problems_of(text) == ["safety.max_speed_mps: duplicate key (line 13, column 3; first set on line 11)"]


def test_duplicate_top_level_key() -> None:
    assert problems_of(VALID + "seed: 4\n") == ["seed: duplicate key (line 10, column 1; first set on line 2)"]


def test_duplicate_key_inside_a_list_entry() -> None:
    text = VALID.replace("{id: b, driver: sim}", "{id: b, driver: sim, driver: px4}")
    [problem] = problems_of(text)
    assert problem.startswith("vehicles[1].driver: duplicate key (line 7, column ")


def test_merge_keys_are_not_duplicates() -> None:
    text = VALID.replace("- {id: b, driver: sim}", "- &b {id: b, driver: sim}\n  - {<<: *b, id: c}")
    assert [vehicle.id for vehicle in parse_mission(text).vehicles] == ["a", "b", "c"]


def test_yaml_syntax_error_names_line_and_column() -> None:
    [problem] = problems_of("arena:\n  max_m: [10, 10, 5\nvehicles: []\n")
    assert problem.startswith("line 3, column 9: invalid YAML: ")
    assert "flow sequence started on line 2" in problem


def test_bad_indentation_names_its_line() -> None:
    [problem] = problems_of("arena:\n  max_m: [1, 2, 3]\n   min_m: [0, 0, 0]\n")
    assert problem.startswith("line 3, column 4: invalid YAML: ")


def test_python_tags_are_refused() -> None:
    [problem] = problems_of("name: !!python/object/apply:os.getcwd []\n")
    assert problem.startswith("line 1, column 7: invalid YAML: could not determine a constructor")


@pytest.mark.parametrize("text", ["", "\n\n", "# just a comment\n"])
def test_empty_file(text: str) -> None:
    assert problems_of(text) == ["the file is empty; expected a mapping with at least arena, vehicles and goals"]


@pytest.mark.parametrize(("text", "shown"), [("- 1\n- 2\n", "[1, 2]"), ("just words\n", "'just words'"), ("42\n", "42")])
def test_top_level_not_a_mapping(text: str, shown: str) -> None:
    assert problems_of(text) == [f"(top level): expected a mapping of mission keys (arena, vehicles, goals, ...), got {shown}"]


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.yaml"
    with pytest.raises(MissionFileError) as caught:
        load_mission(path)
    assert caught.value.problems == ["file not found"]
    assert caught.value.source == str(path)
    assert str(caught.value) == f"{path}: 1 problem in the mission file"


def test_directory_instead_of_a_file(tmp_path: Path) -> None:
    with pytest.raises(MissionFileError) as caught:
        load_mission(tmp_path)
    assert caught.value.problems == ["is a directory, expected a mission YAML file"]


def test_binary_file(tmp_path: Path) -> None:
    path = tmp_path / "mission.yaml"
    path.write_bytes(b"name: x\n\xff\xfe\x00")
    with pytest.raises(MissionFileError) as caught:
        load_mission(path)
    assert caught.value.problems == ["not a UTF-8 text file (undecodable byte at offset 8)"]


def test_load_mission_reads_a_file(tmp_path: Path) -> None:
    path = tmp_path / "mission.yaml"
    path.write_text(VALID, encoding="utf-8")
    assert load_mission(path) == parse_mission(VALID)


def test_report_lists_every_problem() -> None:
    with pytest.raises(MissionFileError) as caught:
        parse_mission(VALID.replace("{id: b, driver: sim}", "{id: b}").replace("seed: 3", "seed: -1"), "m.yaml")
    assert caught.value.report() == "\n  ".join(
        ["m.yaml: 2 problems in the mission file:", "seed: must be >= 0, got -1", "vehicles[1].driver: missing (required)"]
    )


@settings(max_examples=150, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("abz:-[]{},'\"&*!#|> \n\t0159.")), max_size=80))
def test_any_text_gives_a_mission_or_a_mission_file_error(text: str) -> None:
    try:
        parse_mission(text)
    except MissionFileError as error:
        assert error.problems
        assert all(isinstance(problem, str) and problem for problem in error.problems)


@settings(max_examples=100, deadline=None)
@given(
    key=st.sampled_from(["seed", "name", "arena", "vehicles", "goals", "algorithm", "safety", "loop", "takeoff", "log", "pose_source"]),
    value=st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-5, 5),
        st.floats(allow_nan=True),
        st.text(max_size=5),
        st.lists(st.integers(-3, 12), max_size=4),
        st.dictionaries(st.sampled_from(["max_m", "x", "omega", "id"]), st.integers(-1, 3), max_size=2),
    ),
)
def test_any_value_in_any_section_gives_a_mission_or_an_error(key: str, value: object) -> None:
    document = {**yaml.safe_load(VALID), key: value}
    try:
        parse_mission(yaml.safe_dump(document))
    except MissionFileError as error:
        assert error.problems
        assert all(problem.split(":")[0] for problem in error.problems)


# --------------------------------------------------------------------------- mocap.zenoh, a mocap dataclass


def test_zenoh_section_is_the_transports_fields_with_lists_as_tuples() -> None:
    mission = parse_mission(with_lines("mocap: {zenoh: {connect: ['tcp/127.0.0.1:7500'], multicast_scouting: false}}"))
    assert isinstance(mission.mocap.zenoh, ZenohFields)
    assert mission.mocap.zenoh.connect == ("tcp/127.0.0.1:7500",)
    assert mission.mocap.zenoh.listen == ()


def test_unknown_zenoh_key_suggests_the_close_field_name() -> None:
    assert problems_of(with_lines("mocap: {zenoh: {conect: ['tcp/127.0.0.1:7447']}}")) == [
        "mocap.zenoh.conect: unknown key (did you mean 'connect'?)"
    ]


def test_zenoh_values_of_the_wrong_type_name_their_key() -> None:
    problems = problems_of(with_lines("mocap: {zenoh: {mode: flying, listen: abc, connect: [5], tls_mutual: maybe}}"))
    assert sorted(problems) == [
        "mocap.zenoh.connect[0]: expected text, got 5",
        "mocap.zenoh.listen: expected a list, got 'abc'",
        "mocap.zenoh.mode: expected one of 'peer', 'client', got 'flying'",
        "mocap.zenoh.tls_mutual: expected true or false, got 'maybe'",
    ]
    assert problems_of(with_lines("mocap: {zenoh: 5}")) == ["mocap.zenoh: expected a mapping, got 5"]


def test_a_sections_own_check_gets_the_sections_path() -> None:
    class Section(BaseModel):
        zenoh: ZenohSettings

    with pytest.raises(ValidationError) as caught:
        Section.model_validate({"zenoh": {"mode": "client", "listen": []}})  # ZenohSettings.__post_init__ refuses it
    (error,) = caught.value.errors(include_url=False)
    assert error["type"] == "value_error"
    assert isinstance(error["ctx"]["error"], SettingsError)
    assert _rule_lines(error) == ["zenoh.connect: client mode needs at least one connect endpoint or a router"]
