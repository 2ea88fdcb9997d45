"""The operator UI's modal screens: the key help (``?``) and the goal form (``g``)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding, BindingType
from textual.containers import Horizontal, Vertical
from textual.screen import ModalScreen
from textual.widgets import Button, Input, Label, Static

from gcs.console.commands import OperatorCommand
from gcs.console.link import MissionDescription


def help_text(keys: Sequence[tuple[str, str]]) -> Text:
    """Every key and what it does, one per line."""
    text = Text()
    text.append(" Keys\n\n", style="bold")
    width = max((len(key) for key, _ in keys), default=1)
    for key, description in keys:
        text.append(f" {key:>{width}}  ", style="bold cyan")
        text.append(f"{description}\n")
    text.append("\n Escape or ? closes this.", style="dim")
    return text


class HelpScreen(ModalScreen[None]):
    """The list of every key (from the app's own bindings)."""

    DEFAULT_CSS = """
    HelpScreen { align: center middle; }
    HelpScreen > Static { width: auto; max-width: 100%; height: auto; max-height: 100%; border: round $accent;
                          background: $surface; padding: 0 1; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [
        Binding("escape", "close", "close"),
        Binding("question_mark", "close", "close"),
        Binding("q", "close", "close", show=False),
    ]

    def __init__(self, keys: Sequence[tuple[str, str]]) -> None:
        super().__init__()
        self.keys = list(keys)

    def compose(self) -> ComposeResult:
        yield Static(help_text(self.keys), id="help")

    def action_close(self) -> None:
        self.dismiss(None)


def parse_goal(description: MissionDescription, goal_count: int, goal_text: str, coordinates: Sequence[str]) -> OperatorCommand | str:
    """The ``set_goal`` command of the form's fields, or why they are wrong (naming the field).

    ``goal_text`` is the goal's number as the operator counts (1 .. ``goal_count`` moves a
    goal, ``goal_count + 1`` adds one); the position must lie inside the fence.
    """
    try:
        number = int(goal_text.strip())
    except ValueError:
        return f"goal: a whole number 1..{goal_count + 1}, got {goal_text.strip()!r}"
    if not 1 <= number <= goal_count + 1:
        return f"goal: 1..{goal_count} moves a goal, {goal_count + 1} adds one; got {number}"
    position = []
    for axis, text in zip("xyz", coordinates, strict=True):
        try:
            value = float(text.strip())
        except ValueError:
            return f"{axis}: a number of metres, got {text.strip()!r}"
        if not math.isfinite(value):
            return f"{axis}: a finite number of metres, got {text.strip()!r}"
        position.append(value)
    point = (position[0], position[1], position[2])
    problem = description.goal_problem(point)
    if problem is not None:
        return problem
    return OperatorCommand.set_goal(number - 1, point)


class GoalScreen(ModalScreen[OperatorCommand | None]):
    """A form for one goal: its number (the next number adds one) and x, y, z in metres, checked
    against the fence before it is submitted; dismissed with the command, or ``None`` when cancelled."""

    DEFAULT_CSS = """
    GoalScreen { align: center middle; }
    GoalScreen > Vertical { width: 64; max-width: 100%; height: auto; border: round $accent; background: $surface;
                            padding: 0 1; }
    GoalScreen Horizontal { height: auto; }
    GoalScreen Input { width: 1fr; }
    GoalScreen #goal-error { color: $error; height: auto; }
    GoalScreen #goal-buttons { height: 3; }
    """
    BINDINGS: ClassVar[list[BindingType]] = [Binding("escape", "cancel", "cancel")]

    def __init__(self, description: MissionDescription, goals_m: Sequence[tuple[float, float, float]], goal_index: int) -> None:
        super().__init__()
        self.description = description
        self.goals_m = list(goals_m)
        self.goal_index = min(max(goal_index, 0), len(self.goals_m))
        self.error = ""

    def compose(self) -> ComposeResult:
        low, high = self.description.fence_min_m, self.description.fence_max_m
        current = self.goals_m[self.goal_index] if self.goal_index < len(self.goals_m) else None
        with Vertical():
            yield Label(f"Goal number (1..{len(self.goals_m)} moves one, {len(self.goals_m) + 1} adds one), x, y, z in metres")
            yield Label(f"inside the fence: x {low[0]:g}..{high[0]:g}, y {low[1]:g}..{high[1]:g}, z {low[2]:g}..{high[2]:g} m")
            with Horizontal():
                yield Input(str(self.goal_index + 1), placeholder="goal", id="goal-number")
                for axis, value in zip("xyz", current or (math.nan,) * 3, strict=True):
                    yield Input("" if current is None else f"{value:g}", placeholder=f"{axis} m", id=f"goal-{axis}")
            yield Label("", id="goal-error")
            with Horizontal(id="goal-buttons"):
                yield Button("Set goal", variant="primary", id="goal-submit")
                yield Button("Cancel", id="goal-cancel")

    def on_mount(self) -> None:
        self.query_one("#goal-x", Input).focus()

    def check(self) -> OperatorCommand | str:
        """The command the fields make now, or what is wrong with them."""
        fields = [self.query_one(f"#goal-{name}", Input).value for name in ("number", "x", "y", "z")]
        return parse_goal(self.description, len(self.goals_m), fields[0], fields[1:])

    def submit(self) -> None:
        result = self.check()
        if isinstance(result, str):
            self.error = result
            self.query_one("#goal-error", Label).update(result)
            return
        self.dismiss(result)

    def on_input_submitted(self, _event: Input.Submitted) -> None:
        self.submit()

    def on_button_pressed(self, event: Button.Pressed) -> None:
        if event.button.id == "goal-submit":
            self.submit()
        else:
            self.dismiss(None)

    def action_cancel(self) -> None:
        self.dismiss(None)
