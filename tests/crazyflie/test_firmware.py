"""The SITL Crazyflie's firmware on the fast simulated clock: supervisor, watchdog, priorities."""

from __future__ import annotations

import numpy as np

from sim.kernel.clock import SimClock
from sim.modes import VehicleMode
from sim.sitl.crazyflie import CrazyflieSitlFleet, SupervisorState
from sim.sitl.crazyflie.firmware import WDT_SHUTDOWN_S, WDT_STABILIZE_S, Plan, Setpoint
from tests.crazyflie.harness import make_world


async def fly_for(clock: SimClock, duration_s: float, step_s: float = 0.01) -> None:
    end_s = clock.now_s() + duration_s
    while clock.now_s() < end_s - 1e-9:
        await clock.sleep(step_s)


def fleet_on(clock: SimClock, **options) -> CrazyflieSitlFleet:
    world = make_world(clock)
    fleet = CrazyflieSitlFleet(world, np.array([[1.0, 1.0, 0.0]]), ports=[0], **options)
    fleet.start()
    return fleet


async def take_off(fleet: CrazyflieSitlFleet, clock: SimClock, height_m: float = 1.0) -> None:
    firmware = fleet.firmware
    assert firmware.request_arming(0, True)
    firmware.high_level(0, Plan.TAKEOFF, (1.0, 1.0, height_m), 1.0)
    await fly_for(clock, 1.5)
    assert abs(fleet.position_m(0)[2] - height_m) < 0.03


async def test_no_motor_runs_unarmed_and_arming_needs_the_pre_flight_state() -> None:
    clock = SimClock()
    fleet = fleet_on(clock)
    firmware = fleet.firmware
    firmware.high_level(0, Plan.TAKEOFF, (1.0, 1.0, 1.0), 1.0)
    firmware.low_level_setpoint(0, Setpoint.HOVER, (0.0, 0.0, 0.0, 1.0), clock.now_s())
    await fly_for(clock, 1.0)
    assert fleet.position_m(0)[2] == 0.0 and fleet.supervisor_state(0) is SupervisorState.PRE_FLIGHT
    assert firmware.info_bits()[0] == 0b1, "can be armed, nothing else"
    firmware.emergency_stop(0)
    assert not firmware.request_arming(0, True), "a locked supervisor refuses to arm"
    fleet.close()


async def test_watchdog_levels_out_at_half_a_second_and_locks_at_two() -> None:
    clock = SimClock()
    fleet = fleet_on(clock)
    await take_off(fleet, clock)
    firmware, world = fleet.firmware, fleet.world
    for _ in range(20):
        firmware.low_level_setpoint(0, Setpoint.VELOCITY, (0.5, 0.0, 0.0, 0.0), clock.now_s())
        await fly_for(clock, 0.05)
    last_s = clock.now_s()
    firmware.low_level_setpoint(0, Setpoint.VELOCITY, (0.5, 0.0, 0.0, 0.0), last_s)
    states = []
    while clock.now_s() < last_s + WDT_SHUTDOWN_S + 0.05:
        await fly_for(clock, 0.01)
        states.append((round(clock.now_s() - last_s, 2), fleet.supervisor_state(0), float(world.velocity_mps(0)[0])))
    level_out_s = next(age for age, state, _ in states if state is SupervisorState.LEVEL_OUT)
    locked_s = next(age for age, state, _ in states if state is SupervisorState.LOCKED)
    assert WDT_STABILIZE_S <= level_out_s <= WDT_STABILIZE_S + 0.011  # the first 100 Hz tick past the limit
    assert WDT_SHUTDOWN_S <= locked_s <= WDT_SHUTDOWN_S + 0.011
    assert next(vx for age, _, vx in states if age == round(level_out_s + 0.8, 2)) < 0.02, "no sideways motion once levelled out"
    assert world.mode(0) is VehicleMode.FALLING
    await fly_for(clock, 1.0)
    assert world.mode(0) is VehicleMode.STOPPED and fleet.supervisor_state(0) is SupervisorState.LOCKED
    assert "SUP: Locked, reboot required\n" in "".join(fleet.console_log[0])
    fleet.close()


async def test_the_high_level_commander_waits_for_the_hand_over() -> None:
    clock = SimClock()
    fleet = fleet_on(clock)
    await take_off(fleet, clock)
    firmware, world = fleet.firmware, fleet.world
    firmware.low_level_setpoint(0, Setpoint.HOVER, (0.0, 0.0, 0.0, 1.0), clock.now_s())
    await fly_for(clock, 0.1)
    firmware.high_level(0, Plan.LAND, (1.0, 1.0, 0.0), 2.0)
    await fly_for(clock, 0.3)
    assert world.mode(0) is not VehicleMode.LANDING, "the low-level setpoint has priority"
    firmware.notify_setpoint_stop(0, 0.2, clock.now_s())
    await fly_for(clock, 0.1)
    assert world.mode(0) is VehicleMode.LANDING, "handed over: the land flies"
    await fly_for(clock, 5.0)
    assert fleet.position_m(0)[2] == 0.0
    assert fleet.supervisor_state(0) is SupervisorState.PRE_FLIGHT and not fleet.armed(0), "landed, disarmed, not locked"
    fleet.close()


async def test_a_hand_over_nobody_takes_times_out() -> None:
    clock = SimClock()
    fleet = fleet_on(clock)
    await take_off(fleet, clock)
    firmware = fleet.firmware
    firmware.low_level_setpoint(0, Setpoint.HOVER, (0.0, 0.0, 0.0, 1.0), clock.now_s())
    firmware.notify_setpoint_stop(0, 0.3, clock.now_s())
    await fly_for(clock, 0.25)
    assert fleet.supervisor_state(0) is SupervisorState.LEVEL_OUT
    await fly_for(clock, 0.1)
    assert fleet.supervisor_state(0) is SupervisorState.LOCKED, "remainValidMillisecs ran out"
    fleet.close()


async def test_a_stop_setpoint_drops_the_vehicle_without_locking_and_auto_arming_rearms() -> None:
    clock = SimClock()
    fleet = fleet_on(clock, require_arming=False)
    assert fleet.armed(0) and fleet.firmware.info_bits()[0] & 0b100, "auto-armed"
    fleet.firmware.high_level(0, Plan.TAKEOFF, (1.0, 1.0, 0.5), 0.5)
    await fly_for(clock, 1.0)
    fleet.firmware.low_level_setpoint(0, Setpoint.STOP, (0.0, 0.0, 0.0, 0.0), clock.now_s())
    await fly_for(clock, 1.0)
    assert fleet.position_m(0)[2] == 0.0
    assert fleet.supervisor_state(0) is SupervisorState.READY and fleet.armed(0), "down, not locked, armed again"
    fleet.close()
