"""Battery and link cells: thresholds from the mission file, colours by grade."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from drivers.state import LinkState, VehicleState
from gcs.config.loader import load_mission
from gcs.config.models import BatteryConfig
from gcs.tui.health import (
    BATTERY_STYLES,
    LINK_BAD_STYLE,
    LINK_FAIR_STYLE,
    LINK_GOOD_STYLE,
    BatteryGrade,
    HealthThresholds,
    battery_cell,
    battery_grade,
    link_cell,
)

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"
NAN = math.nan
DEFAULTS = BatteryConfig()  # takeoff 3.8 V / 50 %, low 3.5 V / 20 %, critical 3.3 V / 10 %


@pytest.mark.parametrize(
    ("v_per_cell", "fraction", "grade"),
    [
        (4.0, 0.9, BatteryGrade.OK),
        (3.8, 0.5, BatteryGrade.OK),  # at a threshold is not below it
        (3.79, 0.9, BatteryGrade.BELOW_TAKEOFF),
        (4.0, 0.49, BatteryGrade.BELOW_TAKEOFF),  # either measure decides
        (3.49, 0.9, BatteryGrade.LOW),
        (4.0, 0.19, BatteryGrade.LOW),
        (3.29, 0.9, BatteryGrade.CRITICAL),
        (3.6, 0.05, BatteryGrade.CRITICAL),  # the worst measure wins
        (NAN, 0.15, BatteryGrade.LOW),  # a reading the vehicle does not give is not checked
        (3.4, NAN, BatteryGrade.LOW),
        (NAN, NAN, BatteryGrade.UNKNOWN),
    ],
)
def test_battery_grade_is_the_worst_threshold_either_measure_is_below(v_per_cell, fraction, grade):
    assert battery_grade(v_per_cell, fraction, DEFAULTS) is grade


def test_a_null_threshold_is_not_checked():
    volts_only = BatteryConfig(takeoff_fraction=None, low_fraction=None, critical_fraction=None)
    assert battery_grade(3.9, 0.01, volts_only) is BatteryGrade.OK
    assert battery_grade(3.4, 0.01, volts_only) is BatteryGrade.LOW


def test_battery_cell_shows_volts_per_cell_and_charge_in_the_grade_colour():
    thresholds = HealthThresholds(battery=BatteryConfig(cells=4), cells_by_vehicle={"px1": 6})
    four_cells = VehicleState("cf1", 0.0, battery_v=4 * 3.71, battery_fraction=0.853)
    assert battery_cell(four_cells, thresholds) == ("3.71V 85%", BATTERY_STYLES[BatteryGrade.BELOW_TAKEOFF])
    six_cells = VehicleState("px1", 0.0, battery_v=6 * 3.95, battery_fraction=0.9)
    assert battery_cell(six_cells, thresholds) == ("3.95V 90%", "green")
    assert battery_cell(VehicleState("cf1", 0.0, battery_v=4 * 3.4), thresholds) == ("3.40V", "red")
    assert battery_cell(VehicleState("cf1", 0.0, battery_fraction=0.05), thresholds) == ("5%", "bold red")
    assert battery_cell(VehicleState("cf1", 0.0), thresholds) == ("–", "dim")


def test_link_cell_shows_quality_and_loss_coloured_by_quality():
    thresholds = HealthThresholds(link_degraded_quality=0.5, link_good_quality=0.8)

    def link(quality: float, loss: float, state: LinkState = LinkState.CONNECTED) -> tuple[str, str]:
        return link_cell(VehicleState("a", 0.0, link_state=state, link_quality=quality, packet_loss=loss), thresholds)

    assert link(0.98, 0.02) == ("98% 2%", LINK_GOOD_STYLE)
    assert link(0.8, 0.2) == ("80% 20%", LINK_GOOD_STYLE)
    assert link(0.7, NAN) == ("70%", LINK_FAIR_STYLE)
    assert link(0.3, 0.65) == ("30% 65%", LINK_BAD_STYLE)
    assert link(NAN, 0.6) == ("40% 60%", LINK_BAD_STYLE), "no quality: one minus the loss"
    assert link(NAN, NAN) == ("ok", "")
    assert link(0.9, 0.1, LinkState.LOST) == ("LOST", "bold red reverse")
    assert link(NAN, NAN, LinkState.CONNECTING)[0] == "…"
    assert link(NAN, NAN, LinkState.DISCONNECTED)[0] == "–"


def test_thresholds_come_from_the_mission_file():
    config = load_mission(EXAMPLE)
    vehicles = [config.vehicles[0].model_copy(update={"battery_cells": 3}), *config.vehicles[1:]]
    safety = config.safety.model_copy(
        update={
            "battery": config.safety.battery.model_copy(update={"cells": 2, "low_v_per_cell": 3.6}),
            "link": config.safety.link.model_copy(update={"degraded_quality": 0.4}),
        }
    )
    preflight = config.preflight.model_copy(update={"min_link_quality": 0.9})
    config = config.model_copy(update={"vehicles": vehicles, "safety": safety, "preflight": preflight})
    thresholds = HealthThresholds.of_mission(config)
    assert thresholds.cells_of(config.vehicles[0].id) == 3
    assert thresholds.cells_of(config.vehicles[1].id) == 2
    assert thresholds.battery.low_v_per_cell == 3.6
    assert (thresholds.link_degraded_quality, thresholds.link_good_quality) == (0.4, 0.9)
