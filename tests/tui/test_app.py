"""The operator UI over real missions on the simulated clock, driven by key presses (Textual's pilot).

Each test flies the paper's two-goal search with simulated vehicles as fast as
the machine allows; the UI runs headless at a fixed terminal size.
"""

from __future__ import annotations

import asyncio
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from textual.widgets import Static

from drivers.events import Event
from drivers.state import FlightState, LinkCounter, LinkState, VehicleState
from gcs.config.loader import load_mission
from gcs.mission import Mission
from gcs.mission.confirm import ConfirmWindow
from gcs.outcome import Outcome
from gcs.tui.app import OperatorApp
from gcs.tui.arena_map import OBSTACLE
from gcs.tui.panels import log_text
from gcs.tui.vehicle_table import VehicleTable
from tests.small_search import in_small_arena

from .keys import press

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"
SIZE = (120, 40)
WAIT_S = 60.0


def fast_mission(*, endless: bool = False, small: bool = False, **loop) -> Mission:
    """The example mission, fast; ``endless``: goals too small to find, so the search lasts all 1,200 steps;
    ``small``: in :func:`tests.small_search.in_small_arena` (a whole search in about 150 steps, not 450)."""
    config = in_small_arena(load_mission(EXAMPLE)) if small else load_mission(EXAMPLE)
    changes = {}
    if loop:
        changes["loop"] = config.loop.model_copy(update=loop)
    if endless:
        changes["goals"] = config.goals.model_copy(update={"detection_radius_m": 1e-6})
    return Mission(config.model_copy(update=changes), fast=True, log_path=False)


async def until(pilot, condition, what: str) -> None:
    """Let the app and the mission run until ``condition()`` (a generous wall-time bound)."""
    deadline = asyncio.get_running_loop().time() + WAIT_S
    while not condition():
        assert asyncio.get_running_loop().time() < deadline, f"gave up waiting for {what}"
        await pilot.pause(0.02)


def searching(app: OperatorApp) -> bool:
    progress = app.view.progress
    return progress is not None and progress.step >= 5


def log_lines(app: OperatorApp) -> list[str]:
    """Every line of the operator's log as the log panel draws it (the panel shows the newest)."""
    return [log_text(line).plain for line in app.view.lines]


async def test_a_whole_mission_shows_vehicles_goals_and_the_summary() -> None:
    mission = fast_mission(small=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, app.mission_task.done, "the mission's end")
        await until(pilot, lambda: any("crashes" in line for line in log_lines(app)), "the summary in the log")
        table = app.query_one("#vehicles", VehicleTable)
        await until(pilot, lambda: all(table.row_cells(index)[3][0] == "landed" for index in range(5)), "the landed states drawn")
        assert table.row_count == 5
        rows = [table.row_cells(index) for index in range(5)]
        assert [row[1][0] for row in rows] == list(mission.vehicle_ids)
        assert all(row[3][0] == "landed" for row in rows)
        status = str(app.query_one("#status", Static).render())
        assert "goals 2/2" in status and "SUCCESS" in status
        lines = log_lines(app)
        assert any("found goal 1" in line for line in lines) and any("found goal 2" in line for line in lines)
        assert any(line.strip().endswith("crashes      0") for line in lines)
        counters = str(app.query_one("#counters", Static).render())
        assert "accel_limit" in counters
        now_s = mission.clock.now_s()
        app.view.on_state(VehicleState("sim2", now_s - 5.0, flight_state=FlightState.LANDED))  # telemetry that stopped 5 s ago
        await until(pilot, lambda: table.row_cells(1)[-1] == ("5.0", "bold red"), "the stale age in red")
        await press(pilot, "q")
    assert app.return_value is not None and app.return_value.outcome is Outcome.SUCCESS
    assert (await app.finish()).outcome is Outcome.SUCCESS


async def test_l_lands_every_vehicle_during_the_search() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "l")
        await until(pilot, app.mission_task.done, "the landing")
        await until(pilot, lambda: any("operator: land all" in line for line in log_lines(app)), "the operator's line in the log")
    summary = await app.finish()
    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


async def test_emergency_stop_needs_a_second_press() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    app.emergency_confirm = ConfirmWindow(min_gap_s=0.0)  # the simulated mission runs faster than a hand presses
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "e")
        step = app.view.progress.step
        await until(pilot, lambda: app.view.progress.step >= step + 5, "the search going on")
        assert not app.mission_task.done(), "one press stops nothing"
        assert "e again within 3 s" in str(app.query_one("#status", Static).render())
        await press(pilot, "e")
        await until(pilot, app.mission_task.done, "the mission's end")
    summary = await app.finish()
    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.STOPPED for driver in mission.drivers)


async def test_q_in_flight_lands_everything_before_closing() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "q")
        await until(pilot, lambda: not app.is_running, "the app to close after the landing")
    assert app.mission_task.done()
    assert app.return_value is not None and app.return_value.outcome is Outcome.ABORTED, "closed with the summary of the landed mission"
    assert any("operator: quit (landing first)" in line.text for line in app.view.lines)
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


async def test_a_ui_that_goes_away_mid_flight_still_lands_the_swarm() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        app.exit()  # the UI closes (a crash, a lost terminal) without the operator's quit
    assert not app.mission_task.done(), "the mission outlives the UI"
    summary = await app.finish()
    assert summary.outcome is Outcome.ABORTED and "operator UI closed" in " ".join(summary.notes)
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


async def test_warnings_logged_during_the_flight_show_in_the_log_not_on_the_terminal() -> None:

    mission = fast_mission(max_steps=20)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        logging.getLogger("drivers.test").warning("battery sagging on sim3")
        await until(pilot, lambda: any("drivers.test: battery sagging on sim3" in line for line in log_lines(app)), "the record in the log")
        await until(pilot, app.mission_task.done, "the mission's end")
        await press(pilot, "q")
    assert (await app.finish()).outcome is Outcome.TIMEOUT


SMALL = (80, 24)


def screen_lines(app: OperatorApp) -> list[str]:
    """The terminal's text as drawn now, one string per row."""
    return [strip.text for strip in app.screen._compositor.render_strips()]


def shown_in_full(line: str, screen: list[str]) -> bool:
    """All of ``line`` (right-trimmed) is on one screen row: nothing of it cut off."""
    return any(line.rstrip() in row for row in screen)


@dataclass(frozen=True)
class BatteryLowLike(Event):
    kind: ClassVar[str] = "battery_low"


@dataclass(frozen=True)
class LinkDegradedLike(Event):
    kind: ClassVar[str] = "link_degraded"


async def test_at_80x24_every_row_shows_battery_link_and_age_and_the_status_lines_are_whole() -> None:
    mission = fast_mission(max_steps=20)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SMALL) as pilot:
        await until(pilot, app.mission_task.done, "the mission's end")
        now_s = mission.clock.now_s()
        readings = [  # volts (one cell), charge, link quality, loss, pose age
            (4.05, 0.95, 0.99, 0.01, 0.1),
            (3.70, 0.60, 0.70, 0.30, 0.4),
            (3.45, 0.30, 0.30, 0.70, 2.5),
            (3.25, 0.08, math.nan, math.nan, 7.0),
            (math.nan, math.nan, 0.95, math.nan, 0.0),
        ]
        for index, (volts, charge, quality, loss, age_s) in enumerate(readings):
            mission.bus.publish_state(
                VehicleState(
                    mission.vehicle_ids[index], now_s - age_s, position_m=(1.0, 2.0, 1.5), flight_state=FlightState.FLYING,
                    link_state=LinkState.LOST if index == 3 else LinkState.CONNECTED, battery_v=volts, battery_fraction=charge,
                    link_quality=quality, packet_loss=loss, link_counters={LinkCounter.MALFORMED: index, LinkCounter.LOST: 10 * index},
                )
            )  # fmt: skip
        mission.bus.publish_event(BatteryLowLike(now_s, "sim3", "battery low: 3.45 V per cell"))
        mission.bus.publish_event(LinkDegradedLike(now_s, "sim3", "link quality 0.30 for 1.0 s"))
        table = app.query_one("#vehicles", VehicleTable)
        await until(
            pilot,
            lambda: table.row_cells(3)[4][0] == "LOST" and "link_degraded 1" in str(app.query_one("#counters", Static).render()),
            "the new states drawn",
        )
        await until(pilot, lambda: any("ALARM" in row for row in screen_lines(app)), "the alarms in the log")
        screen = screen_lines(app)
        assert len(screen) == 24 and all(len(row) == 80 for row in screen)
        rows = [table.row_cells(index) for index in table.visible_rows()]
        assert len(rows) == 5
        assert [(cells[4], cells[9], cells[10]) for cells in rows] == [
            (("99% 1%", "green"), ("4.05V 95%", "green"), ("0.1", "")),
            (("70% 30%", "yellow"), ("3.70V 60%", "yellow"), ("0.4", "")),
            (("30% 70%", "bold red"), ("3.45V 30%", "red"), ("2.5", "bold red")),
            (("LOST", "bold red reverse"), ("3.25V 8%", "bold red"), ("7.0", "bold red")),
            (("95%", "green"), ("–", "dim"), ("0.0", "")),
        ]
        for cells in rows:
            vehicle, link, battery, age = cells[1][0], cells[4][0], cells[9][0], cells[10][0]
            row = next(row for row in screen if f" {vehicle} " in row)
            assert f"{link:>8} " in row and f"{battery:>9} {age:>4}" in row, row
        for line in str(app.query_one("#status", Static).render()).splitlines():
            assert shown_in_full(line, screen), line
        counters = str(app.query_one("#counters", Static).render()).splitlines()
        assert "malformed 10 truncated 0 unknown 0 lost 100" in counters[1]
        for line in counters:
            assert shown_in_full(line, screen), line
        alarms = [row for row in screen if "ALARM" in row]
        assert any("sim3: battery low: 3.45 V per cell" in row for row in alarms)
        assert any("sim3: link quality 0.30 for 1.0 s" in row for row in alarms)
        await press(pilot, "q")
    assert (await app.finish()).outcome is Outcome.TIMEOUT


async def test_a_held_e_key_repeating_never_stops_the_motors() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    presses = iter([0.0, 0.5, 0.533, 0.566, 0.6])  # a held key: the repeat delay, then 30 Hz
    app.key_clock = lambda: next(presses)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "e", "e", "e", "e", "e")
        step = app.view.progress.step
        await until(pilot, lambda: app.view.progress.step >= step + 5, "the search going on")
        assert not app.mission_task.done()
        assert not any(driver.state.flight_state is FlightState.STOPPED for driver in mission.drivers)
        await press(pilot, "q")
        await until(pilot, lambda: not app.is_running, "the app to close after the landing")
    assert app.return_value is not None and app.return_value.outcome is Outcome.ABORTED


async def test_at_80x24_the_emergency_notice_fits_on_the_status_lines_during_the_search() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    app.emergency_confirm = ConfirmWindow(min_gap_s=0.0)
    async with app.run_test(size=SMALL) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "e")
        await until(pilot, lambda: "e again within 3 s" in " ".join(screen_lines(app)), "the notice on screen")
        screen = screen_lines(app)
        status = screen[:2]
        assert "phase SEARCH" in status[0] and " step " in status[0] and " t " in status[0]
        assert (
            "best" in status[1]
            and "min sep" in status[1]
            and "tick" in status[1]
            and status[1].rstrip().endswith("EMERGENCY STOP: e again within 3 s")
        )
        table = app.query_one("#vehicles", VehicleTable)
        for index in table.visible_rows():
            cells = table.row_cells(index)
            row = next(row for row in screen if f" {cells[1][0]} " in row)
            assert "V " in cells[9][0] and cells[9][0].endswith("%"), "the simulated battery gives volts and charge"
            assert f"{cells[9][0]:>9} {cells[10][0]:>4}" in row, row
        await press(pilot, "e")
        await until(pilot, app.mission_task.done, "the mission's end")
    assert (await app.finish()).outcome is Outcome.ABORTED


async def test_the_map_draws_the_obstacles_of_the_mission() -> None:
    mission = Mission(load_mission(EXAMPLE.with_name("sim-obstacles.yaml")), fast=True, log_path=False)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        drawn = str(app.query_one("#map", Static).render())
        assert drawn.count(OBSTACLE) >= 10, drawn
        await press(pilot, "l")
        await until(pilot, app.mission_task.done, "the landing")
    await app.finish()
