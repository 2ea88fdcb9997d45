"""``flysafe validate`` asks each vehicle's driver, and each driver kind about its vehicles together.

A bad address, option or driver kind fails validation by key path
(``vehicles[i].options.key: why``), every bad key at once, an unknown
option with a suggestion; two vehicles on one Crazyflie or one MAVLink
system fail it too.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from drivers.crazyflie.options import crazyflie_at
from drivers.mavlink.options import endpoint
from gcs.cli import main
from tests.config.dry_run_cases import base_mission, crazyflie, lines_at, mavlink, validate

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def fleet(*vehicles: dict) -> dict:
    mission = base_mission()
    mission["vehicles"] = list(vehicles)
    return mission


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.yaml")), ids=lambda path: path.name)
def test_every_example_validates_with_its_drivers(path: Path, capsys) -> None:
    assert main(["validate", str(path)]) == 0
    assert ": ok (" in capsys.readouterr().out


@pytest.mark.parametrize("name", ["sim-search.yaml"])
def test_the_simulated_example_validates_for_fast_runs(name: str, capsys) -> None:
    assert main(["validate", "--fast", str(EXAMPLES / name)]) == 0


@pytest.mark.parametrize(
    ("example", "old", "new", "message"),
    [
        ("sim-mavlink.yaml", "system_id: 1 ", "system_id: 300 ", "vehicles[0].options.system_id: must be within 1..255, got 300"),
        (
            "sim-mavlink.yaml",
            "udpin:127.0.0.1:14541",
            "udpin:127.0.0.1:99999",
            "vehicles[1].address: 'udpin:127.0.0.1:99999' needs HOST:PORT",
        ),
        ("sim-crazyflie.yaml", "udp://127.0.0.1:19852", "udp:/127.0.0.1", "vehicles[2].address: 'udp:/127.0.0.1' is not a cflib URI"),
        (
            "sim-crazyflie.yaml",
            "driver: crazyflie ",
            "driver: crazyfly ",
            "vehicles[0].driver: no driver of kind 'crazyfly'; installed kinds: crazyflie, mavlink, sim",
        ),
    ],
)
def test_a_vehicle_its_driver_refuses_fails_validation_by_key(tmp_path, capsys, example: str, old: str, new: str, message: str) -> None:
    text = (EXAMPLES / example).read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / example
    bad.write_text(text.replace(old, new, 1), encoding="utf-8")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "1 problem in the mission file" in err and f"\n  {message}" in err


@pytest.mark.parametrize(
    ("vehicle", "line"),
    [
        (
            mavlink("m1", "udpin:127.0.0.1:14540", stream_rate=20),
            "vehicles[0].options.stream_rate: unknown option (did you mean 'stream_rate_hz'?)",
        ),
        (
            crazyflie("c1", "radio://0/80/2M/E7E7E7E701", estimatr="kalman"),
            "vehicles[0].options.estimatr: unknown option (did you mean 'estimator'?)",
        ),
        (
            {"id": "s1", "driver": "sim", "options": {"initial_positon_m": [1, 1, 0]}},
            "vehicles[0].options.initial_positon_m: unknown option (did you mean 'initial_position_m'?)",
        ),
        (
            mavlink("m1", "udpin:127.0.0.1:14540", colour="red"),
            "vehicles[0].options.colour: unknown option; known: system_id, component_id,",
        ),
    ],
)
def test_an_unknown_option_gets_a_suggestion(tmp_path, capsys, vehicle: dict, line: str) -> None:
    code, lines, _ = validate(tmp_path, capsys, fleet(vehicle))
    assert code == 2
    assert [found for found in lines if found.startswith(line)], lines


def test_every_bad_key_of_a_vehicle_is_listed(tmp_path, capsys) -> None:
    vehicle = mavlink("m1", "udpin:127.0.0.1:70000", stream_rate_hz=5, system_id=0, link_timeout=3)
    code, lines, _ = validate(tmp_path, capsys, fleet(vehicle))
    assert code == 2
    assert sorted(line.split(":", 1)[0] for line in lines) == [
        "vehicles[0].address",
        "vehicles[0].options.link_timeout",
        "vehicles[0].options.stream_rate_hz",
        "vehicles[0].options.system_id",
    ]


# --------------------------------------------------------------------------- Crazyflies


@pytest.mark.parametrize(
    ("first", "second"),
    [
        ("radio://0/80/2M/E7E7E7E701", "radio://0/80/2M/E7E7E7E701"),
        ("radio://0/80/2M/E7E7E7E701", "radio://1/80/2M/e7e7e7e701"),  # another dongle, the same Crazyflie
        ("radio://0/80", "radio://0/80/2M/E7E7E7E7E7"),  # cflib's defaults written out
        ("udp://127.0.0.1:19850", "udp://localhost:19850"),
    ],
)
def test_two_crazyflies_on_one_uri(tmp_path, capsys, first: str, second: str) -> None:
    code, lines, _ = validate(tmp_path, capsys, fleet(crazyflie("cf1", first), crazyflie("cf2", second)))
    assert code == 2
    (line,) = lines_at(lines, "vehicles[1].address")
    assert "vehicles[0] (cf1)" in line and "two vehicles would fly one Crazyflie" in line


def test_crazyflies_on_one_channel_with_their_own_addresses_validate(tmp_path, capsys) -> None:
    code, lines, _ = validate(
        tmp_path, capsys, fleet(crazyflie("cf1", "radio://0/80/2M/E7E7E7E701"), crazyflie("cf2", "radio://0/80/2M/E7E7E7E702"))
    )
    assert (code, lines) == (0, [])
    assert crazyflie_at("radio://0/80/2M/e7e7e7e701?safelink=0") == "radio channel 80, 2M, address E7E7E7E701"


# --------------------------------------------------------------------------- MAVLink


def test_two_mavlink_vehicles_with_one_address_and_system_id(tmp_path, capsys) -> None:
    mission = fleet(mavlink("m1", "udpin:127.0.0.1:14540", system_id=1), mavlink("m2", "udpin:127.0.0.1:14540", system_id=1))
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    (line,) = lines_at(lines, "vehicles[1].options.system_id")
    assert "system 1 on udpin:127.0.0.1:14540 is already flown by vehicles[0] (m1)" in line


@pytest.mark.parametrize(
    ("first", "second"),
    [
        ({"system_id": 1}, {"system_id": 2}),
        ({}, {}),  # no system_id: each takes the first system heard that no other vehicle drives
    ],
)
def test_mavlink_vehicles_sharing_a_link_as_they_may(tmp_path, capsys, first: dict, second: dict) -> None:
    mission = fleet(mavlink("m1", "udpin:127.0.0.1:14540", **first), mavlink("m2", "udpin:127.0.0.1:14540", **second))
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert (code, lines) == (0, [])


def test_one_endpoint_written_two_ways(tmp_path, capsys) -> None:
    mission = fleet(mavlink("m1", "udpin:127.0.0.1:14540", system_id=1), mavlink("m2", "udp:localhost:14540", system_id=1))
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    assert "write it the same way" in lines_at(lines, "vehicles[1].address")[0]
    assert lines_at(lines, "vehicles[1].options.system_id")
    assert endpoint("udpin:0.0.0.0:14540") == endpoint("UDP:127.0.0.1:14540") != endpoint("udpout:127.0.0.1:14540")


def test_vehicles_sharing_a_link_agree_on_its_settings(tmp_path, capsys) -> None:
    mission = fleet(mavlink("m1", "/dev/ttyUSB0", system_id=1), mavlink("m2", "/dev/ttyUSB0", system_id=2, baud=115200))
    code, lines, _ = validate(tmp_path, capsys, mission)
    assert code == 2
    (line,) = lines_at(lines, "vehicles[1].options.baud")
    assert "must agree on baud (it is 115200 here, 57600 there, vehicles[0] (m1))" in line
