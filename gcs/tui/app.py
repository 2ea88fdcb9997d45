"""The operator's terminal UI (Textual): watch a mission and command it.

The UI talks to a :class:`~gcs.console.link.ConsoleLink`, never to a mission:
the same screen serves a mission flying in this process
(:meth:`OperatorApp.for_mission`, a :class:`~gcs.console.local.MissionLink`),
one flying elsewhere and a log played back. Every command is an
:class:`~gcs.console.commands.OperatorCommand` handed to the link's
``submit``; a refusal shows in the status line and, like every command, in
the log. Closing or crashing the UI cannot leave a vehicle uncommanded: a
mission flying in this process is landed when the app goes away mid-flight
(:meth:`OperatorApp.finish`).

The app reads an :class:`~gcs.tui.view.OperatorView` that the link pushes
into, and redraws at most :data:`REFRESH_HZ` times a second, only what changed.
The keys are :data:`KEYS` (``?`` lists them; Ctrl-P finds every action).
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from rich.text import Text
from textual.app import App, ComposeResult, SystemCommand
from textual.binding import Binding, BindingType
from textual.containers import Horizontal
from textual.css.query import NoMatches
from textual.screen import Screen
from textual.widget import Widget
from textual.widgets import Footer, Static

from gcs.console.commands import OperatorCommand
from gcs.console.link import ConsoleLink, MissionEnd
from gcs.console.local import MissionLink
from gcs.mission import Mission, RunSummary
from gcs.mission.confirm import ConfirmWindow, Press
from gcs.outcome import Outcome
from gcs.tui.arena_map import render_arena
from gcs.tui.logging_capture import capture_logging
from gcs.tui.panels import PINNED_ROWS, counters_text, log_panel_text, pinned_text, status_text
from gcs.tui.screens import GoalScreen, HelpScreen
from gcs.tui.vehicle_table import TABLE_WIDTH, VehicleTable, cells_of
from gcs.tui.view import Level, OperatorView

__all__ = ["KEYS", "OperatorApp", "counters_text", "fly_with_operator_ui", "heavy_redraw_every", "status_text"]

log = logging.getLogger(__name__)

REFRESH_HZ = 10.0
VEHICLES_PER_FULL_RATE = 200
"""Up to this many vehicles the table, map and log redraw at :data:`REFRESH_HZ`; each
further 200 divide that rate once more, down to :data:`REFRESH_HZ` / :data:`MAX_SLOWDOWN`."""
MAX_SLOWDOWN = 5
FIXED_ROWS = 2 + 3 + 1
"""Rows of the status, the counters and the footer."""
MIN_MIDDLE_ROWS = 7
MIN_LOG_ROWS = 4
NO_SELECTION = "select a vehicle first: up/down, j/k, 1-9 or a click"


@dataclass(frozen=True)
class Key:
    """One key of the console: the keys (Textual names), its action, what it does; ``footer``: shown in the footer."""

    keys: str
    action: str
    description: str
    shown_as: str
    footer: str = ""  # its short name in the footer; "": not in the footer


KEYS: tuple[Key, ...] = (
    Key("up,k", "select_previous", "select the vehicle above", "up k"),
    Key("down,j", "select_next", "select the vehicle below", "down j"),
    Key(",".join(str(number) for number in range(1, 10)), "", "select vehicle 1-9 (the map's labels)", "1-9"),
    Key("L", "land_selected", "land the selected vehicle (the others fly on)", "L", footer="land"),
    Key("h", "hold_selected", "hold the selected vehicle in place", "h", footer="hold"),
    Key("r", "resume_selected", "return the selected vehicle to the search", "r", footer="resume"),
    Key("p", "toggle_pause", "pause the search (the swarm holds) / resume it", "p", footer="pause"),
    Key("g", "goal_form", "add or move a goal (checked against the fence)", "g", footer="goal"),
    Key("a", "acknowledge", "acknowledge the pinned alarms", "a", footer="ack"),
    Key("l", "land_all", "land every vehicle", "l", footer="land all"),
    Key("e", "emergency_stop", "EMERGENCY STOP: every motor off (press twice within 3 s)", "e e", footer="E-STOP"),
    Key("question_mark", "help", "this help", "?", footer="help"),
    Key("q", "safe_quit", "quit: lands every vehicle first, closes after the landing", "q", footer="quit"),
    Key("ctrl+c", "land_all", "land every vehicle", "Ctrl-C"),
    Key("ctrl+q", "safe_quit", "quit (as q)", "Ctrl-Q"),
    Key("ctrl+p", "command_palette", "the command palette: every action by name", "Ctrl-P"),
)
"""Every key of the console (the help screen lists these)."""

PALETTE: tuple[tuple[str, str, str], ...] = (
    ("Land all", "land every vehicle", "land_all"),
    ("Emergency stop", "every motor off (confirm with a second e within 3 s)", "emergency_stop"),
    ("Land selected vehicle", "supervised landing of the selected vehicle", "land_selected"),
    ("Hold selected vehicle", "hold the selected vehicle in place", "hold_selected"),
    ("Resume selected vehicle", "return the selected vehicle to the search", "resume_selected"),
    ("Pause or resume the search", "the swarm holds while paused; the bests are kept", "toggle_pause"),
    ("Add or move a goal", "a form checked against the fence", "goal_form"),
    ("Acknowledge alarms", "unpin the pinned alarms", "acknowledge"),
    ("Select next vehicle", "move the selection down", "select_next"),
    ("Select previous vehicle", "move the selection up", "select_previous"),
    ("Help: keys", "every key of the console", "help"),
    ("Land and quit", "land every vehicle, close after the landing", "safe_quit"),
)
"""The console's commands in the command palette: title, help, action."""


class LogPanel(Widget):
    """The newest lines of the operator's log, as many as fit (drawn at the size it has when drawn)."""

    def __init__(self, view: OperatorView, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self.view = view

    def render(self) -> Text:
        return log_panel_text(self.view.tail(max(self.content_size.height, 1)))


def heavy_redraw_every(vehicle_count: int) -> int:
    """Redraw the table, map and log every this many refreshes for a swarm of ``vehicle_count``."""
    return min(MAX_SLOWDOWN, max(1, math.ceil(vehicle_count / VEHICLES_PER_FULL_RATE)))


def _bindings() -> list[BindingType]:
    bindings: list[BindingType] = []
    for key in KEYS:
        if key.action == "command_palette":
            continue  # Textual's own binding
        if not key.action:  # the number keys
            bindings += [Binding(str(number), f"select_number({number})", f"select {number}", show=False) for number in range(1, 10)]
            continue
        priority = key.keys in ("ctrl+c", "ctrl+q")
        bindings.append(Binding(key.keys, key.action, key.footer or key.description, show=bool(key.footer), priority=priority))
    return bindings


class OperatorApp(App[RunSummary | None]):
    """Vehicles, map, log and the operator's keys for one mission, through a :class:`ConsoleLink`."""

    TITLE = "FlySafe GCS"
    CSS = f"""
    #status {{ height: 2; }}
    #counters {{ height: 3; }}
    #pinned {{ height: auto; max-height: {PINNED_ROWS + 1}; border-top: solid $error; display: none; }}
    #middle {{ height: 7; }}
    #vehicles {{ width: {TABLE_WIDTH + 1}; height: 1fr; }}
    #map {{ width: 1fr; height: 1fr; }}
    #log {{ height: 1fr; min-height: 3; border-top: solid $accent; }}
    #status, #counters, #pinned, #log {{ text-wrap: nowrap; text-overflow: ellipsis; }}
    """
    BINDINGS: ClassVar[list[BindingType]] = _bindings()

    @classmethod
    def for_mission(cls, mission: Mission) -> OperatorApp:
        """Start flying ``mission`` (as its own task, on the running loop) and make its UI."""
        return cls(MissionLink.start(mission))

    async def finish(self) -> RunSummary | None:
        """After the UI has closed: close the link (an owned mission still flying is landed first) and
        return the mission's summary."""
        return await self.link.close()

    def __init__(self, link: ConsoleLink) -> None:
        super().__init__()
        self.link = link
        self.description = link.description
        self.view = OperatorView(self.description.vehicle_ids, goals_m=self.description.goals_m)
        self.thresholds = self.description.thresholds
        self.view.attach(link)
        self._end: MissionEnd | None = None
        self._stop_end_listener: Callable[[], None] = lambda: None
        self._drawn_version = -1
        self._drawn_line = -1
        self.emergency_confirm = ConfirmWindow()
        self.key_clock = time.monotonic  # when a key press is handled (tests set their own)
        self._notice_serial = 0
        self._quitting = False
        self._notice = ""
        self._restore_logging: Callable[[], None] = lambda: None
        self._refreshes = 0
        self._unmounted = False
        self.heavy_every = heavy_redraw_every(len(self.description.vehicle_ids))

    @property
    def mission(self) -> Mission:
        """The mission flying in this process (only for an in-process link)."""
        if not isinstance(self.link, MissionLink):
            raise AttributeError("this console's mission flies elsewhere")
        return self.link.mission

    @property
    def mission_task(self) -> asyncio.Task[RunSummary]:
        """The task flying the mission (only for an in-process link)."""
        if not isinstance(self.link, MissionLink):
            raise AttributeError("this console's mission flies elsewhere")
        return self.link.task

    @property
    def selected(self) -> str | None:
        """The selected vehicle's id, if any."""
        index = self.query_one("#vehicles", VehicleTable).selected
        return None if index is None else self.view.vehicle_ids[index]

    # -- layout ---------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Static(id="status")
        yield Static(id="counters")
        yield Static(id="pinned")
        with Horizontal(id="middle"):
            yield VehicleTable(id="vehicles")
            yield Static(id="map")
        yield LogPanel(self.view, id="log")
        yield Footer()

    def on_mount(self) -> None:
        self._restore_logging = capture_logging(self.view, self.link.now_s)
        self._stop_end_listener = self.link.on_end(self._mission_ended)
        pinned = self.query_one("#pinned", Static)
        pinned.border_title = "ALARMS: a acknowledges"
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_view)
        self.refresh_view(everything=True)

    def on_resize(self) -> None:
        self._size_middle()

    def _size_middle(self) -> None:
        """The table as tall as the swarm needs (and the map beside it), the log the rest, at least
        :data:`MIN_LOG_ROWS` rows of it."""
        fixed = FIXED_ROWS + (self.query_one("#pinned", Static).outer_size.height if self.view.alarms else 0)
        room = self.size.height - fixed - MIN_LOG_ROWS - 1
        wanted = max(len(self.view.vehicle_ids) + 1, MIN_MIDDLE_ROWS)
        height = max(min(wanted, room), MIN_MIDDLE_ROWS)
        middle = self.query_one("#middle")
        if middle.styles.height is None or middle.styles.height.value != height:
            middle.styles.height = height

    def on_unmount(self) -> None:
        self._unmounted = True  # a mission that outlives the UI draws nothing
        self._stop_end_listener()
        self._restore_logging()
        self.view.detach()

    def get_system_commands(self, screen: Screen) -> Iterable[SystemCommand]:
        """Textual's command palette: every console action, then Textual's own commands."""
        for title, help_text, action in PALETTE:
            yield SystemCommand(title, help_text, getattr(self, f"action_{action}"))
        yield from super().get_system_commands(screen)

    # -- drawing --------------------------------------------------------------

    def refresh_view(self, *, everything: bool = False) -> None:
        """Redraw what changed since the last redraw: the status line every time, the table,
        map and log every :attr:`heavy_every`-th time (a big swarm is redrawn less often, so
        the UI never takes the control loop's share of the event loop)."""
        view = self.view
        now_s = self.link.now_s()
        try:
            status = self.query_one("#status", Static)
        except NoMatches:  # the UI is closing: its widgets go before on_unmount runs, a queued redraw may still come
            return
        status.update(status_text(self.description, view, now_s, self._notice), layout=False)
        self._refreshes += 1
        if not everything and self._refreshes % self.heavy_every:
            return
        self._draw_table(now_s)
        if view.version == self._drawn_version:
            return
        self._drawn_version = view.version
        self.query_one("#counters", Static).update(counters_text(view), layout=False)
        self._draw_pinned()
        self._draw_map()
        if view.last_line_number != self._drawn_line:
            self._drawn_line = view.last_line_number
            self.query_one("#log", LogPanel).refresh()

    def _draw_pinned(self) -> None:
        pinned = self.query_one("#pinned", Static)
        shown = bool(self.view.alarms)
        if shown:
            pinned.update(pinned_text(self.view))
        if pinned.display != shown:
            pinned.display = shown
            self.call_after_refresh(self._size_middle)

    def _draw_table(self, now_s: float) -> None:
        """Prepare the lines on screen (and of vehicles not listed yet); a big swarm costs a screenful."""
        table = self.query_one("#vehicles", VehicleTable)
        view = self.view
        vehicle_ids, states, thresholds = view.vehicle_ids, view.states, self.thresholds
        held = view.held if not view.paused else set(vehicle_ids)

        def cells(index: int) -> list[tuple[str, str]]:
            return cells_of(index, states.get(vehicle_ids[index]), now_s, thresholds, held=vehicle_ids[index] in held)

        table.extend([cells(index) for index in range(table.row_count, len(vehicle_ids))])
        for index in table.visible_rows():
            table.set_row(index, cells(index))

    def _draw_map(self) -> None:
        widget = self.query_one("#map", Static)
        width, height = widget.size.width, widget.size.height
        if width < 4 or height < 4:
            return
        states = [self.view.states.get(vehicle_id) for vehicle_id in self.view.vehicle_ids]
        positions = np.array([state.position_m if state else (np.nan,) * 3 for state in states]).reshape(-1, 3)
        flight_states = np.array([state.flight_state.value if state else "unknown" for state in states], dtype=str)
        description = self.description
        widget.update(
            render_arena(
                positions, flight_states, np.array(self.view.goals_m).reshape(-1, 3), self.view.goals_found,
                np.array(description.arena_min_m), np.array(description.arena_max_m), width, height,
                description.obstacle_set,
            ),
            layout=False,  # the map fills its fixed place: its size never changes with its content
        )  # fmt: skip

    def _say(self, notice: str) -> None:
        self._notice = notice
        self.refresh_view(everything=True)

    # -- selecting ------------------------------------------------------------

    def _select(self, index: int | None) -> None:
        table = self.query_one("#vehicles", VehicleTable)
        count = len(self.view.vehicle_ids)
        if index is None or not count:
            table.select(None)
            return
        table.select(min(max(index, 0), count - 1))
        self._say("")

    def action_select_next(self) -> None:
        current = self.query_one("#vehicles", VehicleTable).selected
        self._select(0 if current is None else current + 1)

    def action_select_previous(self) -> None:
        current = self.query_one("#vehicles", VehicleTable).selected
        self._select(0 if current is None else current - 1)

    def action_select_number(self, number: int) -> None:
        if 1 <= number <= len(self.view.vehicle_ids):
            self._select(number - 1)
        else:
            self._say(f"no vehicle {number}")

    def on_vehicle_table_clicked(self, message: VehicleTable.Clicked) -> None:
        self._select(message.index)

    # -- operator commands ----------------------------------------------------

    async def submit(self, command: OperatorCommand, *, note: str = "") -> bool:
        """Hand ``command`` to the link; a refusal is shown in the notice. Returns whether it was accepted."""
        result = await self.link.submit(command)
        self._say(note if result.accepted else f"refused: {result.reason}")
        return result.accepted

    async def _submit_for_selected(self, make: Callable[[str], OperatorCommand]) -> None:
        vehicle_id = self.selected
        if vehicle_id is None:
            self._say(NO_SELECTION)
            return
        await self.submit(make(vehicle_id))

    async def action_land_selected(self) -> None:
        await self._submit_for_selected(OperatorCommand.land)

    async def action_hold_selected(self) -> None:
        await self._submit_for_selected(OperatorCommand.hold)

    async def action_resume_selected(self) -> None:
        await self._submit_for_selected(OperatorCommand.resume)

    async def action_toggle_pause(self) -> None:
        if self.view.paused:
            await self.submit(OperatorCommand.resume_search())
        else:
            await self.submit(OperatorCommand.pause_search(), note="search paused: p resumes")

    def action_goal_form(self) -> None:
        """The goal form, opened on the goal being searched for."""
        progress = self.view.progress
        goal_index = progress.goal_index if progress is not None else self.view.goals_found
        self.push_screen(GoalScreen(self.description, self.view.goals_m, goal_index), self._goal_entered)

    async def _goal_entered(self, command: OperatorCommand | None) -> None:
        if command is not None:
            await self.submit(command, note=command.describe())

    def action_acknowledge(self) -> None:
        count = self.view.acknowledge()
        self._say(f"{count} alarm{'s' if count != 1 else ''} acknowledged" if count else "no alarm to acknowledge")

    def action_help(self) -> None:
        self.push_screen(HelpScreen([(key.shown_as, key.description) for key in KEYS]))

    async def action_land_all(self) -> None:
        if self.link.ended:
            return
        await self.submit(OperatorCommand.land_all(), note="landing all")

    async def action_emergency_stop(self) -> None:
        """``e`` warns; ``e`` again within the window (not the same key repeating) cuts every motor."""
        if self.link.ended:
            return
        press = self.emergency_confirm.press(self.key_clock())
        if press is Press.REPEAT:
            return
        if press is Press.FIRST:
            self._notice_serial += 1
            self.set_timer(self.emergency_confirm.window_s, lambda serial=self._notice_serial: self._clear_notice(serial))
            self._say(f"EMERGENCY STOP: e again within {self.emergency_confirm.window_s:g} s")
            return
        await self.submit(OperatorCommand.emergency_stop(), note="EMERGENCY STOP sent")

    def _clear_notice(self, serial: int) -> None:
        if serial == self._notice_serial and self._notice.startswith("EMERGENCY STOP: e again"):
            self._notice = ""

    async def action_safe_quit(self) -> None:
        """Close now if the mission is over or flies elsewhere; otherwise land everything and close when it is."""
        if self.link.ended or not self.link.owns_mission:
            self.exit(self._summary())
            return
        if not self._quitting:
            self._quitting = True
            self.view.note(self.link.now_s(), Level.WARNING, "operator: quit (landing first)")
            await self.submit(OperatorCommand.land_all(), note="landing all; closing after the landing")

    async def action_quit(self) -> None:  # Textual's own quit goes the safe way too
        await self.action_safe_quit()

    def _mission_ended(self, end: MissionEnd) -> None:
        if self._unmounted:  # the callback was already queued when the UI went away
            return
        self._end = end
        summary = end.summary
        now_s = self.link.now_s()
        if summary is None:
            self.view.note(now_s, Level.ERROR, end.error or "mission stopped")
        else:
            for line in summary.format().splitlines():
                self.view.note(now_s, Level.GOOD if summary.outcome is Outcome.SUCCESS else Level.WARNING, line)
        self._say("mission over: q to close" if not self._quitting else "")
        if self._quitting:
            self.exit(summary)

    def _summary(self) -> RunSummary | None:
        if self._end is None and self.link.ended and isinstance(self.link, MissionLink):  # ended, its callback still queued
            self._end = MissionLink.end_of(self.link.task)
        return self._end.summary if self._end is not None else None


async def fly_with_operator_ui(mission: Mission, *, headless: bool = False) -> RunSummary:
    """Fly ``mission`` with the operator UI on this terminal; returns the mission's summary."""
    app = OperatorApp.for_mission(mission)
    try:
        await app.run_async(headless=headless)
    finally:
        summary = await app.finish()
    assert summary is not None, "an in-process mission always ends with a summary"
    return summary
