"""Ready for real flight, on the simulator and the simulated clock: every phase interruptible,
supervised takeoff and landing, preflight, battery and link reactions, faults that end cleanly."""

import asyncio
import math
from pathlib import Path
from typing import ClassVar

import numpy as np
import pytest

from drivers.errors import LinkLost
from drivers.preflight import CheckName, CheckResult
from drivers.sim import SimDriver
from drivers.state import FlightState, LinkState
from gcs.config.loader import load_mission
from gcs.config.models import LinkAction
from gcs.events import PhaseChanged
from gcs.log import read_flight_log
from gcs.mission import CheckAborted, Mission, Outcome, Phase
from tests.small_search import in_small_arena

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-search.yaml"


def _config(vehicles=None, **sections):
    """The example mission with sections replaced (``takeoff={"duration_s": 8}``) and optional start positions."""
    config = load_mission(EXAMPLE)
    updates = {}
    for name, changes in sections.items():
        updates[name] = getattr(config, name).model_copy(update=changes)
    if vehicles is not None:
        updates["vehicles"] = [
            config.vehicles[0].model_copy(update={"id": f"sim{index + 1}", "initial_position_m": tuple(position)})
            for index, position in enumerate(vehicles)
        ]
    return config.model_copy(update=updates)


def _at_phase(mission: Mission, phase: Phase, after_s: float, action) -> None:
    """Run ``action()`` ``after_s`` of mission time after ``phase`` begins."""

    async def later():
        await mission.clock.sleep(after_s)
        action()

    def on_event(event):
        if isinstance(event, PhaseChanged) and event.phase == phase.value:
            asyncio.get_running_loop().create_task(later())

    mission.bus.subscribe_events(on_event)


def _record_states_at(mission: Mission, phase: Phase, after_s: float, into: dict) -> None:
    def snapshot():
        into["time_s"] = mission.clock.now_s()
        into["states"] = [driver.state for driver in mission.drivers]

    _at_phase(mission, phase, after_s, snapshot)


# -- every phase can be interrupted ---------------------------------------------------


async def test_an_abort_during_a_long_takeoff_has_every_vehicle_descending_within_one_period():
    mission = Mission(_config(takeoff={"duration_s": 8.0, "height_m": 2.0}), fast=True, log_path=False)
    period_s = mission.config.period_s
    _at_phase(mission, Phase.TAKEOFF, 0.5, lambda: mission.request_abort("test: land all"))
    seen: dict = {}
    _record_states_at(mission, Phase.TAKEOFF, 0.5 + period_s + 0.05, seen)
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED
    states = seen["states"]
    assert all(state.flight_state in (FlightState.LANDING, FlightState.LANDED) for state in states), [s.flight_state for s in states]
    assert all(state.velocity_mps[2] <= 0.05 for state in states)
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
    assert summary.mission_time_s < 8.0  # landed long before the climb would have ended


@pytest.mark.parametrize("phase", [Phase.CONNECT, Phase.PREFLIGHT, Phase.ARM])
async def test_an_abort_before_takeoff_arms_nothing_or_disarms_it(phase):
    mission = Mission(_config(), fast=True, log_path=False)
    _at_phase(mission, phase, 0.0, lambda: mission.request_abort("test: land all"))
    phases = []
    mission.bus.subscribe_events(lambda event: phases.append(event.phase) if isinstance(event, PhaseChanged) else None)
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED
    assert Phase.TAKEOFF.value not in phases
    assert all(not driver.state.armed and not driver.state.flight_state.airborne for driver in mission.drivers)


async def test_an_abort_during_flysafe_preflight_ends_the_check_with_its_reason_and_arms_nothing():
    mission = Mission(_config(), fast=True, log_path=False)
    _at_phase(mission, Phase.CONNECT, 0.0, lambda: mission.request_abort("test: Ctrl-C"))  # simulated checks take no time
    with pytest.raises(CheckAborted, match="test: Ctrl-C"):
        await mission.check()  # `flysafe preflight` prints the reason and exits 1 (gcs/cli/mission.py)
    assert all(not driver.state.armed and not driver.state.flight_state.airborne for driver in mission.drivers)


async def test_an_emergency_stop_during_takeoff_cuts_the_motors_and_nothing_lands_after_it():
    mission = Mission(_config(takeoff={"duration_s": 4.0}), fast=True, log_path=False)
    _at_phase(mission, Phase.TAKEOFF, 1.0, mission.request_emergency_stop)
    summary = await mission.run()
    assert summary.outcome is Outcome.ABORTED
    assert all(driver.state.flight_state is FlightState.STOPPED for driver in mission.drivers)
    assert mission.bus.event_counts["operator_action"] >= 1


# -- supervised takeoff and landing -----------------------------------------------------


async def test_vehicles_whose_columns_are_close_take_off_one_after_the_other_and_never_touch():
    starts = [(2.0, 2.0, 0.0), (2.35, 2.0, 0.0), (6.0, 6.0, 0.0)]  # the first two: 0.35 m apart, under the 0.4 m separation
    mission = Mission(_config(vehicles=starts, loop={"max_steps": 20}), fast=True, log_path=False)  # the takeoff is what counts
    climbs: dict[str, float] = {}

    def on_state(state):
        if state.flight_state is FlightState.TAKING_OFF:
            climbs.setdefault(state.vehicle_id, mission.clock.now_s())

    mission.bus.subscribe_states(on_state)
    summary = await mission.run()
    assert summary.crashes == 0
    assert abs(climbs["sim1"] - climbs["sim2"]) >= mission.config.takeoff.duration_s * 0.9  # not together
    assert abs(climbs["sim1"] - climbs["sim3"]) < 0.2  # far apart: together


async def test_ticks_are_logged_in_every_phase_from_connect_to_landing(tmp_path):
    log_path = tmp_path / "flight.mcap"
    summary = await Mission(_config(loop={"max_steps": 30}), fast=True, log_path=log_path).run()
    flight_log = read_flight_log(log_path)
    phases = {tick.phase for tick in flight_log.ticks}
    assert {"connect", "preflight", "arm", "takeoff", "search", "land"} <= phases
    assert sum(tick.phase == "search" for tick in flight_log.ticks) == summary.steps == 30
    takeoff = [tick for tick in flight_log.ticks if tick.phase == "takeoff"]
    assert takeoff[-1].positions_m[:, 2].min() > takeoff[0].positions_m[:, 2].max()  # the climb is on record


# -- preflight ----------------------------------------------------------------------------


class _Unsupported(SimDriver):
    async def preflight(self):
        return [CheckResult(CheckName.FIRMWARE, False, "firmware 2019.1 is older than the oldest supported, 2024.2")]


async def test_a_failed_preflight_arms_nothing_and_names_vehicle_and_reason():
    mission = Mission(_config(), fast=True, log_path=False)
    healthy = mission.drivers[2]
    mission.drivers[2] = _Unsupported(healthy.spec, healthy.context)
    summary = await mission.run()
    assert summary.outcome is Outcome.PREFLIGHT_FAILED
    assert any("sim3 firmware: firmware 2019.1" in note for note in summary.notes)
    assert all(not driver.state.armed for driver in mission.drivers)
    assert mission.preflight_report is not None and mission.preflight_report.failed_ids == ("sim3",)
    assert "FAIL" in mission.preflight_report.format()


async def test_preflight_refuses_a_start_in_another_vehicles_downdraft_column():
    starts = [(2.0, 2.0, 0.0), (2.1, 2.05, 0.0), (6.0, 6.0, 0.0)]
    mission = Mission(_config(vehicles=starts), fast=True, log_path=False)
    report = await mission.check()
    assert report.failed_ids == ("sim1", "sim2")
    downdraft = report.vehicles[0].result_of(CheckName.DOWNDRAFT)
    assert not downdraft.passed and "sim2" in downdraft.detail


async def test_preflight_refuses_a_low_battery_and_a_vehicle_outside_the_fence():
    starts = [(2.0, 2.0, 0.0), (0.05, 5.0, 0.0), (6.0, 6.0, 0.0)]  # sim2 is outside the 0.2 m geofence margin
    mission = Mission(_config(vehicles=starts), fast=True, log_path=False)

    async def drained_then_checked():
        await asyncio.gather(*(driver.connect() for driver in mission.drivers))
        mission.world.set_battery_fraction(2, 0.3)
        return await mission.check()

    report = await drained_then_checked()
    assert report.failed_ids == ("sim2", "sim3")
    assert not report.vehicles[1].result_of(CheckName.FENCE).passed
    battery = report.vehicles[2].result_of(CheckName.BATTERY)
    assert not battery.passed and "below takeoff" in battery.detail


# -- battery and link -----------------------------------------------------------------------


async def test_a_low_battery_lands_that_vehicle_while_the_others_find_both_goals():
    mission = Mission(in_small_arena(_config()), fast=True, log_path=False)
    _at_phase(mission, Phase.SEARCH, 1.0, lambda: mission.world.set_battery_fraction(0, 0.12))
    events = []
    mission.bus.subscribe_events(lambda event: events.append(event) if event.kind.startswith("battery") else None)
    summary = await mission.run()
    assert summary.outcome is Outcome.SUCCESS and summary.goals_found == 2
    assert events and events[0].vehicle_id == "sim1"
    assert summary.crashes == 0


class _FadingLink(SimDriver):
    """A simulated vehicle whose link quality falls to 20 % after ``fade_at_s``."""

    fade_at_s = math.inf

    def _publish_state(self, state):
        if self.context.clock.now_s() >= self.fade_at_s:
            state = state.updated(link_quality=0.2, packet_loss=0.8)
        super()._publish_state(state)


async def test_a_degraded_link_triggers_its_reaction():
    config = _config(
        safety={"link": _config().safety.link.model_copy(update={"degraded_action": LinkAction.LAND, "degraded_for_s": 1.0})},
        loop={"max_steps": 80},  # the link fades 2 s into the search and is degraded 1 s later
    )
    mission = Mission(config, fast=True, log_path=False)
    first = mission.drivers[0]
    mission.drivers[0] = fading = _FadingLink(first.spec, first.context)
    _at_phase(mission, Phase.SEARCH, 0.0, lambda: setattr(fading, "fade_at_s", mission.clock.now_s() + 2.0))
    degraded = []
    mission.bus.subscribe_events(lambda event: degraded.append(event) if event.kind == "link_degraded" else None)
    await mission.run()
    assert degraded and degraded[0].vehicle_id == "sim1"
    assert fading.state.flight_state is FlightState.LANDED


class _LinkDiesAt(SimDriver):
    """A simulated vehicle whose link goes silent (LOST, commands refused) from ``dies_at_s`` on."""

    dies_at_s = math.inf

    def _dead(self) -> bool:
        return self.context.clock.now_s() >= self.dies_at_s

    def _publish_state(self, state):
        if self._dead():
            if self._state.link_state is LinkState.LOST:
                return  # nothing arrives any more: the last state (and its pose time) stands
            state = self._state.updated(link_state=LinkState.LOST)
        super()._publish_state(state)

    async def set_velocity(self, v_world_mps):
        if self._dead():
            raise LinkLost(self.vehicle_id, "no link")
        await super().set_velocity(v_world_mps)

    async def land(self):
        if self._dead():
            raise LinkLost(self.vehicle_id, "no link")
        await super().land()


async def test_when_every_link_is_lost_the_mission_ends_at_once_saying_so():
    mission = Mission(_config(), fast=True, log_path=False)
    mission.drivers = [_LinkDiesAt(driver.spec, driver.context) for driver in mission.drivers]
    kill_at: dict = {}

    def kill():
        kill_at["time_s"] = mission.clock.now_s()
        for driver in mission.drivers:
            driver.dies_at_s = kill_at["time_s"]

    _at_phase(mission, Phase.SEARCH, 15.0, kill)
    summary = await mission.run()
    assert summary.outcome is Outcome.LINK_LOST
    assert any(note.startswith("link lost: sim1, sim2, sim3, sim4, sim5") for note in summary.notes)
    assert summary.mission_time_s - kill_at["time_s"] < 10.0
    assert any("link lost" in note and "landing not confirmed" in note for note in summary.notes)


# -- stalls -----------------------------------------------------------------------------


class _StallsOnce(SimDriver):
    """The first driver's batch call blocks the loop for ``stall_s`` of mission time, once, at ``stall_at_s``."""

    stall_at_s = math.inf
    stall_s = 3.0
    batches: ClassVar[list[float]] = []

    @classmethod
    async def set_velocities(cls, drivers, v_world_mps):
        clock = drivers[0].context.clock
        cls.batches.append(clock.now_s())
        if clock.now_s() >= cls.stall_at_s:
            cls.stall_at_s = math.inf
            await clock.sleep(cls.stall_s)
        return await super().set_velocities(drivers, v_world_mps)


async def test_after_a_3_s_stall_the_loop_skips_the_missed_ticks_without_a_burst_and_nothing_collides():
    mission = Mission(_config(loop={"max_steps": 120}), fast=True, log_path=False)  # stall at 5 s for 3 s, then 4 s more
    mission.drivers = [_StallsOnce(driver.spec, driver.context) for driver in mission.drivers]
    _StallsOnce.batches = []
    _at_phase(mission, Phase.SEARCH, 5.0, lambda: setattr(_StallsOnce, "stall_at_s", mission.clock.now_s()))
    summary = await mission.run()
    assert summary.tick.skipped_ticks >= 28
    assert summary.tick.late_ticks >= summary.tick.skipped_ticks
    gaps = np.diff(np.array(_StallsOnce.batches))
    assert gaps.max() >= 3.0
    assert np.sum(gaps < 0.05) <= 1  # after the stall, one catch-up tick at most, never a burst
    assert summary.crashes == 0


class _PoseGap(Mission):
    """A mission whose pose source goes silent for ``gap_s`` from ``gap_at_s``: the last poses, ageing."""

    gap_at_s = math.inf
    gap_s = 1.5

    def _poses(self, telemetry):
        positions_m, ages_s = super()._poses(telemetry)
        now_s = self.clock.now_s()
        if self.gap_at_s <= now_s < self.gap_at_s + self.gap_s:
            if not hasattr(self, "_frozen_m"):
                self._frozen_m = positions_m.copy()
            return self._frozen_m, ages_s + (now_s - self.gap_at_s)
        return positions_m, ages_s


async def test_a_1_5_s_pose_gap_brakes_then_holds_every_vehicle_and_nothing_collides():
    mission = _PoseGap(_config(loop={"max_steps": 160}), fast=True, log_path=False)  # the gap at 10 s, then 4.5 s of flight
    _at_phase(mission, Phase.SEARCH, 10.0, lambda: setattr(mission, "gap_at_s", mission.clock.now_s()))
    stale, recovered = [], []
    mission.bus.subscribe_events(lambda event: stale.append(event) if event.kind == "pose_stale" else None)
    mission.bus.subscribe_events(lambda event: recovered.append(event.vehicle_id) if event.kind == "pose_recovered" else None)
    summary = await mission.run()
    actions = {event.action for event in stale}
    assert {"brake", "hold"} <= actions and "land" not in actions  # 1.5 s is under pose_loss_land_s
    assert sorted(set(recovered)) == sorted(mission.vehicle_ids), "every vehicle flies on once its pose is fresh again"
    assert summary.crashes == 0
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == 160, "the search went on to its step limit"
