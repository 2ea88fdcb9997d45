"""The vehicle table: one line per vehicle, drawn line by line (Textual's line API).

Columns: the map label (``#``), the vehicle, armed (``ARM``), mode (the flight
state, or ``held`` while the operator holds it), link quality and loss,
position, speed, battery (volts per cell and charge, coloured by the mission's
thresholds) and the pose's age. One row can be selected (keys or a click);
it is drawn reversed.

A general-purpose table widget renders every cell through Rich on every
change, which at 10 redraws a second costs more than the control loop it
shares the event loop with. This table keeps one prepared line per vehicle
and draws only the lines on screen, so a thousand vehicles cost what a
screenful does. Line 0 is the header and stays put while the rows scroll.
"""

from __future__ import annotations

import math

import numpy as np
from rich.console import Console
from rich.style import Style
from rich.text import Text
from textual import events
from textual.geometry import Size
from textual.message import Message
from textual.scroll_view import ScrollView
from textual.strip import Strip

from drivers.state import FlightState, VehicleState
from gcs.tui.arena_map import STYLE_OF_STATE, labels_of
from gcs.tui.health import HealthThresholds, battery_cell, link_cell

COLUMNS = ("#", "vehicle", "arm", "mode", "link", "x m", "y m", "z m", "m/s", "battery", "age")
WIDTHS = (1, 7, 3, 8, 8, 5, 5, 5, 4, 9, 4)
RIGHT_ALIGNED = frozenset({"link", "x m", "y m", "z m", "m/s", "battery", "age"})
TABLE_WIDTH = sum(WIDTHS) + len(WIDTHS) - 1
"""Characters of one line: every column, one space apart (the table fits beside a small map at 80 columns)."""
HELD_TEXT, HELD_STYLE = "held", "bold magenta"
"""The mode shown while the operator holds a flying vehicle (or the search is paused)."""
STATE_TEXT = {"taking_off": "takeoff"}
"""Flight states whose name is longer than the state column."""
STALE_AGE_S = 1.0
"""Telemetry older than this shows its age in red."""
_CONSOLE = Console(width=200, color_system="truecolor", legacy_windows=False)
_DEFAULT_THRESHOLDS = HealthThresholds()


def cells_of(
    index: int, state: VehicleState | None, now_s: float, thresholds: HealthThresholds = _DEFAULT_THRESHOLDS, *, held: bool = False
) -> list[tuple[str, str]]:
    """The (text, style) of every column of one vehicle's line; battery and link coloured by ``thresholds``;
    ``held``: the operator holds it (shown as its mode while it flies)."""
    label = str(labels_of(np.array([index]))[0])
    if state is None:
        return [(label, ""), ("", ""), ("", ""), ("no data", "dim")] + [("", "")] * (len(COLUMNS) - 4)
    position = [f"{value:.2f}" if math.isfinite(value) else "–" for value in state.position_m]
    speed = float(np.linalg.norm(state.velocity_mps))
    age_s = state.age_s(now_s)
    flight_state = state.flight_state.value
    if held and state.flight_state in (FlightState.FLYING, FlightState.HOLDING):
        mode = (HELD_TEXT, HELD_STYLE)
    else:
        mode = (STATE_TEXT.get(flight_state, flight_state), STYLE_OF_STATE.get(flight_state, ""))
    return [
        (label, ""),
        (state.vehicle_id, "bold"),
        ("ARM", "bold yellow") if state.armed else ("–", "dim"),
        mode,
        link_cell(state, thresholds),
        (position[0], ""),
        (position[1], ""),
        (position[2], ""),
        (f"{speed:.2f}" if math.isfinite(speed) else "–", ""),
        battery_cell(state, thresholds),
        (f"{min(max(age_s, 0.0), 99.9):.1f}", "bold red" if age_s > STALE_AGE_S else ""),
    ]


def line_text(cells: list[tuple[str, str]]) -> Text:
    """Cells laid out in their columns, one space apart."""
    text = Text(no_wrap=True, overflow="crop")
    for number, ((value, style), column, width) in enumerate(zip(cells, COLUMNS, WIDTHS, strict=True)):
        value = value[:width]
        padded = value.rjust(width) if column in RIGHT_ALIGNED else value.ljust(width)
        text.append(padded, style=style or None)
        if number < len(WIDTHS) - 1:
            text.append(" ")
    return text


def header_text() -> Text:
    return line_text([(column, "bold reverse") for column in COLUMNS])


def strip_of(text: Text) -> Strip:
    return Strip(list(text.render(_CONSOLE)))


_SELECTED = Style(reverse=True)


class VehicleTable(ScrollView):
    """A header and one line per vehicle; only the lines on screen are drawn; one row may be selected."""

    class Clicked(Message):
        """The operator clicked row ``index``."""

        def __init__(self, index: int) -> None:
            super().__init__()
            self.index = index

    DEFAULT_CSS = """
    VehicleTable { height: 1fr; scrollbar-size-vertical: 1; }
    """

    def __init__(self, *, id: str | None = None) -> None:
        super().__init__(id=id)
        self._header = strip_of(header_text())
        self._lines: list[Strip | None] = []  # None: drawn when it first comes on screen
        self._cells: list[tuple[tuple[str, str], ...]] = []
        self._width = TABLE_WIDTH
        self.selected: int | None = None

    @property
    def row_count(self) -> int:
        return len(self._lines)

    def visible_rows(self) -> range:
        """Row indices on screen now (below the header)."""
        first = max(int(self.scroll_offset.y), 0)
        return range(first, min(first + max(self.size.height - 1, 0), len(self._lines)))

    def extend(self, rows: list[list[tuple[str, str]]]) -> None:
        """Append rows (one layout for all of them)."""
        if not rows:
            return
        self._lines.extend([None] * len(rows))
        self._cells.extend(tuple(cells) for cells in rows)
        self.virtual_size = Size(self._width, len(self._lines) + 1)
        self.refresh()

    def set_row(self, index: int, cells: list[tuple[str, str]]) -> None:
        """Replace row ``index``; redrawn only if a cell changed."""
        key = tuple(cells)
        if self._cells[index] == key:
            return
        self._lines[index] = None
        self._cells[index] = key
        self._refresh_row(index)

    def select(self, index: int | None) -> None:
        """Select row ``index`` (``None``: none), scrolled into view."""
        if index == self.selected:
            return
        previous, self.selected = self.selected, index
        for row in (previous, index):
            if row is not None:
                self._refresh_row(row)
        if index is not None:
            top = int(self.scroll_offset.y)
            rows_on_screen = max(self.size.height - 1, 1)
            if index < top:
                self.scroll_to(y=index, animate=False, immediate=True)
            elif index >= top + rows_on_screen:
                self.scroll_to(y=index - rows_on_screen + 1, animate=False, immediate=True)

    def _refresh_row(self, index: int) -> None:
        y = index - int(self.scroll_offset.y) + 1
        if 1 <= y < self.size.height:
            self.refresh_line(y)

    def on_click(self, event: events.Click) -> None:
        index = int(self.scroll_offset.y) + event.y - 1
        if event.y >= 1 and 0 <= index < len(self._lines):
            self.post_message(self.Clicked(index))

    def row_cells(self, index: int) -> tuple[tuple[str, str], ...]:
        """The (text, style) cells of row ``index`` as drawn."""
        return self._cells[index]

    def render_line(self, y: int) -> Strip:
        width = self.size.width
        if y == 0:
            return self._header.crop_extend(0, width, None)
        index = int(self.scroll_offset.y) + y - 1
        if index >= len(self._lines):
            return Strip.blank(width)
        line = self._lines[index]
        if line is None:
            line = self._lines[index] = strip_of(line_text(list(self._cells[index])))
        if index == self.selected:
            return line.crop_extend(0, self._width, None).apply_style(_SELECTED).crop_extend(0, width, None)
        return line.crop_extend(0, width, None)
