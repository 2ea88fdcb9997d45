"""The operator UI over real missions on the simulated clock, driven by key presses (Textual's pilot).

Each test flies the paper's two-goal search with simulated vehicles as fast as
the machine allows; the UI runs headless at a fixed terminal size.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from textual.widgets import RichLog, Static

from drivers.state import FlightState, VehicleState
from gcs.config.loader import load_mission
from gcs.mission import Mission
from gcs.tui.app import OperatorApp
from gcs.tui.vehicle_table import VehicleTable

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"
SIZE = (120, 40)
WAIT_S = 60.0


def fast_mission(*, endless: bool = False, **loop) -> Mission:
    """The example mission, fast; ``endless``: goals too small to find, so the search lasts all 1,200 steps."""
    config = load_mission(EXAMPLE)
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
    return [strip.text for strip in app.query_one("#log", RichLog).lines]


async def test_a_whole_mission_shows_vehicles_goals_and_the_summary() -> None:
    mission = fast_mission()
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, app.mission_task.done, "the mission's end")
        await pilot.pause(0.3)  # one refresh after the end
        table = app.query_one("#vehicles", VehicleTable)
        assert table.row_count == 5
        rows = [table.row_cells(index) for index in range(5)]
        assert [row[1][0] for row in rows] == list(mission.vehicle_ids)
        assert all(row[2][0] == "landed" for row in rows)
        status = str(app.query_one("#status", Static).render())
        assert "goals 2/2" in status and "SUCCESS" in status
        lines = log_lines(app)
        assert any("found goal 1" in line for line in lines) and any("found goal 2" in line for line in lines)
        assert any(line.strip().endswith("crashes      0") for line in lines)
        counters = str(app.query_one("#counters", Static).render())
        assert "accel_limit" in counters
        now_s = mission.clock.now_s()
        app.view.on_state(VehicleState("sim2", now_s - 5.0, flight_state=FlightState.LANDED))  # telemetry that stopped 5 s ago
        await pilot.pause(0.3)
        assert table.row_cells(1)[-1] == ("5.0", "bold red")
        await pilot.press("q")
    assert app.return_value is not None and app.return_value.outcome == "success"
    assert (await app.finish()).outcome == "success"


async def test_l_lands_every_vehicle_during_the_search() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await pilot.press("l")
        await until(pilot, app.mission_task.done, "the landing")
        await pilot.pause(0.2)
        assert any("operator: land all" in line for line in log_lines(app))
    summary = await app.finish()
    assert summary.outcome == "aborted"
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


async def test_emergency_stop_needs_a_second_press() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await pilot.press("e")
        step = app.view.progress.step
        await until(pilot, lambda: app.view.progress.step >= step + 5, "the search going on")
        assert not app.mission_task.done(), "one press stops nothing"
        assert "e again within 3 s" in str(app.query_one("#status", Static).render())
        await pilot.press("e")
        await until(pilot, app.mission_task.done, "the mission's end")
    summary = await app.finish()
    assert summary.outcome == "aborted"
    assert all(driver.state.flight_state is FlightState.STOPPED for driver in mission.drivers)


async def test_q_in_flight_lands_everything_before_closing() -> None:
    mission = fast_mission(endless=True)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await pilot.press("q")
        await until(pilot, lambda: not app.is_running, "the app to close after the landing")
    assert app.mission_task.done()
    assert app.return_value is not None and app.return_value.outcome == "aborted", "closed with the summary of the landed mission"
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
    assert summary.outcome == "aborted" and "operator UI closed" in " ".join(summary.notes)
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


async def test_warnings_logged_during_the_flight_show_in_the_log_not_on_the_terminal() -> None:
    import logging

    mission = fast_mission(max_steps=20)
    app = OperatorApp.for_mission(mission)
    async with app.run_test(size=SIZE) as pilot:
        logging.getLogger("drivers.test").warning("battery sagging on sim3")
        await pilot.pause(0.3)
        assert any("drivers.test: battery sagging on sim3" in line for line in log_lines(app))
        await until(pilot, app.mission_task.done, "the mission's end")
        await pilot.press("q")
    assert (await app.finish()).outcome == "timeout"
