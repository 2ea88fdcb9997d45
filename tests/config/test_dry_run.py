"""``flysafe validate`` refuses, by key path and with exit code 2, what ``flysafe run`` would refuse or crash on."""

from __future__ import annotations

import pytest

from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import MissionFileError
from tests.config.dry_run_cases import base_mission, lines_at, mavlink, merged, validate, write


def refused(tmp_path, capsys, changes: dict, key_path: str, *flags: str) -> list[str]:
    """Validate the base mission with ``changes``: exit code 2, and the lines at ``key_path``."""
    code, lines, out = validate(tmp_path, capsys, merged(base_mission(), changes), *flags)
    assert code == 2, out
    found = lines_at(lines, key_path)
    assert found, f"no line at {key_path!r} in {lines}"
    return found


def test_the_base_mission_validates(tmp_path, capsys) -> None:
    code, lines, out = validate(tmp_path, capsys, base_mission())
    assert (code, lines) == (0, [])
    assert ": ok (2 vehicles, 1 goals" in out


# --------------------------------------------------------------------------- the fence


def test_a_margin_wider_than_the_arena_leaves_no_fence(tmp_path, capsys) -> None:
    lines = refused(tmp_path, capsys, {"safety": {"geofence_margin_m": 2.5}}, "safety.geofence_margin_m")
    assert [line.split(" leaves ")[1] for line in lines] == [
        "no room along x (the arena is 4 m across)",
        "no room along y (the arena is 4 m across)",
        "no room along z (the arena is 3 m high)",
    ]


def test_a_margin_whose_fence_top_is_below_the_takeoff(tmp_path, capsys) -> None:
    changes = {
        "safety": {"geofence_margin_m": 1.2},
        "takeoff": {"height_m": 2.0},
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [1.5, 1.5, 0]},
            {"id": "b", "driver": "sim", "initial_position_m": [2.5, 2.5, 0]},
        ],
    }
    (line,) = refused(tmp_path, capsys, changes, "safety.geofence_margin_m")
    assert "below takeoff.height_m (2 m)" in line and "1.8 m" in line


@pytest.mark.parametrize("floor_m", [1.5, 2.0])
def test_a_floor_at_or_above_the_ceiling(tmp_path, capsys, floor_m: float) -> None:
    lines = refused(tmp_path, capsys, {"safety": {"floor_m": floor_m, "ceiling_m": 1.5}}, "safety.floor_m")
    assert any("must be below safety.ceiling_m (1.5 m)" in line for line in lines)


def test_a_floor_above_the_arena(tmp_path, capsys) -> None:
    lines = refused(tmp_path, capsys, {"safety": {"floor_m": 3.5}}, "safety.floor_m")
    assert any("not below the arena top (3 m above its floor)" in line for line in lines)


def test_a_ceiling_above_the_arena(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"safety": {"ceiling_m": 4.0}}, "safety.ceiling_m")
    assert "above the arena top" in line


def test_a_ceiling_below_the_takeoff_height(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"safety": {"ceiling_m": 0.8}, "goals": {"positions_m": [[2, 2, 0.5]]}}, "safety.ceiling_m")
    assert "below takeoff.height_m (1 m)" in line


def test_a_takeoff_below_the_floor(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"safety": {"floor_m": 1.2}}, "takeoff.height_m")
    assert "below the geofence bottom (1.2 m above the arena floor, set by safety.floor_m)" in line


def test_the_fence_is_measured_from_the_arena_floor(tmp_path, capsys) -> None:
    raised = {
        "arena": {"min_m": [0, 0, 10], "max_m": [4, 4, 13]},
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [1, 1, 10]},
            {"id": "b", "driver": "sim", "initial_position_m": [3, 3, 10]},
        ],
        "goals": {"positions_m": [[2, 2, 11.5]]},
        "safety": {"ceiling_m": 2.0},
    }
    code, lines, _ = validate(tmp_path, capsys, merged(base_mission(), raised))
    assert (code, lines) == (0, [])


# --------------------------------------------------------------------------- starts and goals


def test_a_start_in_another_vehicles_downdraft_column_names_both(tmp_path, capsys) -> None:
    changes = {
        "safety": {"separation_m": 0.1},
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [1, 1, 0]},
            {"id": "b", "driver": "sim", "initial_position_m": [1.2, 1, 0]},
        ],
    }
    (line,) = refused(tmp_path, capsys, changes, "vehicles[1].initial_position_m")
    assert "b starts 0.2 m horizontally from vehicles[0] (a), inside its downdraft column (safety.downdraft.radius_m 0.3 m)" in line
    changes["safety"]["downdraft"] = {"enabled": False}
    code, lines, _ = validate(tmp_path, capsys, merged(base_mission(), changes))
    assert (code, lines) == (0, [])


def test_two_starts_closer_than_the_separation_distance(tmp_path, capsys) -> None:
    changes = {
        "safety": {"downdraft": {"enabled": False}},
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [1, 1, 0]},
            {"id": "b", "driver": "sim", "initial_position_m": [1.05, 1, 0]},
        ],
    }
    (line,) = refused(tmp_path, capsys, changes, "vehicles[1].initial_position_m")
    assert "b starts 0.05 m from vehicles[0] (a), closer than the separation distance 0.4 m (the algorithm's safety distance)" in line
    assert "their bodies overlap" in line


def test_a_start_outside_the_fence_in_x_y(tmp_path, capsys) -> None:
    changes = {
        "vehicles": [
            {"id": "a", "driver": "sim", "initial_position_m": [0.1, 1, 0]},
            {"id": "b", "driver": "sim", "initial_position_m": [3, 3, 0]},
        ]
    }
    (line,) = refused(tmp_path, capsys, changes, "vehicles[0].initial_position_m")
    assert "outside the geofence in x/y" in line


@pytest.mark.parametrize(
    ("goal", "changes", "why"),
    [
        ([2, 2, 0.1], {}, "below the fence bottom (0.3 m above the arena floor, set by safety.floor_m)"),
        ([2, 2, 2.5], {"ceiling_m": 2.0}, "above the fence top (2 m above the arena floor, set by safety.ceiling_m)"),
        ([2, 2, 2.9], {}, "above the fence top (2.8 m above the arena floor, set by safety.geofence_margin_m)"),
        ([0.1, 2, 1], {}, "within safety.geofence_margin_m (0.2 m) of the arena's side"),
    ],
)
def test_a_goal_outside_the_fence(tmp_path, capsys, goal: list, changes: dict, why: str) -> None:
    (line,) = refused(tmp_path, capsys, {"goals": {"positions_m": [[2, 2, 1.5], goal]}, "safety": changes}, "goals.positions_m[1]")
    assert why in line


def test_a_goal_outside_the_arena_is_said_once(tmp_path, capsys) -> None:
    code, lines, _ = validate(tmp_path, capsys, merged(base_mission(), {"goals": {"positions_m": [[2, 2, 9]]}}))
    assert code == 2 and len(lines_at(lines, "goals.positions_m[0]")) == 1


# --------------------------------------------------------------------------- battery and preflight


@pytest.mark.parametrize(
    ("battery", "key_path", "text"),
    [
        ({"critical_v_per_cell": 3.6}, "safety.battery.critical_v_per_cell", "3.6 V must be below low_v_per_cell (3.5 V)"),
        ({"low_fraction": 0.6}, "safety.battery.low_fraction", "0.6 must be below takeoff_fraction (0.5)"),
        ({"low_v_per_cell": None, "critical_v_per_cell": 3.9}, "safety.battery.critical_v_per_cell", "below takeoff_v_per_cell (3.8 V)"),
        ({"takeoff_v_per_cell": 4.5}, "safety.battery.takeoff_v_per_cell", "preflight could never pass"),
    ],
)
def test_battery_thresholds_out_of_order_or_out_of_reach(tmp_path, capsys, battery: dict, key_path: str, text: str) -> None:
    (line,) = refused(tmp_path, capsys, {"safety": {"battery": battery}}, key_path)
    assert text in line


def test_battery_thresholds_are_not_checked_when_the_battery_rule_is_off(tmp_path, capsys) -> None:
    code, lines, _ = validate(
        tmp_path, capsys, merged(base_mission(), {"safety": {"battery": {"enabled": False, "critical_v_per_cell": 3.9}}})
    )
    assert (code, lines) == (0, [])


def test_simulated_vehicles_counted_with_more_cells_than_the_simulator_has(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"safety": {"battery": {"cells": 3}}}, "safety.battery.cells")
    assert "1.4 V per cell" in line and line.endswith("preflight could never pass a, b")
    mission = base_mission()
    mission["vehicles"][1]["battery_cells"] = 2
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2 and lines_at(lines, "vehicles[1].battery_cells")


def test_a_preflight_link_threshold_below_the_degraded_one(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"preflight": {"min_link_quality": 0.3}}, "preflight.min_link_quality")
    assert "below safety.link.degraded_quality (0.5)" in line
    code, _, _ = validate(tmp_path, capsys, merged(base_mission(), {"preflight": {"enabled": False, "min_link_quality": 0.3}}))
    assert code == 0


def test_a_mocap_disagreement_limit_below_the_simulated_noise(tmp_path, capsys) -> None:
    changes = {
        "pose_source": "mocap",
        "mocap": {"simulate": {"enabled": True, "noise_m": 0.2}},
        "preflight": {"max_mocap_disagreement_m": 0.1},
    }
    (line,) = refused(tmp_path, capsys, changes, "preflight.max_mocap_disagreement_m")
    assert "each vehicle would pass 3% of the time" in line


# --------------------------------------------------------------------------- what setting up the mission refuses


def test_fast_with_vehicles_that_are_not_simulated(tmp_path, capsys) -> None:
    changes = {"vehicles": [mavlink("m1", "udpin:127.0.0.1:14540")]}
    (line,) = refused(tmp_path, capsys, changes, "vehicles[0].driver", "--fast")
    assert "--fast flies simulated vehicles only" in line
    code, _, _ = validate(tmp_path, capsys, merged(base_mission(), changes))
    assert code == 0


def test_fast_with_mocap_poses(tmp_path, capsys) -> None:
    (line,) = refused(tmp_path, capsys, {"pose_source": "mocap", "mocap": {"simulate": {"enabled": True}}}, "pose_source", "--fast")
    assert "without --fast" in line


def test_simulated_vehicles_may_fly_beside_real_ones_but_not_fast(tmp_path, capsys) -> None:
    mission = base_mission()
    mission["vehicles"].append(mavlink("m1", "udpin:127.0.0.1:14540"))
    code, _, _ = validate(tmp_path, capsys, mission)
    assert code == 0
    code, lines, _ = validate(tmp_path, capsys, mission, "--fast")
    assert code == 2
    (line,) = lines_at(lines, "vehicles[2].driver")
    assert "--fast flies simulated vehicles only" in line


def test_random_starts_that_do_not_fit_on_the_floor(tmp_path, capsys) -> None:
    changes = {"vehicles": [{"id": f"s{index}", "driver": "sim"} for index in range(12)]}
    (line,) = refused(tmp_path, capsys, changes, "vehicles")
    assert "12 simulated vehicles without initial_position_m" in line and "room for" in line


def test_two_vehicles_on_one_mocap_body(tmp_path, capsys) -> None:
    mission = merged(base_mission(), {"pose_source": "mocap", "mocap": {"simulate": {"enabled": True}}})
    mission["vehicles"][0]["mocap_body"] = "b"  # vehicle b's own id, its body by default
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    (line,) = lines_at(lines, "vehicles[1].id")
    assert "the mocap body 'b' is already vehicles[0] (a)'s" in line


def test_simulated_mocap_without_simulated_vehicles(tmp_path, capsys) -> None:
    changes = {"pose_source": "mocap", "mocap": {"simulate": {"enabled": True}}, "vehicles": [mavlink("m1", "udpin:127.0.0.1:14540")]}
    (line,) = refused(tmp_path, capsys, changes, "mocap.simulate.enabled")
    assert "there are none" in line


@pytest.mark.parametrize(
    ("zenoh", "key_path", "text"),
    [
        ({"listen": ["tcp/127.0.0.2:7447"]}, "mocap.zenoh.listen", "tcp/127.0.0.1:PORT endpoint"),
        ({"mode": "client"}, "mocap.zenoh.connect", "client mode needs at least one connect endpoint"),
        ({"listen": ["127.0.0.1:7447"]}, "mocap.zenoh.listen", "is not a Zenoh endpoint"),
    ],
)
def test_zenoh_settings_the_mocap_link_refuses(tmp_path, capsys, zenoh: dict, key_path: str, text: str) -> None:
    changes = {"pose_source": "mocap", "mocap": {"zenoh": zenoh, "simulate": {"enabled": True}}}
    lines = refused(tmp_path, capsys, changes, key_path)
    assert any(text in line for line in lines)


def test_mocap_prefixes_and_body_names_the_hub_refuses(tmp_path, capsys) -> None:
    mission = merged(base_mission(), {"pose_source": "mocap", "mocap": {"prefix": "flysafe/*", "simulate": {"enabled": True}}})
    mission["vehicles"][0]["mocap_body"] = "cf 1"
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    assert "must not contain wildcards" in lines_at(lines, "mocap.prefix")[0]
    assert "body name 'cf 1' is invalid" in lines_at(lines, "vehicles[0].mocap_body")[0]


# --------------------------------------------------------------------------- all at once, one format


def test_every_problem_of_a_file_is_listed_at_once(tmp_path, capsys) -> None:
    mission = merged(
        base_mission(), {"algorithm": {"omga": 0.5}, "safety": {"floor_m": 2.0, "ceiling_m": 1.5, "battery": {"critical_v_per_cell": 3.6}}}
    )
    mission["vehicles"] = [
        mavlink("m1", "udpin:127.0.0.1:14540", system_id=1, stream_rate=20),
        mavlink("m2", "udpin:127.0.0.1:14540", system_id=1),
        {"id": "m3", "driver": "mavlink", "address": "udpin:127.0.0.1:14541", "radius_m": -1},
    ]
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    for key_path in (
        "algorithm.omga",  # the loader's
        "vehicles[2].radius_m",  # the loader's, in a vehicle the other checks then skip
        "safety.floor_m",  # a cross check
        "safety.battery.critical_v_per_cell",
        "vehicles[0].options.stream_rate",  # a driver's check
        "vehicles[1].options.system_id",  # a driver kind's check of its vehicles together
    ):
        assert lines_at(lines, key_path), f"{key_path} missing from {lines}"
    assert len(lines) == len(set(lines))


def test_run_and_validate_share_one_error_with_the_same_lines(tmp_path, capsys) -> None:
    mission = merged(base_mission(), {"safety": {"floor_m": 2.0, "ceiling_m": 1.5}})
    path = write(tmp_path, mission)
    with pytest.raises(MissionFileError) as raised:
        load_checked_mission(path)
    _, lines, _ = validate(tmp_path, capsys, mission)
    assert raised.value.problems == lines
    assert all(line.split(":", 1)[0].startswith(("safety.", "vehicles[", "goals.", "takeoff.")) for line in lines)


def test_load_checked_mission_returns_a_sound_mission(tmp_path) -> None:
    config = load_checked_mission(write(tmp_path, base_mission()))
    assert [vehicle.id for vehicle in config.vehicles] == ["a", "b"]
