"""Spares: the pure hand-over decisions, the role in the mission file, and missions on the simulated clock
in which spares replace vehicles that leave the search."""

import asyncio
from pathlib import Path

import numpy as np
import pytest

from drivers.base import VehicleSpec
from drivers.errors import CommandRejected
from drivers.sim import SimDriver, SimDriverConfigError
from drivers.state import FlightState
from gcs.cli import main
from gcs.config.loader import MissionFileError, load_mission, parse_mission
from gcs.config.models import VehicleRole
from gcs.console.commands import OperatorCommand
from gcs.events import HandOver, LeaveReason, LeftSearch, RejoinedSearch, SpareFailed, SpareLaunched
from gcs.log import read_flight_log
from gcs.mission import Mission
from gcs.mission.spares import (
    FleetSignals,
    Slot,
    SpareRoster,
    back_in_reach,
    clear_to_launch,
    initial_slots,
    leave_reasons,
    next_spares,
    search_velocity,
)
from gcs.outcome import Outcome, Phase
from gcs.safety import Command
from gcs.safety.battery import BatteryAlarm
from gcs.swarm.bests import Bests, restart_personal_bests
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import SwarmSearch

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-spares.yaml"

SMALL = """
name: spares-test
seed: 3
arena: {min_m: [0, 0, 0], max_m: [6, 6, 3]}
vehicles:
  - {id: a1, driver: sim, initial_position_m: [1.0, 1.0, 0.0]}
  - {id: a2, driver: sim, initial_position_m: [3.0, 1.0, 0.0]}
  - {id: s1, driver: sim, initial_position_m: [1.0, 4.5, 0.0], role: spare}
  - {id: s2, driver: sim, initial_position_m: [4.5, 4.5, 0.0], role: spare}
goals: {positions_m: [[5.5, 0.5, 2.5]], detection_radius_m: 0.000001}
loop: {rate_hz: 10.0, max_steps: 120}
takeoff: {height_m: 1.0, duration_s: 1.0}
log: {enabled: false}
"""


# -- the pure decisions ----------------------------------------------------------------


def _reasons(**changes):
    count = 5
    signals = {
        "airborne": np.ones(count, dtype=bool),
        "silent": np.zeros(count, dtype=bool),
        "faulted": np.zeros(count, dtype=bool),
        "latched_commands": np.full(count, Command.FLY, dtype=np.int8),
        "battery_alarm": np.full(count, BatteryAlarm.NONE, dtype=np.int8),
        "operator_landed": np.zeros(count, dtype=bool),
    }
    for name, (index, value) in changes.items():
        signals[name][index] = value
    searching = np.array([True, True, True, True, False])
    return leave_reasons(searching, **signals)


def test_a_vehicle_in_the_search_leaves_it_for_the_most_telling_reason() -> None:
    assert _reasons() == []
    assert _reasons(faulted=(0, True), silent=(0, True)) == [(0, LeaveReason.FAULT)]
    assert _reasons(silent=(1, True), latched_commands=(1, Command.LAND)) == [(1, LeaveReason.LINK_LOST)]
    assert _reasons(latched_commands=(2, Command.LAND), battery_alarm=(2, BatteryAlarm.LOW), operator_landed=(2, True)) == [
        (2, LeaveReason.BATTERY)
    ]
    assert _reasons(latched_commands=(3, Command.LAND), operator_landed=(3, True)) == [(3, LeaveReason.OPERATOR_LAND)]
    assert _reasons(latched_commands=(0, Command.LAND)) == [(0, LeaveReason.LANDED)], "a pose-loss or geofence landing"
    assert _reasons(airborne=(1, False)) == [(1, LeaveReason.LANDED)], "its own failsafe landed it"
    assert _reasons(battery_alarm=(2, BatteryAlarm.LOW)) == [], "an alarm that latched no landing is no departure"
    assert _reasons(faulted=(4, True)) == [], "a vehicle not in the search cannot leave it"


def test_spares_are_taken_in_the_mission_files_order_among_those_that_can_launch() -> None:
    slots = initial_slots([VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.SPARE])
    assert slots.tolist() == [Slot.SEARCHING, Slot.WAITING, Slot.SEARCHING, Slot.WAITING, Slot.WAITING]
    everyone = np.ones(5, dtype=bool)
    assert next_spares(slots, everyone, 1).tolist() == [1]
    assert next_spares(slots, everyone, 2).tolist() == [1, 3]
    assert next_spares(slots, everyone, 9).tolist() == [1, 3, 4]
    assert next_spares(slots, np.array([True, False, True, True, True]), 1).tolist() == [3], "spare 1 cannot launch: the next one"
    assert next_spares(slots, everyone, 0).tolist() == []


def test_a_spare_launches_only_with_no_airborne_vehicle_above_or_beside_its_climb() -> None:
    positions_m = np.array([[0.0, 0.0, 0.0], [0.2, 0.0, 2.0], [3.0, 3.0, 0.0], [5.0, 5.0, 0.0], [np.nan, np.nan, np.nan]])
    airborne = np.array([False, True, False, False, False])
    spares = np.array([True, False, True, True, True])
    clear = clear_to_launch(positions_m, airborne, spares, radius_m=0.3)
    assert clear.tolist() == [False, False, True, True, False], "spare 0 has vehicle 1 above it; a spare without a pose waits"
    assert clear_to_launch(positions_m, airborne | np.array([False, False, False, False, True]), spares, 0.3)[2:4].tolist() == [
        False,
        False,
    ], "an airborne vehicle whose position is unknown counts as near"


def test_vehicles_out_of_the_search_feel_and_exert_no_force_field_and_get_no_velocity() -> None:
    position_m = np.array([[1.0, 1.0, 1.0], [1.2, 1.0, 1.0], [5.0, 5.0, 1.0]])
    velocity_mps = np.zeros((3, 3))

    def search():
        swarm = SwarmSearch(
            AlgorithmName.FFPSO_GRAV, load_mission(EXAMPLE).params, np.array([[5.0, 5.0, 2.0]]), 0.25, np.random.default_rng(4)
        )
        swarm.observe(0, position_m)
        return swarm

    everyone = search_velocity(search(), position_m, velocity_mps, np.ones(3, dtype=bool))
    assert np.array_equal(everyone, search().desired_velocity(position_m, velocity_mps)), "all in the search: the plain update"
    without_second = search_velocity(search(), position_m, velocity_mps, np.array([True, False, True]))
    assert np.all(without_second[1] == 0.0)
    alone = search()
    alone_velocity = alone.desired_velocity(position_m, velocity_mps, pairs=None)
    assert not np.allclose(alone_velocity[0], without_second[0]), "the pair's repulsion is gone from agent 0"
    far = search_velocity(search(), position_m, velocity_mps, np.array([True, False, True]))
    assert np.array_equal(far[2], everyone[2]), "an agent with no close pair is unchanged"


def test_a_newcomers_personal_best_starts_from_its_pose_and_the_global_best_carries_over() -> None:
    bests = Bests(
        personal_fitness=np.array([-1.0, -2.0, -3.0]),
        personal_position_m=np.arange(9.0).reshape(3, 3),
        global_fitness=np.array(-1.0),
        global_position_m=np.array([0.0, 1.0, 2.0]),
    )
    pose_m = np.full((3, 3), 7.0)
    restarted = restart_personal_bests(bests, np.array([False, True, False]), pose_m)
    assert restarted.personal_fitness.tolist() == [-1.0, -np.inf, -3.0]
    assert restarted.personal_position_m[1].tolist() == [7.0, 7.0, 7.0]
    assert np.array_equal(restarted.personal_position_m[[0, 2]], bests.personal_position_m[[0, 2]])
    assert float(restarted.global_fitness) == -1.0 and restarted.global_position_m.tolist() == [0.0, 1.0, 2.0]


def _signals(positions_m, airborne, latched=(Command.FLY,) * 3, alarm=(BatteryAlarm.NONE,) * 3, faulted=(False,) * 3) -> FleetSignals:
    return FleetSignals(
        airborne=np.array(airborne),
        silent=np.zeros(3, dtype=bool),
        faulted=np.array(faulted),
        latched_commands=np.array(latched, dtype=np.int8),
        battery_alarm=np.array(alarm, dtype=np.int8),
        positions_m=np.array(positions_m, dtype=float),
    )


async def test_the_roster_launches_a_clear_spare_when_allowed_lets_it_in_and_tries_the_next_when_one_fails() -> None:
    loop = asyncio.get_running_loop()
    events: list = []
    faults: list = []
    launches: dict[int, asyncio.Future] = {}

    def start(index: int):
        launches[index] = loop.create_future()
        return launches[index]

    roles = [VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.SPARE]
    roster = SpareRoster(("a1", "s1", "s2"), roles, events.append, start, lambda *fault: faults.append(fault), launch_radius_m=0.3)
    assert roster.active_at_start.tolist() == [True, False, False] and roster.in_search.tolist() == [True, False, False]
    low = _signals([[1.0, 1.0, 1.0], [1.1, 1.0, 0.0], [3.0, 3.0, 0.0]], [True, False, False], latched=(Command.LAND, 0, 0), alarm=(1, 0, 0))
    assert not roster.update(1.0, low, launch_allowed=False).any()
    assert [(type(event), event.vehicle_id, event.cause, event.spares_waiting) for event in events] == [
        (LeftSearch, "a1", LeaveReason.BATTERY, 2)
    ]
    assert not launches and roster.replacement_coming, "the search is paused: the vacancy waits"
    roster.update(1.1, low, launch_allowed=True)
    assert list(launches) == [2], "s1 is under a1's downdraft: the next spare in order goes"
    assert isinstance(events[-1], SpareLaunched) and events[-1].replaces == "a1" and roster.launching.tolist() == [False, False, True]

    launches[2].set_result(None)
    at_height = _signals(
        [[1.0, 1.0, 0.5], [1.1, 1.0, 0.0], [3.0, 3.0, 1.0]], [True, False, True], latched=(Command.LAND, 0, 0), alarm=(1, 0, 0)
    )
    assert roster.update(1.2, at_height, launch_allowed=True).tolist() == [False, False, True]
    hand_over = events[-1]
    assert isinstance(hand_over, HandOver) and (hand_over.from_vehicle, hand_over.to_vehicle, hand_over.cause) == (
        "a1",
        "s2",
        LeaveReason.BATTERY,
    )
    assert hand_over.position_m == (3.0, 3.0, 1.0) and roster.in_search.tolist() == [False, False, True]

    fault = _signals([[1.0, 1.0, 0.0], [1.1, 1.0, 0.0], [3.0, 3.0, 1.0]], [False, False, True], faulted=(False, False, True))
    roster.update(1.3, fault, launch_allowed=True)
    assert (events[-2].vehicle_id, events[-2].cause, events[-2].spares_waiting) == ("s2", LeaveReason.FAULT, 1)
    assert list(launches) == [2, 1], "a1 has landed: s1's climb is clear"
    launches[1].set_exception(RuntimeError("arming refused"))
    roster.update(1.4, fault, launch_allowed=True)
    assert [fault[:2] for fault in faults] == [(1, "takeoff")]
    assert isinstance(events[-1], SpareFailed) and events[-1].replaces == "s2" and "arming refused" in events[-1].error
    assert roster.slots.tolist() == [Slot.LEFT] * 3 and not roster.replacement_coming, "no spare left: nothing more to wait for"
    assert [(item.from_vehicle, item.to_vehicle) for item in roster.hand_overs] == [("a1", "s2")]


async def test_a_spare_whose_battery_ran_low_while_it_waited_is_passed_over() -> None:
    loop = asyncio.get_running_loop()
    launches: dict[int, asyncio.Future] = {}

    def start(index: int):
        launches[index] = loop.create_future()
        return launches[index]

    roles = [VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.SPARE]
    roster = SpareRoster(("a1", "s1", "s2"), roles, lambda _event: None, start, lambda *_fault: None, launch_radius_m=0.3)
    positions_m = [[1.0, 1.0, 0.0], [5.0, 5.0, 0.0], [8.0, 8.0, 0.0]]
    landed_low = _signals(positions_m, [False, False, False], latched=(Command.LAND, 0, 0), alarm=(BatteryAlarm.LOW, BatteryAlarm.LOW, 0))
    roster.update(1.0, landed_low, launch_allowed=True)
    assert list(launches) == [2], "s1 is first in the file, but its battery is low: s2 goes"
    both_low = _signals(positions_m, [False, False, False], latched=(Command.LAND, 0, 0), alarm=(BatteryAlarm.LOW,) * 3)
    roster = SpareRoster(("a1", "s1", "s2"), roles, lambda _event: None, start, lambda *_fault: None, launch_radius_m=0.3)
    launches.clear()
    roster.update(1.0, both_low, launch_allowed=True)
    assert not launches and not roster.replacement_coming, "no spare fit to fly: the search goes on without one"


def test_a_vehicle_that_left_for_a_lost_link_rejoins_when_heard_again_flying() -> None:
    left = np.array([True, True, True, False])
    back = back_in_reach(
        left,
        airborne=np.array([True, True, False, True]),
        silent=np.array([False, False, False, False]),
        faulted=np.zeros(4, dtype=bool),
        latched_commands=np.array([Command.FLY, Command.LAND, Command.FLY, Command.FLY], dtype=np.int8),
    )
    assert back.tolist() == [True, False, False, False], "not one landing, on the ground, or that never left"

    events: list = []
    roles = [VehicleRole.ACTIVE, VehicleRole.ACTIVE, VehicleRole.SPARE]
    roster = SpareRoster(
        ("a1", "a2", "s1"), roles, events.append, lambda index: pytest.fail("no spare is to launch"), lambda *fault: None, 0.3
    )
    positions_m = [[1.0, 1.0, 1.0], [3.0, 1.0, 1.0], [1.0, 4.0, 0.0]]
    silent = _signals(positions_m, [True, True, False])
    silent = FleetSignals(**{**silent.__dict__, "silent": np.array([True, False, False])})
    roster.update(1.0, silent, launch_allowed=False)
    assert (events[-1].vehicle_id, events[-1].cause) == ("a1", LeaveReason.LINK_LOST) and roster.replacement_coming
    joined = roster.update(1.1, _signals(positions_m, [True, True, False]), launch_allowed=True)
    assert joined.tolist() == [True, False, False] and isinstance(events[-1], RejoinedSearch)
    assert roster.in_search.tolist() == [True, True, False] and not roster.replacement_coming, "its vacancy is dropped: s1 waits on"


# -- the mission file --------------------------------------------------------------------


def test_role_defaults_to_active_and_a_mission_of_spares_alone_is_refused() -> None:
    config = parse_mission(SMALL)
    assert [vehicle.role for vehicle in config.vehicles] == [VehicleRole.ACTIVE, VehicleRole.ACTIVE, VehicleRole.SPARE, VehicleRole.SPARE]
    only_spares = SMALL.replace("initial_position_m: [1.0, 1.0, 0.0]}", "initial_position_m: [1.0, 1.0, 0.0], role: spare}").replace(
        "initial_position_m: [3.0, 1.0, 0.0]}", "initial_position_m: [3.0, 1.0, 0.0], role: spare}"
    )
    with pytest.raises(MissionFileError) as error:
        parse_mission(only_spares)
    assert "vehicles: at least one vehicle must have role active (every one of the 4 is a spare)" in error.value.report()
    with pytest.raises(MissionFileError) as error:
        parse_mission(SMALL.replace("role: spare}", "role: reserve}", 1))
    assert "vehicles[2].role" in error.value.report() and "'active'" in error.value.report(), error.value.report()


def test_a_simulated_vehicles_starting_charge_is_checked_by_name() -> None:
    SimDriver.check_spec(VehicleSpec("sim1", "sim", options={"battery_fraction": 0.55}))
    for bad, expected in ((1.5, "must be within 0..1, got 1.5"), ("full", "expected a finite number, got 'full'")):
        with pytest.raises(SimDriverConfigError) as error:
            SimDriver.check_spec(VehicleSpec("sim1", "sim", options={"battery_fraction": bad}))
        assert f"options.battery_fraction: {expected}" in str(error.value)


def test_validate_lists_the_spares(capsys) -> None:
    assert main(["validate", str(EXAMPLE)]) == 0
    out = capsys.readouterr().out
    assert "ok (5 vehicles: 3 active, spares spare1, spare2; 2 goals" in out, out


# -- missions ----------------------------------------------------------------------------


def test_the_spares_example_hands_over_twice_and_finds_both_goals(tmp_path, capsys) -> None:
    """`flysafe run examples/sim-spares.yaml --fast`: two low batteries, two spares take over, both goals found."""
    log_path = tmp_path / "flight.mcap"
    assert main(["run", str(EXAMPLE), "--fast", "--log", str(log_path)]) == 0
    out = capsys.readouterr().out
    assert "goals found  2/2" in out and "crashes      0" in out, out
    assert "hand-overs   2: sim1 -> spare1 (battery" in out and "sim2 -> spare2 (battery" in out, out
    flight_log = read_flight_log(log_path)
    kinds = [event["kind"] for event in flight_log.events]
    hand_overs = [event for event in flight_log.events if event["kind"] == "hand_over"]
    assert [(event["from_vehicle"], event["to_vehicle"], event["cause"]) for event in hand_overs] == [
        ("sim1", "spare1", "battery"),
        ("sim2", "spare2", "battery"),
    ]
    assert kinds.count("left_search") == 2 and kinds.count("spare_launched") == 2 and kinds.count("battery_low") == 2
    assert [item["to_vehicle"] for item in flight_log.summary["hand_overs"]] == ["spare1", "spare2"]
    search_ticks = [tick for tick in flight_log.ticks if tick.phase == "search"]
    spares = [flight_log.ticks[0].vehicle_ids.index(name) for name in ("spare1", "spare2")]
    assert np.allclose(search_ticks[0].positions_m[spares, 2], 0.0), "the spares are on the ground when the search starts"
    for event in hand_overs:  # from the tick it joined, the newcomer's personal best is where it was in the search
        index = search_ticks[0].vehicle_ids.index(event["to_vehicle"])
        at = next(number for number, tick in enumerate(search_ticks) if tick.time_s >= event["time_s"])
        before, tick = search_ticks[at - 1], search_ticks[at]
        assert tick.positions_m[index, 2] > 0.8, "it joined at height"
        assert np.array_equal(tick.personal_best_positions_m[index], tick.positions_m[index]), "its first pose in the search"
        assert np.isfinite(tick.personal_best_fitness[index]) and not np.isfinite(before.personal_best_fitness[index]), "no best before"
        assert before.goal_index == tick.goal_index and tick.global_best_fitness >= before.global_best_fitness > -np.inf, "carried over"
    assert flight_log.summary["crashes"] == 0


async def _fly(config, during) -> tuple[Mission, list]:
    mission = Mission(config, fast=True, log_path=False)
    events: list = []
    mission.bus.subscribe_events(events.append)
    task = asyncio.get_running_loop().create_task(mission.run())
    await during(mission, events)
    summary = await task
    return mission, [summary, *events]


async def _until(mission: Mission, condition, what: str, limit_s: float = 60.0) -> None:
    deadline_s = mission.clock.now_s() + limit_s
    while not condition():
        assert mission.clock.now_s() < deadline_s, f"gave up waiting for {what}"
        await asyncio.sleep(0)


async def test_an_operator_land_and_a_flat_spare_passed_over_hand_over_to_the_next_spare_then_the_search_degrades() -> None:
    config = parse_mission(SMALL)
    vehicles = list(config.vehicles)
    vehicles[2] = vehicles[2].model_copy(update={"options": {"battery_fraction": 0.01}})  # s1: under the critical charge
    config = config.model_copy(update={"vehicles": vehicles, "preflight": config.preflight.model_copy(update={"enabled": False})})
    sim = {}

    async def during(mission: Mission, events: list) -> None:
        sim.update({driver.vehicle_id: driver for driver in mission.drivers})
        await _until(mission, lambda: mission.phase is Phase.SEARCH and mission._step >= 3, "the search")
        assert sim["s1"].state.flight_state is FlightState.LANDED and sim["s2"].state.flight_state is FlightState.LANDED
        assert mission.operator(OperatorCommand.land("a1")).accepted
        await _until(mission, lambda: any(isinstance(event, HandOver) for event in events), "the hand-over")
        assert mission.operator(OperatorCommand.land("a2")).accepted

    mission, (summary, *events) = await _fly(config, during)
    left = [(event.vehicle_id, event.cause, event.spares_waiting) for event in events if isinstance(event, LeftSearch)]
    assert left == [("a1", LeaveReason.OPERATOR_LAND, 2), ("a2", LeaveReason.OPERATOR_LAND, 1)]
    launched = [event.vehicle_id for event in events if isinstance(event, SpareLaunched)]
    assert launched == ["s2"], "s1 comes first in the file, but its battery would raise an alarm in the air: it never arms"
    assert not [event for event in events if isinstance(event, SpareFailed)]
    assert sim["s1"].state.flight_state is FlightState.LANDED and not sim["s1"].state.armed
    hand_overs = [(event.from_vehicle, event.to_vehicle, event.cause) for event in events if isinstance(event, HandOver)]
    assert hand_overs == [("a1", "s2", LeaveReason.OPERATOR_LAND)]
    assert summary.outcome is Outcome.TIMEOUT, "with no spare left the search went on with s2 to max_steps"
    assert summary.steps == 120 and len(summary.hand_overs) == 1
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)


class GoesSilent(SimDriver):
    """A simulated vehicle whose telemetry stops after ``after`` setpoints (it hovers on its own, unheard)."""

    after = 10

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.setpoints = 0

    async def set_velocity(self, v_world_mps) -> None:
        self.setpoints += 1
        if self.setpoints == self.after:
            self._hold_here()
        await super().set_velocity(v_world_mps)

    def _publish_state(self, state) -> None:
        if self.setpoints < self.after:
            super()._publish_state(state)


class FailsLater(SimDriver):
    """A simulated vehicle whose driver refuses setpoints after ``after`` of them."""

    after = 40

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.setpoints = 0

    async def set_velocity(self, v_world_mps) -> None:
        self.setpoints += 1
        if self.setpoints > self.after:
            raise CommandRejected(self.vehicle_id, "set_velocity", "failsafe", "offboard refused")
        await super().set_velocity(v_world_mps)


async def test_a_lost_link_and_a_driver_fault_each_hand_over_to_a_spare() -> None:
    mission = Mission(parse_mission(SMALL), fast=True, log_path=False)
    for index, kind in ((0, GoesSilent), (1, FailsLater)):
        driver = mission.drivers[index]
        mission.drivers[index] = kind(driver.spec, driver.context)
    events: list = []
    mission.bus.subscribe_events(events.append)
    summary = await mission.run()
    left = [(event.vehicle_id, event.cause) for event in events if isinstance(event, LeftSearch)]
    assert left == [("a1", LeaveReason.LINK_LOST), ("a2", LeaveReason.FAULT)]
    hand_overs = [(event.from_vehicle, event.to_vehicle, event.cause) for event in events if isinstance(event, HandOver)]
    assert hand_overs == [("a1", "s1", LeaveReason.LINK_LOST), ("a2", "s2", LeaveReason.FAULT)]
    assert summary.outcome is Outcome.TIMEOUT and summary.steps == 120 and len(summary.hand_overs) == 2, summary.format()
    assert mission.world is not None and mission.world.collision_count == 0


async def test_land_all_during_a_spares_climb_lands_it_with_the_others() -> None:
    async def during(mission: Mission, events: list) -> None:
        await _until(mission, lambda: mission.phase is Phase.SEARCH and mission._step >= 3, "the search")
        assert mission.operator(OperatorCommand.land("a1")).accepted
        await _until(mission, lambda: any(isinstance(event, SpareLaunched) for event in events), "the launch")
        spare = next(driver for driver in mission.drivers if driver.vehicle_id == "s1")
        await _until(mission, lambda: spare.state.flight_state is FlightState.TAKING_OFF, "the climb")
        assert mission.operator(OperatorCommand.land_all()).accepted

    mission, (summary, *events) = await _fly(parse_mission(SMALL), during)
    assert summary.outcome is Outcome.ABORTED and not summary.hand_overs, summary.format()
    assert not any(isinstance(event, HandOver) for event in events)
    assert all(driver.state.flight_state is FlightState.LANDED for driver in mission.drivers)
