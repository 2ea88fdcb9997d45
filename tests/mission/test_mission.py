"""End-to-end missions on the simulated clock."""

import asyncio
from pathlib import Path

import numpy as np
import pytest

from drivers.errors import LinkLost
from drivers.sim import SimDriver
from drivers.state import FlightState
from gcs.cli import main
from gcs.config.loader import load_mission
from gcs.events import DriverFault, PhaseChanged
from gcs.log import read_flight_log
from gcs.mission import Mission, MissionSetupError, Outcome
from gcs.mission.timing import TickTimer
from gcs.outcome import Phase
from sim.placement import PlacementError, random_floor_positions
from tests.small_search import in_small_arena

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"


def _config(**changes):
    config = load_mission(EXAMPLE)
    return config.model_copy(update=changes) if changes else config


MACHINE_LINES = ("tick time", "flight log")
"""The demo's lines that differ by machine (tick times) or run (the log's time stamp)."""


def readme_demo_lines() -> list[str]:
    """The summary lines the README says ``make demo`` prints, less :data:`MACHINE_LINES`."""
    readme = (EXAMPLE.parents[1] / "README.md").read_text(encoding="utf-8")
    block = readme.split("`make demo` prints", 1)[1].split("```", 2)[1]
    return [line for line in block.strip().splitlines() if not line.startswith(MACHINE_LINES)]


def test_the_readme_demo_command_finds_both_goals_with_no_crash_and_logs_the_flight(tmp_path, capsys):
    """`flysafe run examples/sim-search.yaml --fast`, as the README has it (with the log put in tmp_path)."""
    log_path = tmp_path / "flight.mcap"
    assert main(["run", str(EXAMPLE), "--fast", "--log", str(log_path)]) == 0
    out = capsys.readouterr().out
    assert "goals found  2/2" in out and "crashes      0" in out, out
    assert readme_demo_lines() == [line for line in out.splitlines() if not line.startswith(MACHINE_LINES)], "README's make demo block"
    flight_log = read_flight_log(log_path)
    assert flight_log.complete
    summary = flight_log.summary
    assert summary["outcome"] == "success" and summary["goals_found"] == 2
    first, second = summary["steps_to_goal"]
    assert first < second
    assert summary["crashes"] == 0
    assert summary["min_separation_m"] > 0.1
    assert sum(tick.phase == "search" for tick in flight_log.ticks) == summary["steps"]
    kinds = [event["kind"] for event in flight_log.events]
    assert kinds.count("goal_found") == 2 and {"phase", "mission_ended"} <= set(kinds)
    tick = [tick for tick in flight_log.ticks if tick.phase == "search"][-1]
    assert tick.positions_m.shape == (5, 3) and np.all(np.isfinite(tick.positions_m))
    assert tick.goal_index == 1
    last = flight_log.ticks[-1]
    assert last.phase == "land" and np.allclose(last.positions_m[:, 2], 0.0), "every vehicle ends on the floor"


async def _fly_recording_progress(config):
    mission = Mission(config, fast=True, log_path=False)
    ticks = []
    mission.subscribe_progress(
        lambda progress: ticks.append((progress.step, progress.goal_index, progress.global_best_fitness, progress.min_separation_m))
    )
    summary = await mission.run()
    positions_m = mission.bus.arrays(mission.vehicle_ids).positions_m
    return summary, ticks, positions_m


async def test_same_seed_flies_the_same_mission():
    config = _config()
    config = config.model_copy(update={"loop": config.loop.model_copy(update={"max_steps": 120})})
    first, first_ticks, first_positions_m = await _fly_recording_progress(config)
    second, second_ticks, second_positions_m = await _fly_recording_progress(config)
    assert first.steps == 120 and first.steps_to_goal == second.steps_to_goal
    assert len(first_ticks) == first.steps and first_ticks == second_ticks, "tick by tick the same best fitness and separation"
    assert np.array_equal(first_positions_m, second_positions_m)
    assert first.min_separation_m == second.min_separation_m


async def test_operator_abort_lands_everything():
    mission = Mission(_config(), fast=True, log_path=False)

    def abort_when_searching(event):
        if isinstance(event, PhaseChanged) and event.phase is Phase.SEARCH:
            asyncio.get_running_loop().call_soon(mission.request_abort, "test abort")

    mission.bus.subscribe_events(abort_when_searching)
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED
    assert summary.steps < 5
    assert all(not driver.state.flight_state.airborne for driver in mission.drivers)
    assert mission.bus.event_counts["operator_action"] >= 1


async def test_step_limit_ends_in_timeout_and_lands():
    config = _config()
    config = config.model_copy(update={"loop": config.loop.model_copy(update={"max_steps": 20})})
    mission = Mission(config, fast=True, log_path=False)
    summary = await mission.run()
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == 20
    assert summary.tick.ticks == 20
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


class RadioSilentAfter(SimDriver):
    """A simulated vehicle whose link dies after ten setpoints."""

    calls = 0

    async def set_velocity(self, v_world_mps):
        type(self).calls += 1
        if type(self).calls > 10:
            raise LinkLost(self.vehicle_id, "radio silent")
        await super().set_velocity(v_world_mps)


async def test_a_failing_driver_is_landed_and_the_rest_fly_on():
    mission = Mission(in_small_arena(_config()), fast=True, log_path=False)
    healthy = mission.drivers[0]
    mission.drivers[0] = faulty = RadioSilentAfter(healthy.spec, healthy.context)
    faults = []
    mission.bus.subscribe_events(lambda event: faults.append(event) if isinstance(event, DriverFault) else None)
    summary = await mission.run()
    assert faults and faults[0].vehicle_id == faulty.vehicle_id and faults[0].error == "LinkLost"
    assert RadioSilentAfter.calls == 11  # never commanded again after the fault
    assert faulty.state.flight_state is FlightState.LANDED
    assert summary.outcome is Outcome.SUCCESS and summary.goals_found == 2, "the other vehicles fly on and find both goals"


def test_fast_needs_simulated_vehicles():
    config = load_mission(Path(__file__).resolve().parents[2] / "examples" / "lab-crazyflie.yaml")
    with pytest.raises(MissionSetupError, match="--fast"):
        Mission(config, fast=True)


def test_the_cli_refuses_a_bad_file_and_starts_nothing(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(EXAMPLE.read_text().replace("rate_hz:", "rate_hz_typo:"))
    log_dir = tmp_path / "logs"
    assert main(["run", str(bad), "--fast", "--log", str(log_dir / "x.mcap")]) == 2
    assert "loop.rate_hz_typo: unknown key" in capsys.readouterr().err
    assert not log_dir.exists()  # nothing started


def test_floor_positions_are_spaced_and_inside():
    rng = np.random.default_rng(0)
    positions = random_floor_positions(50, np.zeros(3), np.array([10.0, 10.0, 5.0]), 0.6, 0.4, rng)
    gaps = np.linalg.norm(positions[:, None] - positions[None], axis=-1) + np.eye(50) * 99
    assert gaps.min() >= 0.6
    assert np.all(positions[:, :2] >= 0.4) and np.all(positions[:, :2] <= 9.6) and np.all(positions[:, 2] == 0)
    with pytest.raises(PlacementError, match="do not fit"):
        random_floor_positions(500, np.zeros(3), np.array([10.0, 10.0, 5.0]), 0.6, 0.4, rng)


def test_tick_timer_counts_overruns():
    timer = TickTimer(period_s=0.1)
    for duration_s in (0.01, 0.02, 0.15, 0.03):
        timer.record(duration_s)
    stats = timer.stats()
    assert stats.ticks == 4 and stats.overruns == 1
    assert stats.max_ms == pytest.approx(150.0)


def test_the_separation_guard_follows_the_mission_file():
    config = _config()
    assert Mission(config, fast=True, log_path=False).supervisor.guard is not None
    guard_off = config.safety.guard.model_copy(update={"enabled": False})
    config = config.model_copy(update={"safety": config.safety.model_copy(update={"guard": guard_off})})
    mission = Mission(config, fast=True, log_path=False)
    assert mission.supervisor.guard is None and "separation_guard" not in mission.supervisor.rules
