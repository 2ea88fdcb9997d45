"""The text of the UI's panels: status lines, counters, log lines and pinned alarms. No Textual here."""

from __future__ import annotations

import math

from rich.text import Text

from gcs.console.link import MissionDescription
from gcs.outcome import Outcome
from gcs.tui.view import Level, LogLine, OperatorView

LEVEL_STYLES = {Level.INFO: "", Level.GOOD: "bold green", Level.WARNING: "yellow", Level.ERROR: "bold red"}
WATCHED_KINDS = (
    "collision", "battery_critical", "battery_low", "link_lost", "link_degraded", "failsafe", "driver_fault",
    "pose_stale", "geofence_breach", "obstacle_intrusion", "separation_warning",
)  # fmt: skip
"""Event kinds counted in red on the safety lines once there is one, most urgent first."""
PINNED_ROWS = 3
"""Pinned alarm lines shown at most; older ones are counted on the last."""


def status_text(description: MissionDescription, view: OperatorView, now_s: float, notice: str) -> Text:
    """The status, two lines that fit 80 columns: mission, algorithm, phase (``PAUSED`` while the search
    is paused; the outcome at the end), goals, step and time; then best fitness, closest approach, tick time
    and the operator's notice."""
    progress = view.progress
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f" {description.name} ", style="bold reverse")
    text.append(f" {description.algorithm}  ")
    if view.outcome is not None:
        text.append("mission ")
        text.append(view.outcome.value.upper(), style="bold green" if view.outcome is Outcome.SUCCESS else "bold yellow")
    elif view.paused:
        text.append("phase ")
        text.append("PAUSED", style="bold magenta reverse")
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
    """One log line: the last time, vehicle, the text in its level's colour, ``x37, since 3.2 s`` for a
    condition seen 37 times since 3.2 s; an alarm marked ``ALARM``."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f"{line.time_s:7.2f} ", style="dim")
    if line.alarm:
        text.append("ALARM", style=f"{LEVEL_STYLES[line.level]} reverse".strip())
        text.append(" ")
    if line.vehicle_id:
        text.append(f"{line.vehicle_id}: ", style="bold")
    text.append(line.text, style=LEVEL_STYLES[line.level])
    if line.count > 1:
        first_s = line.first_time_s if math.isfinite(line.first_time_s) else line.time_s
        text.append(f" x{line.count}, since {first_s:.1f} s", style="bold")
    return text


def _rows(texts: list[Text]) -> Text:
    """Texts one per row, never wrapped (cut with an ellipsis)."""
    joined = Text("\n").join(texts)
    joined.no_wrap, joined.overflow = True, "ellipsis"
    return joined


def log_panel_text(lines: list[LogLine]) -> Text:
    """Log lines, one per row."""
    return _rows([log_text(line) for line in lines])


def pinned_text(view: OperatorView, rows: int = PINNED_ROWS) -> Text:
    """The pinned alarms, newest last, at most ``rows`` lines (the first says how many more there are)."""
    alarms = list(view.alarms.values())
    shown = alarms[-rows:]
    hidden = len(alarms) - len(shown)
    texts = [log_text(line) for line in shown]
    if hidden and texts:
        texts[0] = Text.assemble((f"+{hidden} older ", "bold red"), texts[0])
    return _rows(texts)
