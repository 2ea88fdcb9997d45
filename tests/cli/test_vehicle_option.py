"""``--vehicle ID=ADDRESS`` on run, preflight and validate: the address is checked as the file's field would be."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import build_parser, main
from gcs.cli.common import with_vehicle_addresses
from gcs.cli.mission import build_mission
from gcs.config.loader import MissionFileError, load_mission

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
MAVLINK = str(EXAMPLES / "sim-mavlink.yaml")
CRAZYFLIE_LAB = str(EXAMPLES / "lab-crazyflie.yaml")


def test_validate_accepts_a_good_address(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", MAVLINK, "--vehicle", "mav2=udpin:127.0.0.1:14600"]) == 0
    assert capsys.readouterr().out.startswith(f"{MAVLINK}: ok (3 vehicles")
    assert main(["validate", CRAZYFLIE_LAB, "--vehicle", "cf1=radio://0/90/2M/E7E7E7E709"]) == 0


def test_a_bad_address_is_named_like_the_file_field_and_marked_as_given(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["validate", MAVLINK, "--vehicle", "mav1=bogus:zz"]) == 2
    err = capsys.readouterr().err
    assert "  vehicles[0].address: 'bogus:zz' is not a connection string" in err
    assert err.rstrip().endswith("(address given by --vehicle mav1=bogus:zz)")


def test_an_unknown_vehicle_is_named_with_the_known_ones(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["preflight", MAVLINK, "--vehicle", "mav9=udpin:127.0.0.1:14600"]) == 2
    assert (
        f"--vehicle mav9=udpin:127.0.0.1:14600: no vehicle 'mav9' in {MAVLINK} (its vehicles: mav1, mav2, mav3)" in capsys.readouterr().err
    )


def test_a_vehicle_given_twice_is_refused() -> None:
    config = load_mission(MAVLINK)
    with pytest.raises(MissionFileError) as caught:
        with_vehicle_addresses(config, [("mav1", "udpin:127.0.0.1:1"), ("mav1", "udpin:127.0.0.1:2")], MAVLINK)
    assert caught.value.problems == ["--vehicle mav1=udpin:127.0.0.1:2: vehicle 'mav1' is given more than once"]


@pytest.mark.parametrize("text", ["mav1", "=udpin:127.0.0.1:1", "mav1="])
def test_a_malformed_option_is_a_usage_error(text: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stopped:
        build_parser().parse_args(["validate", MAVLINK, "--vehicle", text])
    assert stopped.value.code == 2
    assert "expected ID=ADDRESS, e.g. mav1=udpin:127.0.0.1:14541" in capsys.readouterr().err


def test_a_bad_file_is_still_reported_whole_with_an_override(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "name: x\nseed: 1\narena: {max_m: [1, 1, 1]}\nvehicles: [{id: a, driver: sim}]\ngoals: {positions_m: [[5, 5, 5]]}\nbogus: 1\n"
    )
    assert main(["validate", str(bad), "--vehicle", "a=anything"]) == 2
    assert "bogus" in capsys.readouterr().err


def test_run_flies_the_overridden_address() -> None:
    args = build_parser().parse_args(["run", MAVLINK, "--vehicle", "mav2=udpin:127.0.0.1:14600", "--vehicle", "mav3=udpin:127.0.0.1:14601"])
    mission = build_mission(args, log_path=False)
    assert mission is not None
    assert [vehicle.address for vehicle in mission.config.vehicles] == [
        "udpin:127.0.0.1:14540",
        "udpin:127.0.0.1:14600",
        "udpin:127.0.0.1:14601",
    ]
