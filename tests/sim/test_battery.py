"""The battery: drain with load and time, voltage from charge and load."""

from __future__ import annotations

import numpy as np
import pytest

from sim.battery import BatteryParams, drain, thrust_load, voltage_v
from sim.errors import SimConfigError


def test_hover_load_is_one_and_grows_with_thrust() -> None:
    loads = thrust_load(np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 9.81], [0.0, 0.0, -9.81]]), 9.81)
    assert loads[0] == pytest.approx(1.0)
    assert loads[1] > 1.0
    assert loads[2] == pytest.approx(2.0**1.5)
    assert loads[3] == pytest.approx(0.0)


def test_hovering_for_the_capacity_empties_a_full_battery() -> None:
    params = BatteryParams(capacity_s=10.0)
    fraction = np.ones(3)
    load = np.array([1.0, 0.5, 0.0])
    for _ in range(500):
        fraction = drain(fraction, load, 0.01, params)
    assert fraction == pytest.approx([0.5, 0.75, 1.0])
    for _ in range(2000):
        fraction = drain(fraction, load, 0.01, params)
    assert fraction[0] == 0.0  # clipped, never negative


def test_voltage_falls_with_charge_and_sags_with_load() -> None:
    params = BatteryParams(cell_count=3, sag_cell_v=0.1)
    fractions = np.linspace(0.0, 1.0, 11)
    resting = voltage_v(fractions, np.zeros(11), params)
    assert np.all(np.diff(resting) > 0)
    assert resting[-1] == pytest.approx(3 * 4.2)
    assert resting[0] == pytest.approx(3 * 3.0)
    loaded = voltage_v(fractions, np.full(11, 1.0), params)
    assert np.allclose(resting - loaded, 0.3)


@pytest.mark.parametrize(
    "changes, field",
    [
        ({"capacity_s": 0.0}, "capacity_s"),
        ({"cell_count": 0}, "cell_count"),
        ({"idle_load": 2.0}, "idle_load"),
        ({"low_fraction": 1.0}, "low_fraction"),
        ({"sag_cell_v": -0.1}, "sag_cell_v"),
    ],
)
def test_params_reject_bad_values_naming_the_field(changes: dict, field: str) -> None:
    with pytest.raises(SimConfigError, match=field):
        BatteryParams(**changes)
