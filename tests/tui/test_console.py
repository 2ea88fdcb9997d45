"""The console's actions, pressed in the UI over real fast missions (Textual's pilot), and the screen
at 80x24 and 160x50 read back as text.

The missions are the small three-vehicle search (``small-search.yaml``) with its
goal moved far away, so the search lasts until the test lands it.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

from textual.command import CommandPalette
from textual.widgets import Button, Input, Label, Static

from drivers.events import Event
from drivers.state import FlightState, LinkState, VehicleState
from gcs.config.loader import load_mission
from gcs.console.commands import CommandResult, OperatorCommand
from gcs.console.local import MissionLink
from gcs.mission import Mission
from gcs.outcome import Outcome, Phase
from gcs.tui.app import KEYS, NO_SELECTION, OperatorApp
from gcs.tui.panels import log_text
from gcs.tui.screens import GoalScreen, HelpScreen
from gcs.tui.vehicle_table import COLUMNS, VehicleTable

from .keys import press

SMALL_MISSION = Path(__file__).with_name("small-search.yaml")
WAIT_S = 60.0
SMALL, LARGE = (80, 24), (160, 50)
SEARCH_STEPS = 5000


def far_goal_mission(*, goal_found: bool = False) -> Mission:
    """The small mission; its goal far off and too small to find (the search goes on until landed, within
    :data:`SEARCH_STEPS`: a fast mission flies on while a key press is handled) unless ``goal_found``."""
    config = load_mission(SMALL_MISSION)
    if not goal_found:
        config = config.model_copy(
            update={
                "goals": config.goals.model_copy(update={"positions_m": [(5.0, 5.0, 2.5)], "detection_radius_m": 1e-6}),
                "loop": config.loop.model_copy(update={"max_steps": SEARCH_STEPS}),
            }
        )
    return Mission(config, fast=True, log_path=False)


async def until(pilot, condition, what: str) -> None:
    """Let the app and the mission run until ``condition()`` (a generous wall-time bound)."""
    deadline = asyncio.get_running_loop().time() + WAIT_S
    while not condition():
        assert asyncio.get_running_loop().time() < deadline, f"gave up waiting for {what}"
        await pilot.pause(0.02)


def searching(app: OperatorApp, steps: int = 3) -> bool:
    return app.view.progress is not None and app.view.progress.step >= steps and app.mission.phase is Phase.SEARCH


def lines_with(app: OperatorApp, text: str) -> list[str]:
    return [log_text(line).plain for line in app.view.lines if text in line.text]


def screen_lines(app: OperatorApp) -> list[str]:
    """The terminal's text as drawn now, one string per row."""
    return [strip.text for strip in app.screen._compositor.render_strips()]


def notice(app: OperatorApp) -> str:
    return str(app.query_one("#status", Static).render())


def flight_state(app: OperatorApp, vehicle_id: str) -> FlightState:
    return next(driver.state.flight_state for driver in app.mission.drivers if driver.vehicle_id == vehicle_id)


async def test_select_with_keys_numbers_and_the_mouse_then_hold_resume_and_land_one_vehicle() -> None:
    app = OperatorApp.for_mission(far_goal_mission())
    async with app.run_test(size=SMALL) as pilot:
        table = app.query_one("#vehicles", VehicleTable)
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "L")
        await until(pilot, lambda: NO_SELECTION in notice(app), "nothing is selected at first: L lands nothing")
        await press(pilot, "down")
        await until(pilot, lambda: app.selected == "sim1", "down selects the first vehicle")
        await press(pilot, "j", "j", "j")
        await until(pilot, lambda: app.selected == "sim3", "the selection stops at the last row")
        await press(pilot, "k", "up")
        await until(pilot, lambda: app.selected == "sim1", "k and up go back up")
        await press(pilot, "3")
        await until(pilot, lambda: app.selected == "sim3", "3 selects the third vehicle")
        await pilot.click("#vehicles", offset=(3, 2))  # row 0 is the header: y 2 is the second vehicle
        assert app.selected == "sim2" and table.selected == 1

        await press(pilot, "h")
        await until(pilot, lambda: flight_state(app, "sim2") is FlightState.HOLDING, "sim2 holding")
        await until(pilot, lambda: table.row_cells(1)[3][0] == "held", "sim2 drawn as held")
        assert app.view.held == {"sim2"} and app.mission._supervisor_state.operator_held.tolist() == [False, True, False]
        await press(pilot, "r")
        await until(pilot, lambda: flight_state(app, "sim2") is FlightState.FLYING, "sim2 back in the search")
        assert not app.view.held
        await press(pilot, "r")
        await until(pilot, lambda: "refused: sim2 is not held" in notice(app), "the refusal on the status line")

        await press(pilot, "L")
        await until(pilot, lambda: flight_state(app, "sim2") is FlightState.LANDED, "sim2 landed")
        assert app.mission.phase is Phase.SEARCH, "the others fly on"
        assert {flight_state(app, vehicle_id) for vehicle_id in ("sim1", "sim3")} == {FlightState.FLYING}
        await press(pilot, "l")
        await until(pilot, app.mission_task.done, "the landing")
        await pilot.pause(0.05)
    summary = await app.finish()
    assert summary is not None and summary.outcome is Outcome.ABORTED
    for text in ("operator: hold sim2", "operator: resume sim2", "operator: land sim2", "operator: land all"):
        assert len([line for line in app.view.lines if line.text == text and line.count == 1]) == 1, text
    assert lines_with(app, "operator: resume sim2 refused: sim2 is not held")
    assert all(driver.state.flight_state is FlightState.LANDED for driver in app.mission.drivers)


async def test_pause_from_the_command_palette_holds_the_swarm_and_p_resumes_the_search() -> None:
    app = OperatorApp.for_mission(far_goal_mission())
    async with app.run_test(size=SMALL) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "ctrl+p")
        await until(pilot, lambda: isinstance(app.screen, CommandPalette), "the command palette")
        await press(pilot, *"pause")
        await pilot.pause(0.3)
        await press(pilot, "enter")
        await until(pilot, lambda: app.view.paused, "the search paused")
        await until(pilot, lambda: "phase PAUSED" in screen_lines(app)[0], "PAUSED on the status line")
        await until(
            pilot, lambda: all(driver.state.flight_state is FlightState.HOLDING for driver in app.mission.drivers), "the swarm holding"
        )
        step, time_s = app.view.progress.step, app.mission.clock.now_s()
        await until(pilot, lambda: app.mission.clock.now_s() >= time_s + 1.0, "a paused second")
        assert app.view.progress.step == step, "no step is spent while paused"
        assert all(row[3][0] == "held" for row in map(app.query_one("#vehicles", VehicleTable).row_cells, range(3)))
        await press(pilot, "p")
        await until(pilot, lambda: app.view.progress.step >= step + 3, "the search going on")
        assert not app.view.paused and "phase SEARCH" in screen_lines(app)[0]
        await press(pilot, "l")
        await until(pilot, app.mission_task.done, "the landing")
    assert (await app.finish()).outcome is Outcome.ABORTED
    assert [line.text for line in app.view.lines if line.text.startswith("operator: ")] == [
        "operator: pause search",
        "operator: resume search",
        "operator: land all",
    ]


async def test_the_goal_form_refuses_a_goal_below_the_floor_and_adds_one_inside_the_fence() -> None:
    app = OperatorApp.for_mission(far_goal_mission())
    async with app.run_test(size=SMALL) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "g")
        await until(pilot, lambda: isinstance(app.screen, GoalScreen) and app.screen.query("#goal-z"), "the goal form")
        form = app.screen
        assert form.query_one("#goal-number", Input).value == "1"
        assert [form.query_one(f"#goal-{axis}", Input).value for axis in "xyz"] == ["5", "5", "2.5"], "the goal searched for"
        form.query_one("#goal-number", Input).value = "2"
        form.query_one("#goal-z", Input).value = "0.1"
        form.query_one("#goal-submit", Button).press()
        await until(pilot, lambda: "below the floor margin" in str(form.query_one("#goal-error", Label).render()), "the error")
        assert isinstance(app.screen, GoalScreen), "a goal outside the fence is never submitted"
        assert form.error == "z 0.10 m is below the floor margin (z must be within 0.30 .. 2.80 m)"
        form.query_one("#goal-x", Input).value = "4"
        form.query_one("#goal-z", Input).value = "1.5"
        form.query_one("#goal-z", Input).focus()
        await press(pilot, "enter")
        await until(pilot, lambda: not isinstance(app.screen, GoalScreen), "the form closed")
        await until(pilot, lambda: len(app.view.goals_m) == 2, "the second goal")
        assert app.view.goals_m == [(5.0, 5.0, 2.5), (4.0, 5.0, 1.5)]
        assert app.mission.goals_m.tolist() == [[5.0, 5.0, 2.5], [4.0, 5.0, 1.5]]
        await until(pilot, lambda: " goals 0/2 " in screen_lines(app)[0], "two goals on the status line")
        await press(pilot, "g")
        await until(pilot, lambda: isinstance(app.screen, GoalScreen), "the goal form again")
        await press(pilot, "escape")
        await until(pilot, lambda: not isinstance(app.screen, GoalScreen), "the form cancelled")
        await press(pilot, "l")
        await until(pilot, app.mission_task.done, "the landing")
    assert (await app.finish()).outcome is Outcome.ABORTED
    assert [line.text for line in app.view.lines if line.text.startswith("operator: set goal")] == [
        "operator: set goal 2 to (4.00, 5.00, 1.50) m"
    ]


@dataclass(frozen=True)
class BatteryLowLike(Event):
    kind: ClassVar[str] = "battery_low"


@dataclass(frozen=True)
class SeparationGuardLike(Event):
    kind: ClassVar[str] = "separation_warning"


def drawn_states(mission: Mission, now_s: float) -> None:
    """Known readings for every vehicle, so the screen's content does not depend on the flight."""
    for index, vehicle_id in enumerate(mission.vehicle_ids):
        mission.bus.publish_state(
            VehicleState(
                vehicle_id, now_s - 0.1 * index, position_m=(1.0 + index, 2.0, 1.5), flight_state=FlightState.FLYING,
                link_state=LinkState.CONNECTED, battery_v=4.0 - 0.3 * index, battery_fraction=0.9 - 0.3 * index,
                link_quality=0.98, packet_loss=0.02, armed=True,
            )
        )  # fmt: skip


async def check_screen(size: tuple[int, int]) -> None:
    """The screen at ``size``: every column, every vehicle's battery and age, the status and the footer in
    full; a repeated condition one line with its count; a pinned alarm until acknowledged; the help screen."""
    mission = far_goal_mission(goal_found=True)
    app = OperatorApp.for_mission(mission)
    width, height = size
    async with app.run_test(size=size) as pilot:
        await until(pilot, lambda: "mission over: q to close" in notice(app), "the mission's end and its summary")
        now_s = mission.clock.now_s()
        drawn_states(mission, now_s)
        for repeat in range(37):
            mission.bus.publish_event(SeparationGuardLike(now_s + 0.1 * repeat, "sim1", f"sim1 too near sim3: 0.3{repeat % 10} m"))
        mission.bus.publish_event(BatteryLowLike(now_s, "sim3", "battery low: 3.40 V per cell"))
        table = app.query_one("#vehicles", VehicleTable)
        await until(pilot, lambda: table.row_cells(2)[9][0] == "3.40V 30%", "the states drawn")
        await until(pilot, lambda: any("ALARMS" in row for row in screen_lines(app)), "the pinned alarm")
        screen = screen_lines(app)
        assert len(screen) == height and all(len(row) == width for row in screen)
        assert any(" ".join(COLUMNS[1:4]) in row and row.rstrip().find(" age ") > 0 for row in screen), "the whole header"
        for index, vehicle_id in enumerate(mission.vehicle_ids):
            cells = table.row_cells(index)
            row = next(row for row in screen if f" {vehicle_id} " in row)
            assert "ARM flying     98% 2% " in row and f"{cells[9][0]:>9} {cells[10][0]:>4}" in row, row
        assert table.row_cells(2)[9] == ("3.40V 30%", "red"), "the battery coloured by the mission's thresholds"
        assert any("mission SUCCESS" in row and "goals 1/1" in row for row in screen[:2])
        footer = screen[-1]
        for key in ("L land", "h hold", "r resume", "p pause", "g goal", "l land all"):
            assert key in footer, (key, footer)
        repeated = [row for row in screen if "sim1 too near sim3" in row]
        assert len(repeated) == 1 and "x37, since" in repeated[0], "\n".join(screen)
        pinned = [row for row in screen if "ALARM" in row and "battery low" in row]
        assert pinned and all("…" not in row for row in pinned)
        await press(pilot, "a")
        await until(pilot, lambda: not any("ALARMS" in row for row in screen_lines(app)), "the alarm unpinned")
        assert lines_with(app, "battery low"), "the alarm's line stays in the log"
        await press(pilot, "question_mark")
        await until(pilot, lambda: isinstance(app.screen, HelpScreen) and "Keys" in "".join(screen_lines(app)), "the help screen")
        help_screen = "\n".join(screen_lines(app))
        for key in KEYS:
            assert key.description in help_screen, key.description
        await press(pilot, "escape", "q")
    assert (await app.finish()).outcome is Outcome.SUCCESS


async def test_at_80x24_nothing_important_is_cut_off() -> None:
    await check_screen(SMALL)


async def test_at_160x50_nothing_important_is_cut_off() -> None:
    await check_screen(LARGE)


class ReadOnlyLink(MissionLink):
    """A link that refuses every command (as a console watching from elsewhere without credentials)."""

    @property
    def commands_allowed(self) -> bool:
        return False

    @property
    def owns_mission(self) -> bool:
        return False

    async def submit(self, command: OperatorCommand) -> CommandResult:
        return CommandResult(command, False, "read-only console", self.now_s())


async def test_a_read_only_link_refuses_commands_and_q_closes_without_landing() -> None:
    mission = far_goal_mission()
    link = ReadOnlyLink.start(mission)
    app = OperatorApp(link)
    async with app.run_test(size=SMALL) as pilot:
        await until(pilot, lambda: searching(app), "the search")
        await press(pilot, "l")
        await until(pilot, lambda: "refused: read-only console" in notice(app), "the refusal")
        await press(pilot, "q")
        await until(pilot, lambda: not app.is_running, "the console closed")
    assert not link.task.done() and mission.phase is Phase.SEARCH, "closing a read-only console lands nothing"
    assert (await MissionLink.close(link)).outcome is Outcome.ABORTED
