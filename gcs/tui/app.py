"""The operator's terminal UI (Textual) for a mission in flight.

The UI watches; it never flies. The mission runs as its own task beside the
app (:meth:`OperatorApp.for_mission`), so closing or crashing the UI cannot
leave a vehicle uncommanded: when the app goes away mid-flight,
:meth:`OperatorApp.finish` tells the mission to land everything and awaits it. The app reads an
:class:`~gcs.tui.view.OperatorView` that the mission's bus pushes into,
and redraws at most :data:`REFRESH_HZ` times a second, only what changed.

Keys: ``l`` (or Ctrl-C) lands every vehicle (the supervisor's land-all), ``e`` twice
within 3 s (:class:`~gcs.mission.confirm.ConfirmWindow`; the same key
repeating does not count) cuts every motor, ``q`` (or Ctrl-Q)
lands everything first and closes when the mission has ended.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable
from typing import ClassVar

import numpy as np
from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal
from textual.css.query import NoMatches
from textual.widgets import Footer, RichLog, Static

from gcs.console.commands import OperatorCommand
from gcs.console.link import ConsoleLink, MissionDescription, MissionEnd
from gcs.console.local import MissionLink
from gcs.mission import Mission, RunSummary
from gcs.mission.confirm import ConfirmWindow, Press
from gcs.outcome import Outcome
from gcs.tui.arena_map import render_arena
from gcs.tui.logging_capture import capture_logging
from gcs.tui.vehicle_table import TABLE_WIDTH, VehicleTable, cells_of
from gcs.tui.view import Level, LogLine, OperatorView

log = logging.getLogger(__name__)

REFRESH_HZ = 10.0
VEHICLES_PER_FULL_RATE = 200
"""Up to this many vehicles the table, map and log redraw at :data:`REFRESH_HZ`; each
further 200 divide that rate once more, down to :data:`REFRESH_HZ` / :data:`MAX_SLOWDOWN`."""
MAX_SLOWDOWN = 5
LEVEL_STYLES = {Level.INFO: "", Level.GOOD: "bold green", Level.WARNING: "yellow", Level.ERROR: "bold red"}


def heavy_redraw_every(vehicle_count: int) -> int:
    """Redraw the table, map and log every this many refreshes for a swarm of ``vehicle_count``."""
    return min(MAX_SLOWDOWN, max(1, math.ceil(vehicle_count / VEHICLES_PER_FULL_RATE)))


def status_text(description: MissionDescription, view: OperatorView, now_s: float, notice: str) -> Text:
    """The status, two lines that fit 80 columns: mission, algorithm, phase (or outcome), goals, step
    and time; then best fitness, closest approach, tick time and the operator's notice."""
    progress = view.progress
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f" {description.name} ", style="bold reverse")
    text.append(f" {description.algorithm}  ")
    if view.outcome is not None:
        text.append("mission ")
        text.append(view.outcome.value.upper(), style="bold green" if view.outcome is Outcome.SUCCESS else "bold yellow")
    else:
        text.append("phase ")
        text.append(view.phase.value.upper(), style="bold")
    goals_total = len(view.goals_m)
    text.append(f"  goals {view.goals_found}/{goals_total}", style="bold green" if view.goals_found == goals_total else "")
    if progress is not None:
        text.append(f"  step {progress.step}/{progress.max_steps}")
    text.append(f"  t {now_s:.1f} s\n")
    if progress is not None:
        text.append(f" best {progress.global_best_fitness:.2f}")
        separation = progress.min_separation_m
        text.append(f"  min sep {separation:.2f} m" if math.isfinite(separation) else "  min sep –")
        text.append(f"  tick {progress.tick_duration_s * 1e3:.1f} ms")
    else:
        text.append(" waiting for the search")
    if notice:
        text.append("  ")
        text.append(notice, style="bold red reverse")
    return text


WATCHED_KINDS = (
    "collision", "battery_critical", "battery_low", "link_lost", "link_degraded", "failsafe", "driver_fault",
    "pose_stale", "geofence_breach", "separation_warning",
)  # fmt: skip
"""Event kinds counted in red on the safety lines once there is one, most urgent first."""


def counters_text(view: OperatorView) -> Text:
    """Three lines, since the start: supervisor interventions per rule; the swarm's link errors
    (malformed, truncated, unknown, lost); the count of each event kind that needs attention."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(" safety ", style="reverse")
    rules = ", ".join(f"{rule} {count}" for rule, count in sorted(view.interventions.items())) or "no interventions"
    text.append(f" {rules}\n")
    text.append(" link   ", style="reverse")
    for counter, count in view.link_totals.items():
        text.append(f" {counter.value} ")
        text.append(str(count), style="bold red" if count else "")
    text.append("\n")
    text.append(" alarms ", style="reverse")
    alarms = [f"{kind} {view.event_counts[kind]}" for kind in WATCHED_KINDS if view.event_counts[kind]]
    text.append(" " + ", ".join(alarms) if alarms else " none", style="bold red" if alarms else "")
    return text


def log_text(line: LogLine) -> Text:
    """One log line: time, vehicle, the text in its level's colour; an alarm marked ``ALARM``."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f"{line.time_s:7.2f} ", style="dim")
    if line.alarm:
        text.append("ALARM", style=f"{LEVEL_STYLES[line.level]} reverse".strip())
        text.append(" ")
    if line.vehicle_id:
        text.append(f"{line.vehicle_id}: ", style="bold")
    text.append(line.text, style=LEVEL_STYLES[line.level])
    return text


class OperatorApp(App[RunSummary | None]):
    """Vehicles, map, log and the operator's keys for one mission."""

    TITLE = "FlySafe GCS"
    CSS = f"""
    #status {{ height: 2; }}
    #counters {{ height: 3; }}
    #middle {{ height: 1fr; }}
    #vehicles {{ width: {TABLE_WIDTH + 1}; height: 1fr; }}
    #map {{ width: 1fr; height: 1fr; min-width: 12; }}
    #log {{ height: 12; max-height: 40%; border-top: solid $accent; }}
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("l", "land_all", "land all"),
        Binding("e", "emergency_stop", "EMERGENCY STOP (twice)"),
        Binding("q", "safe_quit", "land and quit"),
        Binding("ctrl+q", "safe_quit", "land and quit", show=False, priority=True),
        Binding("ctrl+c", "land_all", "land all", show=False, priority=True),
    ]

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
        self._drawn_line = 0
        self.emergency_confirm = ConfirmWindow()
        self.key_clock = time.monotonic  # when a key press is handled (tests set their own)
        self._notice_serial = 0
        self._quitting = False
        self._notice = ""
        self._restore_logging = lambda: None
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

    # -- layout ---------------------------------------------------------------

    def compose(self) -> ComposeResult:
        yield Static(id="status")
        yield Static(id="counters")
        with Horizontal(id="middle"):
            yield VehicleTable(id="vehicles")
            yield Static(id="map")
        yield RichLog(id="log", max_lines=2000, wrap=False, markup=False)
        yield Footer()

    def on_mount(self) -> None:
        self._restore_logging = capture_logging(self.view, self.link.now_s)
        self._stop_end_listener = self.link.on_end(self._mission_ended)
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_view)
        self.refresh_view(everything=True)

    def on_unmount(self) -> None:
        self._unmounted = True  # a mission that outlives the UI draws nothing
        self._stop_end_listener()
        self._restore_logging()
        self.view.detach()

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
        self._draw_map()
        log_widget = self.query_one("#log", RichLog)
        for line in view.lines_after(self._drawn_line):
            log_widget.write(log_text(line))
        self._drawn_line = view.last_line_number

    def _draw_table(self, now_s: float) -> None:
        """Prepare the lines on screen (and of vehicles not listed yet); a big swarm costs a screenful."""
        table = self.query_one("#vehicles", VehicleTable)
        vehicle_ids = self.view.vehicle_ids
        states = self.view.states
        thresholds = self.thresholds
        table.extend(
            [cells_of(index, states.get(vehicle_ids[index]), now_s, thresholds) for index in range(table.row_count, len(vehicle_ids))]
        )
        for index in table.visible_rows():
            table.set_row(index, cells_of(index, states.get(vehicle_ids[index]), now_s, thresholds))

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
            ),
            layout=False,  # the map fills its fixed place: its size never changes with its content
        )  # fmt: skip

    # -- operator actions -----------------------------------------------------

    async def submit(self, command: OperatorCommand, *, note: str = "") -> bool:
        """Hand ``command`` to the link; a refusal is shown in the notice. Returns whether it was accepted."""
        result = await self.link.submit(command)
        if not result.accepted:
            self._notice = f"refused: {result.reason}"
        elif note:
            self._notice = note
        self.refresh_view(everything=True)
        return result.accepted

    async def action_land_all(self) -> None:
        if self.link.ended:
            return
        await self.submit(OperatorCommand.land_all())

    async def action_emergency_stop(self) -> None:
        """``e`` warns; ``e`` again within the window (not the same key repeating) cuts every motor."""
        if self.link.ended:
            return
        press = self.emergency_confirm.press(self.key_clock())
        if press is Press.REPEAT:
            return
        if press is Press.FIRST:
            self._notice = f"EMERGENCY STOP: e again within {self.emergency_confirm.window_s:g} s"
            self._notice_serial += 1
            self.set_timer(self.emergency_confirm.window_s, lambda serial=self._notice_serial: self._clear_notice(serial))
            self.refresh_view(everything=True)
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
        self._notice = "mission over: q to close" if not self._quitting else ""
        self.refresh_view(everything=True)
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
