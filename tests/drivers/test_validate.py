"""``flysafe validate`` asks each vehicle's driver too: a bad address, option or driver kind fails it, naming the vehicle."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("*.yaml")), ids=lambda path: path.name)
def test_every_example_validates_with_its_drivers(path: Path, capsys) -> None:
    assert main(["validate", str(path)]) == 0
    assert ": ok (" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("example", "old", "new", "message"),
    [
        ("sim-mavlink.yaml", "system_id: 1 ", "system_id: 300 ", "vehicles[0] (mav1): options.system_id: must be within 1..255, got 300"),
        ("sim-mavlink.yaml", "udpin:127.0.0.1:14541", "udpin:127.0.0.1:99999", "vehicles[1] (mav2): address: 'udpin:127.0.0.1:99999' needs HOST:PORT"),
        ("sim-crazyflie.yaml", "udp://127.0.0.1:19852", "udp:/127.0.0.1", "vehicles[2] (cf3): address"),
        ("sim-crazyflie.yaml", "driver: crazyflie ", "driver: crazyfly ", "vehicles[0].driver: no driver of kind 'crazyfly'; installed kinds: crazyflie, mavlink, sim"),
    ],
)
def test_a_vehicle_its_driver_refuses_fails_validation_by_key(tmp_path, capsys, example: str, old: str, new: str, message: str) -> None:
    text = (EXAMPLES / example).read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / example
    bad.write_text(text.replace(old, new, 1), encoding="utf-8")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "1 problem(s) with the vehicles' drivers" in err and message in err
