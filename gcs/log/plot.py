"""``flysafe log plot``: PNG figures of a flight in the style of the paper's Figs. 6 and 7.

- ``paths.png``: each vehicle's x-y path seen from above (a black circle at
  its start, the goals as ``*`` and a star) beside its height over time.
- ``distances.png``: the distance of every pair over time with the
  separation distance and the downdraft radius drawn; the closest pair is
  highlighted. Above :data:`MAX_PAIRS_DRAWN` pairs, the swarm's minimum
  and median nearest-neighbour distance instead.
- ``goal_distance.png``: each vehicle's distance to the goal being searched
  for, with a line where each goal was found.
- ``interventions.png``: the safety supervisor's interventions per second,
  one line per rule, with separation warnings and failsafes marked.

Figures are drawn on matplotlib's Agg canvas (no display, no pyplot state).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from gcs.log.errors import FlightLogError
from gcs.log.reader import FlightLog
from gcs.log.series import (
    event_times,
    events_per_bin,
    goal_distances,
    nearest_neighbour_distances,
    pair_indices,
    pairwise_distances,
)

log = logging.getLogger(__name__)

MAX_PAIRS_DRAWN = 45
"""Up to this many pairs (10 vehicles) every pair gets its own line."""
MAX_VEHICLES_LABELLED = 12
DPI = 120


@dataclass(frozen=True)
class Thresholds:
    """The mission's distances drawn on the plots, metres (NaN: not known)."""

    separation_m: float
    downdraft_radius_m: float
    arena_min_m: tuple[float, float, float] | None
    arena_max_m: tuple[float, float, float] | None
    goals_m: np.ndarray  # (G, 3)


def thresholds_of(flight_log: FlightLog) -> Thresholds:
    """The separation distance, downdraft radius, arena and goals of the logged mission (NaN / None where unreadable)."""
    try:
        config = flight_log.mission_config()
    except FlightLogError as error:
        log.warning("%s; the plots draw no thresholds", error)
        goals = flight_log.mission.get("goals", {}).get("positions_m", [])
        return Thresholds(np.nan, np.nan, None, None, np.asarray(goals, dtype=float).reshape(-1, 3))
    downdraft = config.safety.downdraft
    return Thresholds(
        separation_m=config.separation_m,
        downdraft_radius_m=downdraft.radius_m if downdraft.enabled else np.nan,
        arena_min_m=config.arena.min_m,
        arena_max_m=config.arena.max_m,
        goals_m=np.asarray(config.goals.positions_m, dtype=float).reshape(-1, 3),
    )


def _figure(width_in: float = 10.0, height_in: float = 5.0) -> Figure:
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def _legend(axes: Axes, count: int) -> None:
    if 0 < count <= MAX_VEHICLES_LABELLED:
        axes.legend(fontsize="small", loc="best")


def _threshold_lines(axes: Axes, thresholds: Thresholds) -> None:
    if np.isfinite(thresholds.separation_m):
        axes.axhline(thresholds.separation_m, color="red", linestyle="--", label=f"separation {thresholds.separation_m:g} m")
    if np.isfinite(thresholds.downdraft_radius_m):
        axes.axhline(
            thresholds.downdraft_radius_m, color="purple", linestyle=":", label=f"downdraft radius {thresholds.downdraft_radius_m:g} m"
        )


def plot_paths(flight_log: FlightLog, positions_m: np.ndarray, times_s: np.ndarray, thresholds: Thresholds, path: Path) -> Path:
    """Fig. 6 style: the x-y paths from above, and the height of each vehicle over time."""
    figure = _figure(12.0, 5.0)
    top, height = figure.subplots(1, 2, width_ratios=(1.0, 1.3))
    ids = flight_log.vehicle_ids
    for index, vehicle_id in enumerate(ids):
        line = top.plot(positions_m[:, index, 0], positions_m[:, index, 1], linewidth=1.0, label=vehicle_id)[0]
        known = np.flatnonzero(np.isfinite(positions_m[:, index, :2]).all(axis=1))
        if known.size:
            start = positions_m[known[0], index]
            top.plot(start[0], start[1], "o", markersize=5, markerfacecolor="none", markeredgecolor="black")
        height.plot(times_s, positions_m[:, index, 2], linewidth=1.0, color=line.get_color(), label=vehicle_id)
    if thresholds.arena_min_m is not None and thresholds.arena_max_m is not None:
        low, high = thresholds.arena_min_m, thresholds.arena_max_m
        top.add_patch(Rectangle((low[0], low[1]), high[0] - low[0], high[1] - low[1], fill=False, edgecolor="grey", linestyle="--"))
        top.set_xlim(low[0] - 0.2, high[0] + 0.2)
        top.set_ylim(low[1] - 0.2, high[1] + 0.2)
    markers = ("*", "P", "X", "D", "s", "^")
    for goal_number, goal in enumerate(thresholds.goals_m):
        top.plot(goal[0], goal[1], markers[goal_number % len(markers)], color="black", markersize=12, label=f"goal {goal_number + 1}")
    top.set(title="paths from above", xlabel="x east (m)", ylabel="y north (m)", aspect="equal")
    height.set(title="height", xlabel="mission time (s)", ylabel="z up (m)")
    _legend(top, len(ids) + len(thresholds.goals_m))
    figure.suptitle(f"{flight_log.mission.get('name', '')}: flight paths")
    figure.savefig(path)
    return path


def plot_distances(flight_log: FlightLog, positions_m: np.ndarray, times_s: np.ndarray, thresholds: Thresholds, path: Path) -> Path:
    """Fig. 7a style: the distance between vehicles over time, with the separation and downdraft thresholds."""
    figure = _figure()
    axes = figure.subplots()
    ids = flight_log.vehicle_ids
    count = len(ids)
    first, second = pair_indices(count)
    if 0 < len(first) <= MAX_PAIRS_DRAWN:
        distances = pairwise_distances(positions_m)
        with np.errstate(invalid="ignore"):
            closest = int(np.nanargmin(np.nanmin(distances, axis=0))) if np.isfinite(distances).any() else -1
        for pair in range(len(first)):
            label = f"{ids[first[pair]]}-{ids[second[pair]]}"
            if pair == closest:
                axes.plot(times_s, distances[:, pair], linewidth=2.0, color="tab:blue", label=f"{label} (closest)", zorder=3)
            else:
                axes.plot(times_s, distances[:, pair], linewidth=0.8, alpha=0.7, label=label if len(first) <= 10 else None)
        axes.set_title("distance between each pair of vehicles")
    elif count >= 2:
        nearest = nearest_neighbour_distances(positions_m)
        with np.errstate(all="ignore"):
            axes.plot(times_s, np.nanmin(nearest, axis=1), color="tab:blue", label="closest pair")
            axes.plot(times_s, np.nanmedian(nearest, axis=1), color="tab:green", label="median nearest neighbour")
        axes.set_title(f"distances between {count} vehicles")
    _threshold_lines(axes, thresholds)
    axes.set(xlabel="mission time (s)", ylabel="distance (m)")
    axes.set_ylim(bottom=0.0)
    axes.legend(fontsize="small", loc="upper right")
    figure.savefig(path)
    return path


def plot_goal_distance(flight_log: FlightLog, positions_m: np.ndarray, times_s: np.ndarray, thresholds: Thresholds, path: Path) -> Path:
    """Fig. 7b style: each vehicle's distance to the goal being searched for."""
    figure = _figure()
    axes = figure.subplots()
    goal_index = np.array([tick.goal_index for tick in flight_log.ticks], dtype=int)
    distances = goal_distances(positions_m, thresholds.goals_m, goal_index)
    for index, vehicle_id in enumerate(flight_log.vehicle_ids):
        axes.plot(times_s, distances[:, index], linewidth=1.0, label=vehicle_id)
    for found_s in event_times(flight_log.events, "goal_found"):
        axes.axvline(found_s, color="black", linestyle="--", linewidth=0.8)
    axes.set(title="distance to the current goal (dashed: a goal found)", xlabel="mission time (s)", ylabel="distance (m)")
    axes.set_ylim(bottom=0.0)
    _legend(axes, len(flight_log.vehicle_ids))
    figure.savefig(path)
    return path


def plot_interventions(flight_log: FlightLog, end_s: float, path: Path, bin_s: float = 1.0) -> Path:
    """The safety supervisor's interventions per ``bin_s`` by rule; warnings and failsafes as marks."""
    figure = _figure()
    axes = figure.subplots()
    edges, counts = events_per_bin(flight_log.events, "safety_intervention", "rule", end_s, bin_s)
    centres = 0.5 * (edges[:-1] + edges[1:])
    for rule, values in counts.items():
        axes.step(centres, values, where="mid", label=f"{rule} ({int(values.sum())})")
    for kind, marker, colour in (("separation_warning", "v", "red"), ("failsafe", "x", "black"), ("geofence_breach", "s", "orange")):
        times = event_times(flight_log.events, kind)
        if times.size:
            axes.plot(times, np.zeros_like(times), marker, color=colour, linestyle="none", label=f"{kind} ({times.size})", clip_on=False)
    axes.set(title=f"safety supervisor interventions per {bin_s:g} s", xlabel="mission time (s)", ylabel="interventions")
    if counts or axes.lines:
        axes.legend(fontsize="small", loc="upper right")
    else:
        axes.text(0.5, 0.5, "no interventions", transform=axes.transAxes, ha="center")
    figure.savefig(path)
    return path


def plot_flight_log(flight_log: FlightLog, out_dir: str | Path) -> list[Path]:
    """Write every figure of the module docstring into ``out_dir`` (created); the files written."""
    folder = Path(out_dir)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise FlightLogError(f"{folder}: cannot create the output folder: {error.strerror or error}") from error
    positions = flight_log.positions_array()
    times = flight_log.times_s()
    thresholds = thresholds_of(flight_log)
    end_s = float(times[-1]) if times.size else flight_log.last_time_s
    try:
        return [
            plot_paths(flight_log, positions, times, thresholds, folder / "paths.png"),
            plot_distances(flight_log, positions, times, thresholds, folder / "distances.png"),
            plot_goal_distance(flight_log, positions, times, thresholds, folder / "goal_distance.png"),
            plot_interventions(flight_log, end_s, folder / "interventions.png"),
        ]
    except OSError as error:
        raise FlightLogError(f"{folder}: cannot write a plot: {error.strerror or error}") from error
