"""The example missions validate and say what the paper's set-ups say."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from drivers.crazyflie.options import parse_options
from gcs.config.loader import load_mission
from gcs.config.models import AlgorithmName, SafetyConfig
from sim.sitl.crazyflie import CRAZYFLIE_BASE_PORT

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_sim_search_is_the_papers_simulation() -> None:
    mission = load_mission(EXAMPLES / "sim-search.yaml")
    assert mission.arena.min_m == (0.0, 0.0, 0.0)
    assert mission.arena.max_m == (10.0, 10.0, 5.0)
    assert mission.goals.positions_m == [(3.0, 5.0, 2.5), (7.0, 5.0, 2.5)]
    assert mission.goals.detection_radius_m == 0.25
    assert [vehicle.id for vehicle in mission.vehicles] == ["sim1", "sim2", "sim3", "sim4", "sim5"]
    assert {vehicle.driver for vehicle in mission.vehicles} == {"sim"}
    assert all(vehicle.initial_position_m is None for vehicle in mission.vehicles)
    assert mission.algorithm.name is AlgorithmName.FFPSO_GRAV
    assert mission.algorithm.preset == "simulation"
    assert mission.params.safety_distance_m == 0.4
    assert (mission.loop.rate_hz, mission.loop.max_steps) == (10.0, 1200)
    assert mission.takeoff.height_m == 1.0
    assert mission.seed == 1
    assert (mission.safety.downdraft.vertical_m, mission.safety.downdraft.radius_m) == (1.0, 0.3)
    assert mission.log.path == "logs/{name}-{time}.mcap"


def test_sim_search_writes_out_the_safety_defaults() -> None:
    assert load_mission(EXAMPLES / "sim-search.yaml").safety == SafetyConfig()


def test_lab_crazyflie_is_the_papers_lab_set_up() -> None:
    mission = load_mission(EXAMPLES / "lab-crazyflie.yaml")
    assert mission.arena.max_m == (3.9, 1.8, 2.5)
    assert len(mission.vehicles) == 3
    assert {vehicle.driver for vehicle in mission.vehicles} == {"crazyflie"}
    assert all(vehicle.address.startswith("radio://0/80/2M/E7E7E7E7") for vehicle in mission.vehicles)
    assert [vehicle.mocap_body for vehicle in mission.vehicles] == ["cf1", "cf2", "cf3"]
    assert mission.pose_source == "mocap"
    assert mission.takeoff.height_m == 1.0
    first, second = mission.goals.positions_m
    assert first[2] == second[2] == 1.0
    assert sum((a - b) ** 2 for a, b in zip(first, second, strict=True)) ** 0.5 == pytest.approx(2.0)
    assert mission.algorithm.name is AlgorithmName.FFPSO_LIN
    assert (mission.params.omega, mission.params.safety_distance_m) == (0.6, 0.5)
    assert mission.safety.downdraft.vertical_m == 1.0


def test_sim_crazyflie_is_the_lab_set_up_addressed_to_the_sitl() -> None:
    mission = load_mission(EXAMPLES / "sim-crazyflie.yaml")
    lab = load_mission(EXAMPLES / "lab-crazyflie.yaml")
    assert (mission.arena, mission.goals, mission.algorithm, mission.takeoff, mission.safety) == (
        lab.arena,
        lab.goals,
        lab.algorithm,
        lab.takeoff,
        lab.safety,
    )
    assert [vehicle.address for vehicle in mission.vehicles] == [f"udp://127.0.0.1:{CRAZYFLIE_BASE_PORT + index}" for index in range(3)]
    assert mission.pose_source == "telemetry"
    for vehicle in mission.vehicles:
        parse_options(vehicle.id, vehicle.address, vehicle.options)


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.yaml")), ids=lambda path: path.name)
def test_every_key_of_an_example_is_commented(path: Path) -> None:
    commented: dict[str, bool] = {}
    for line in path.read_text(encoding="utf-8").splitlines():
        content, _, comment = line.partition("#")
        content = re.sub(r"\b(udpin|udpout|tcp|[a-z]+:/)/?", "", content)  # connection strings and URIs are not keys
        for key in re.findall(r"([A-Za-z_]+):", content):
            commented[key] = commented.get(key, False) or bool(comment.strip())
    assert commented
    assert [key for key, has_comment in commented.items() if not has_comment] == []
