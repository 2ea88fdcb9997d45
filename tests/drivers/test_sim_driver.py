"""The sim driver: the conformance suite on a SimClock, and what is special to it."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator

import numpy as np
import pytest

from drivers.base import DriverContext, VehicleSpec
from drivers.errors import CommandRejected, CommandTimeout, NotReady
from drivers.events import CommandEvent, FailsafeTriggered
from drivers.registry import create_driver
from drivers.sim import SimDriver, SimDriverConfigError
from drivers.state import FlightState, LinkState
from sim.kernel.clock import SimClock
from sim.modes import VehicleMode
from sim.vehicle_model import MultirotorParams
from sim.world import SimWorld
from tests.drivers.conformance import (
    DriverConformance,
    DriverHarness,
    Recorder,
    stream_velocity,
)

ARENA_MIN_M = (0.0, 0.0, 0.0)
ARENA_MAX_M = (10.0, 10.0, 5.0)


def make_world(clock: SimClock, seed: int = 7, **options: object) -> SimWorld:
    return SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), **options)


def make_driver(
    world: SimWorld, recorder: Recorder, vehicle_id: str = "sim1", position_m: tuple[float, float, float] | None = (2.0, 3.0, 0.0)
) -> SimDriver:
    options = {} if position_m is None else {"initial_position_m": position_m}
    context = DriverContext(clock=world.clock, on_state=recorder.on_state, on_event=recorder.on_event, resources={"sim_world": world})
    return SimDriver(VehicleSpec(vehicle_id=vehicle_id, kind="sim", options=options, radius_m=0.05), context)


class TestSimDriverConformance(DriverConformance):
    @contextlib.asynccontextmanager
    async def open_harness(self) -> AsyncIterator[DriverHarness]:
        clock = SimClock()
        world = make_world(clock)
        recorder = Recorder()
        driver = make_driver(world, recorder)
        try:
            yield DriverHarness(
                driver,
                clock,
                recorder,
                floor_z_m=world.floor_z_m,
                true_position_m=lambda: world.position_m(world.index_of(driver.vehicle_id)),
            )
        finally:
            await driver.close()
            world.close()


class TestSimDriverConformanceWithNoise(TestSimDriverConformance):
    """The same suite with 2 cm of pose noise on the telemetry."""

    @contextlib.asynccontextmanager
    async def open_harness(self) -> AsyncIterator[DriverHarness]:
        clock = SimClock()
        world = make_world(clock, seed=3, pose_noise_m=0.02)
        recorder = Recorder()
        driver = make_driver(world, recorder)
        try:
            yield DriverHarness(driver, clock, recorder, floor_z_m=world.floor_z_m)
        finally:
            await driver.close()
            world.close()


# ----------------------------------------------------------- sim specifics


@pytest.fixture
def clock() -> SimClock:
    return SimClock()


@pytest.fixture
def world(clock: SimClock) -> SimWorld:
    return make_world(clock)


async def flying(driver: SimDriver) -> None:
    await driver.connect()
    await driver.arm()
    await driver.takeoff(1.0, 2.0)


def test_the_registry_creates_the_sim_driver(world: SimWorld) -> None:
    spec = VehicleSpec("sim1", "sim", options={"initial_position_m": (1.0, 1.0, 0.0)})
    driver = create_driver(spec, DriverContext(clock=world.clock, resources={"sim_world": world}))
    assert isinstance(driver, SimDriver) and driver.kind == "sim"


async def test_connect_needs_the_shared_world(clock: SimClock) -> None:
    driver = SimDriver(VehicleSpec("sim1", "sim", options={"initial_position_m": (1, 1, 0)}), DriverContext(clock=clock))
    with pytest.raises(SimDriverConfigError, match="sim_world"):
        await driver.connect()


async def test_connect_needs_an_initial_position(world: SimWorld) -> None:
    recorder = Recorder()
    driver = make_driver(world, recorder, position_m=None)
    with pytest.raises(SimDriverConfigError, match="initial_position_m is required"):
        await driver.connect()
    assert driver.state.link_state is LinkState.DISCONNECTED
    assert world.count == 0


async def test_connect_rejects_a_position_outside_the_arena(world: SimWorld) -> None:
    driver = make_driver(world, Recorder(), position_m=(20.0, 1.0, 0.0))
    with pytest.raises(SimDriverConfigError, match="outside the arena"):
        await driver.connect()


async def test_connect_twice_is_harmless_and_after_close_refused(world: SimWorld) -> None:
    driver = make_driver(world, Recorder())
    await driver.connect()
    await driver.connect()
    assert world.count == 1
    assert world.telemetry_listener_count == 1
    await driver.close()
    assert world.telemetry_listener_count == 0
    with pytest.raises(NotReady, match="after close"):
        await driver.connect()


async def test_a_new_driver_takes_over_a_vehicle_after_close(world: SimWorld, clock: SimClock) -> None:
    first_recorder = Recorder()
    first = make_driver(world, first_recorder)
    await flying(first)
    await first.set_velocity(np.array([0.3, 0.0, 0.0]))
    await first.close()
    failsafes = first_recorder.events_of(FailsafeTriggered)
    assert [event.action for event in failsafes] == ["hold"] and "closed" in failsafes[0].reason
    assert world.mode(0) is VehicleMode.HOLD
    second = make_driver(world, Recorder(), position_m=None)
    await second.connect()
    assert second.state.flight_state is FlightState.HOLDING
    await second.set_velocity(np.array([0.0, 0.3, 0.0]))
    await clock.sleep(0.5)
    assert second.state.flight_state is FlightState.FLYING
    await second.close()


async def test_flight_states_follow_the_vehicle(world: SimWorld, clock: SimClock) -> None:
    recorder = Recorder()
    driver = make_driver(world, recorder)
    await driver.connect()
    assert (driver.state.flight_state, driver.state.mode, driver.state.armed) == (FlightState.LANDED, "idle", False)
    assert driver.state.battery_fraction == 1.0 and driver.state.battery_v == pytest.approx(4.2)
    await driver.arm()
    assert driver.state.flight_state is FlightState.ARMED
    takeoff = asyncio.ensure_future(driver.takeoff(1.0, 2.0))
    await clock.sleep(0.5)
    assert driver.state.flight_state is FlightState.TAKING_OFF
    await takeoff
    assert driver.state.flight_state is FlightState.HOLDING
    await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
    await clock.sleep(0.2)
    assert driver.state.flight_state is FlightState.FLYING and driver.state.mode == "velocity"
    await driver.land()
    assert driver.state.flight_state is FlightState.LANDING
    await clock.sleep(6.0)
    assert driver.state.flight_state is FlightState.LANDED
    assert driver.state.battery_fraction < 1.0
    seen = [state.flight_state for state in recorder.states]
    assert (
        seen.index(FlightState.ARMED)
        < seen.index(FlightState.TAKING_OFF)
        < seen.index(FlightState.HOLDING)
        < seen.index(FlightState.FLYING)
        < seen.index(FlightState.LANDING)
    )
    await driver.close()


async def test_takeoff_times_out_when_the_vehicle_climbs_too_slowly(clock: SimClock) -> None:
    world = make_world(clock, params=MultirotorParams(max_climb_speed_mps=0.05))
    recorder = Recorder()
    driver = make_driver(world, recorder)
    await driver.connect()
    await driver.arm()
    start_s = clock.now_s()
    with pytest.raises(CommandTimeout) as raised:
        await driver.takeoff(1.0, 2.0)
    assert raised.value.timeout_s == 7.0
    assert clock.now_s() - start_s == pytest.approx(7.0, abs=0.06)
    outcomes = [(event.command, event.outcome) for event in recorder.events_of(CommandEvent)]
    assert ("takeoff", "accepted") in outcomes and ("takeoff", "CommandTimeout") in outcomes


async def test_takeoff_interrupted_by_an_emergency_stop(world: SimWorld, clock: SimClock) -> None:
    driver = make_driver(world, Recorder())
    await driver.connect()
    await driver.arm()
    takeoff = asyncio.ensure_future(driver.takeoff(1.0, 2.0))
    await clock.sleep(1.0)
    await driver.emergency_stop()
    with pytest.raises(CommandRejected, match="interrupted"):
        await takeoff
    await clock.sleep(1.0)
    assert driver.state.flight_state is FlightState.STOPPED
    with pytest.raises(NotReady):
        await driver.arm()


async def test_takeoff_checks_its_arguments_and_the_ceiling(world: SimWorld) -> None:
    driver = make_driver(world, Recorder())
    await driver.connect()
    await driver.arm()
    with pytest.raises(ValueError, match="height_m"):
        await driver.takeoff(0.0, 2.0)
    with pytest.raises(ValueError, match="duration_s"):
        await driver.takeoff(1.0, float("nan"))
    with pytest.raises(CommandRejected, match="ceiling"):
        await driver.takeoff(8.0, 2.0)
    assert driver.state.flight_state is FlightState.ARMED


async def test_velocity_command_event_only_when_tracking_starts(world: SimWorld, clock: SimClock) -> None:
    recorder = Recorder()
    driver = make_driver(world, recorder)
    await flying(driver)
    await stream_velocity(DriverHarness(driver, clock, recorder), np.array([0.2, 0.0, 0.0]), 1.0, 10.0)
    started = [event for event in recorder.events_of(CommandEvent) if event.command == "set_velocity"]
    assert len(started) == 1 and started[0].outcome == "ok"
    await driver.close()


async def test_setpoint_watchdog_uses_the_drivers_timeout(world: SimWorld, clock: SimClock) -> None:
    recorder = Recorder()
    driver = make_driver(world, recorder)
    driver.setpoint_timeout_s = 0.3
    await flying(driver)
    await driver.set_velocity(np.array([0.2, 0.0, 0.0]))
    sent_s = clock.now_s()
    await clock.sleep(1.0)
    failsafe = recorder.events_of(FailsafeTriggered)
    assert len(failsafe) == 1
    assert 0.3 - 1e-9 <= failsafe[0].time_s - sent_s <= 0.3 + 1.0 / world.telemetry_rate_hz + 1e-9
    assert "no velocity setpoint" in failsafe[0].reason
    assert world.mode(0) is VehicleMode.HOLD
    await driver.close()


async def test_low_battery_failsafe_reaches_the_driver(clock: SimClock) -> None:
    world = make_world(clock, battery_capacity_s=20.0)
    recorder = Recorder()
    driver = make_driver(world, recorder)
    await flying(driver)
    await clock.sleep(20.0)
    failsafes = recorder.events_of(FailsafeTriggered)
    assert failsafes and failsafes[0].action == "land" and "battery low" in failsafes[0].reason
    assert driver.state.flight_state in (FlightState.LANDING, FlightState.LANDED, FlightState.STOPPED)
    assert driver.state.battery_fraction <= world.battery_params.low_fraction
    with pytest.raises(NotReady):
        await driver.set_velocity(np.array([0.1, 0.0, 0.0]))
    await driver.close()


async def test_a_thousand_drivers_share_the_worlds_telemetry(clock: SimClock) -> None:
    world = SimWorld(clock, (0.0, 0.0, 0.0), (64.0, 64.0, 5.0), rng=np.random.default_rng(9), pose_noise_m=0.01)
    states: list = []
    context = DriverContext(clock=clock, on_state=states.append, resources={"sim_world": world})
    drivers = [
        SimDriver(VehicleSpec(f"v{k}", "sim", options={"initial_position_m": (2.0 * (k % 32) + 1.0, 2.0 * (k // 32) + 1.0, 0.0)}), context)
        for k in range(1000)
    ]
    for driver in drivers:
        await driver.connect()
    tasks_before = len(asyncio.all_tasks())
    states.clear()
    await clock.sleep(1.0)
    assert len(asyncio.all_tasks()) <= tasks_before + 1  # the clock's runner at most: no task per vehicle
    assert len(states) == 1000 * 20
    assert {state.vehicle_id for state in states} == {driver.vehicle_id for driver in drivers}
    assert world.telemetry_listener_count == 1000
    for driver in drivers:
        await driver.close()
    assert world.telemetry_listener_count == 0


async def test_set_velocities_batches_ready_drivers_and_reports_the_rest() -> None:
    clock = SimClock()
    world = make_world(clock)
    recorder = Recorder()
    drivers = [make_driver(world, recorder, f"sim{k}", (1.0 + k, 2.0, 0.0)) for k in range(4)]
    for driver in drivers:
        await driver.connect()
        await driver.arm()
    await asyncio.gather(*(driver.takeoff(1.0, 1.0) for driver in drivers[:3]))  # sim3 stays on the ground
    await drivers[2].close()
    velocities = np.array([[0.5, 0, 0], [0, 0.5, 0], [0.1, 0, 0], [0, 0, 0.5]])
    velocities[1, 1] = np.nan
    errors = await SimDriver.set_velocities(drivers, velocities)
    assert errors[0] is None
    assert isinstance(errors[1], ValueError)  # not finite: refused as set_velocity refuses it
    assert isinstance(errors[2], NotReady) and isinstance(errors[3], NotReady)
    assert world.mode(world.index_of("sim0")) is VehicleMode.VELOCITY
    assert world.mode(world.index_of("sim1")) is VehicleMode.HOLD
    await clock.sleep(0.8)
    assert drivers[0].state.velocity_mps[0] == pytest.approx(0.5, abs=0.05)
    starts = [e for e in recorder.events if isinstance(e, CommandEvent) and e.command == "set_velocity" and e.vehicle_id == "sim0"]
    assert len(starts) == 1
    for driver in drivers:
        await driver.close()
    world.close()
