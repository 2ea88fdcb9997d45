"""examples/sim-mavlink.yaml is the paper's two-goal search, addressed to ``flysafe sim mavlink --count 3``."""

from __future__ import annotations

from pathlib import Path

from drivers.mavlink.options import parse_options
from gcs.config.loader import load_mission
from gcs.config.models import AlgorithmName, SafetyConfig
from sim.sitl.mavlink import px4_ports

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-mavlink.yaml"


def test_it_is_the_papers_search_over_mavlink() -> None:
    mission = load_mission(EXAMPLE)
    assert (mission.arena.min_m, mission.arena.max_m) == ((0.0, 0.0, 0.0), (10.0, 10.0, 5.0))
    assert mission.goals.positions_m == [(3.0, 5.0, 2.5), (7.0, 5.0, 2.5)]
    assert mission.goals.detection_radius_m == 0.25
    assert mission.algorithm.name is AlgorithmName.FFPSO_GRAV and mission.algorithm.preset == "simulation"
    assert (mission.loop.rate_hz, mission.loop.max_steps) == (10.0, 1200)
    assert mission.safety == SafetyConfig()
    assert {vehicle.driver for vehicle in mission.vehicles} == {"mavlink"}


def test_its_addresses_meet_the_sitl_ports() -> None:
    mission = load_mission(EXAMPLE)
    for index, (vehicle, (vehicle_port, gcs_port)) in enumerate(zip(mission.vehicles, px4_ports(3), strict=True)):
        assert vehicle.address == f"udpin:127.0.0.1:{gcs_port}" and vehicle_port == gcs_port + 40
        options = parse_options(vehicle.id, vehicle.address, vehicle.options)
        assert options.system_id == index + 1
