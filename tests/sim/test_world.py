"""The simulated world: modes, free fall, floor, stepping, noise, collisions, telemetry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.battery import BatteryParams
from sim.collisions import CollisionRecord
from sim.errors import SimCommandError, SimConfigError, UnknownVehicle
from sim.kernel.clock import SimClock
from sim.modes import VehicleMode
from sim.telemetry import TelemetryFrame
from sim.vehicle_model import MultirotorParams
from sim.world import FailsafeRecord, SimWorld

ARENA_MIN_M = (0.0, 0.0, 0.0)
ARENA_MAX_M = (10.0, 10.0, 5.0)


def make_world(seed: int = 1, **options: object) -> SimWorld:
    return SimWorld(SimClock(), ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(seed), **options)


def run_for(world: SimWorld, duration_s: float) -> None:
    for _ in range(round(duration_s * world.physics_rate_hz)):
        world.step()


def airborne(
    world: SimWorld, vehicle_id: str = "a", position_m: tuple[float, float, float] = (5.0, 5.0, 0.0), height_m: float = 1.0
) -> int:
    index = world.add_vehicle(vehicle_id, position_m)
    world.arm(index)
    world.takeoff(index, height_m, 1.0)
    for _ in range(round(10.0 * world.physics_rate_hz)):
        if world.mode(index) is VehicleMode.HOLD:
            break
        world.step()
    assert world.mode(index) is VehicleMode.HOLD
    run_for(world, 1.0)  # settle
    return index


# ------------------------------------------------------------ construction


def test_rejects_bad_arena_and_rates() -> None:
    clock = SimClock()
    rng = np.random.default_rng(0)
    with pytest.raises(SimConfigError, match=r"arena_max_m\[2\]"):
        SimWorld(clock, (0, 0, 0), (1, 1, 0), rng=rng)
    with pytest.raises(SimConfigError, match="arena_min_m"):
        SimWorld(clock, (0, 0), (1, 1, 1), rng=rng)
    with pytest.raises(SimConfigError, match="physics_rate_hz"):
        SimWorld(clock, (0, 0, 0), (1, 1, 1), rng=rng, physics_rate_hz=0.0)
    with pytest.raises(SimConfigError, match="pose_noise_m"):
        SimWorld(clock, (0, 0, 0), (1, 1, 1), rng=rng, pose_noise_m=-0.1)
    with pytest.raises(SimConfigError, match=r"numpy\.random\.Generator"):
        SimWorld(clock, (0, 0, 0), (1, 1, 1), rng=np.random.RandomState(0))  # type: ignore[arg-type]


def test_add_vehicle_validates_id_position_and_overlap() -> None:
    world = make_world()
    assert world.add_vehicle("a", (1.0, 1.0, 0.0)) == 0
    assert world.index_of("a") == 0
    with pytest.raises(SimConfigError, match="already in the world"):
        world.add_vehicle("a", (2.0, 2.0, 0.0))
    with pytest.raises(SimConfigError, match="outside the arena"):
        world.add_vehicle("b", (11.0, 1.0, 0.0))
    with pytest.raises(SimConfigError, match="overlaps a"):
        world.add_vehicle("b", (1.05, 1.0, 0.0))
    with pytest.raises(SimConfigError, match="3 finite numbers"):
        world.add_vehicle("b", (1.0, math.nan, 0.0))
    with pytest.raises(SimConfigError, match="radius_m of b"):
        world.add_vehicle("b", (3.0, 3.0, 0.0), radius_m=0.0)
    with pytest.raises(UnknownVehicle):
        world.index_of("zz")
    with pytest.raises(UnknownVehicle):
        world.arm(5)
    assert world.vehicle_ids == ("a",)


def test_a_vehicle_placed_in_the_air_holds_there() -> None:
    world = make_world()
    index = world.add_vehicle("a", (2.0, 2.0, 1.5))
    assert world.mode(index) is VehicleMode.HOLD
    assert world.armed[index]
    run_for(world, 2.0)
    assert np.allclose(world.position_m(index), (2.0, 2.0, 1.5))


# ------------------------------------------------------------------- modes


def test_takeoff_climbs_to_the_height_and_holds() -> None:
    world = make_world()
    index = world.add_vehicle("a", (1.0, 1.0, 0.0))
    world.arm(index)
    world.takeoff(index, 1.2, 2.0)
    assert world.mode(index) is VehicleMode.TAKING_OFF
    run_for(world, 1.0)
    assert 0.3 < world.position_m(index)[2] < 0.7  # about 0.6 m/s, after the spin-up
    assert world.velocity_mps(index)[2] <= 0.6 + 1e-9
    run_for(world, 3.0)
    assert world.mode(index) is VehicleMode.HOLD
    assert world.position_m(index) == pytest.approx((1.0, 1.0, 1.2), abs=0.03)


def test_velocity_tracking_moves_the_vehicle() -> None:
    world = make_world()
    index = airborne(world)
    start = world.position_m(index)
    world.set_velocity(index, (0.5, -0.25, 0.0))
    run_for(world, 2.0)
    assert world.mode(index) is VehicleMode.VELOCITY
    assert world.velocity_mps(index) == pytest.approx((0.5, -0.25, 0.0), abs=1e-3)
    moved = world.position_m(index) - start
    lag_s = world.params.tau_s
    assert moved == pytest.approx((0.5 * (2.0 - lag_s), -0.25 * (2.0 - lag_s), 0.0), abs=0.02)


def test_set_velocities_is_vectorised_and_names_the_refused_vehicle() -> None:
    world = make_world()
    first = airborne(world, "a", (2.0, 2.0, 0.0))
    second = airborne(world, "b", (4.0, 2.0, 0.0))
    grounded = world.add_vehicle("c", (6.0, 2.0, 0.0))
    world.set_velocities(np.array([first, second]), np.array([[0.2, 0, 0], [0, 0.3, 0]]))
    run_for(world, 2.0)
    assert world.velocities_mps[[first, second]] == pytest.approx(np.array([[0.2, 0, 0], [0, 0.3, 0]]), abs=1e-3)
    with pytest.raises(SimCommandError, match="c: cannot track a velocity while IDLE"):
        world.set_velocities(np.array([first, grounded]), np.zeros((2, 3)))
    with pytest.raises(SimConfigError, match="shape"):
        world.set_velocities(np.array([first]), np.zeros((2, 3)))
    with pytest.raises(UnknownVehicle):
        world.set_velocities(np.array([7]), np.zeros((1, 3)))


def test_hold_stops_and_keeps_the_position() -> None:
    world = make_world()
    index = airborne(world)
    world.set_velocity(index, (1.0, 0.0, 0.0))
    run_for(world, 1.0)
    world.hold(index)
    held = world.position_m(index)
    run_for(world, 3.0)
    assert np.linalg.norm(world.velocity_mps(index)) < 0.01
    assert np.linalg.norm(world.position_m(index) - held) < 0.05


def test_hold_at_a_position_goes_there() -> None:
    world = make_world()
    index = airborne(world)
    world.hold(index, (6.0, 5.0, 2.0))
    run_for(world, 5.0)
    assert world.position_m(index) == pytest.approx((6.0, 5.0, 2.0), abs=0.01)
    with pytest.raises(SimConfigError, match="outside the arena"):
        world.hold(index, (6.0, 5.0, 9.0))


def test_landing_ends_on_the_floor_disarmed() -> None:
    world = make_world()
    index = airborne(world)
    world.land(index)
    assert world.mode(index) is VehicleMode.LANDING
    run_for(world, 1.0)
    assert world.velocity_mps(index)[2] == pytest.approx(-world.params.landing_speed_mps, abs=0.01)
    run_for(world, 5.0)
    assert world.mode(index) is VehicleMode.IDLE
    assert not world.armed[index]
    assert world.position_m(index)[2] == world.floor_z_m
    assert np.all(world.velocity_mps(index) == 0.0)


def test_free_fall_after_emergency_stop_follows_gravity_to_the_floor() -> None:
    world = make_world(physics_rate_hz=1000.0)
    index = world.add_vehicle("a", (5.0, 5.0, 2.0))
    world.emergency_stop(index)
    assert world.mode(index) is VehicleMode.FALLING and not world.armed[index]
    fall_time_s = math.sqrt(2 * 2.0 / world.params.gravity_mps2)
    run_for(world, 0.5)
    assert world.position_m(index)[2] == pytest.approx(2.0 - 0.5 * world.params.gravity_mps2 * 0.25, abs=1e-6)
    assert world.velocity_mps(index)[2] == pytest.approx(-world.params.gravity_mps2 * 0.5, abs=1e-6)
    steps = 0
    while world.mode(index) is VehicleMode.FALLING:
        world.step()
        steps += 1
    assert world.time_s == pytest.approx(fall_time_s, abs=2 * world.physics_dt_s)
    assert world.mode(index) is VehicleMode.STOPPED
    assert world.position_m(index)[2] == world.floor_z_m
    with pytest.raises(SimCommandError, match="cannot arm while STOPPED"):
        world.arm(index)
    world.reset(index)
    world.arm(index)


def test_the_floor_stops_a_vehicle_flying_down() -> None:
    world = make_world()
    index = airborne(world)
    world.set_velocity(index, (0.0, 0.0, -1.0))
    run_for(world, 3.0)
    assert world.position_m(index)[2] == world.floor_z_m
    assert world.velocity_mps(index)[2] == 0.0
    assert world.mode(index) is VehicleMode.VELOCITY  # pressed on the floor, not landed


def test_the_walls_and_ceiling_bound_the_vehicle() -> None:
    world = make_world(params=MultirotorParams(max_speed_mps=3.0))
    index = airborne(world, position_m=(9.5, 5.0, 0.0), height_m=4.5)
    world.set_velocity(index, (2.0, 0.0, 1.0))
    run_for(world, 2.0)
    assert world.position_m(index)[0] == 10.0
    assert world.position_m(index)[2] == 5.0
    assert world.velocity_mps(index)[0] == 0.0 and world.velocity_mps(index)[2] == 0.0


@pytest.mark.parametrize(
    "prepare, command, message",
    [
        (lambda w, i: None, lambda w, i: w.set_velocity(i, (1, 0, 0)), "cannot track a velocity while IDLE"),
        (lambda w, i: None, lambda w, i: w.takeoff(i, 1.0, 1.0), "cannot take off while IDLE"),
        (lambda w, i: w.arm(i), lambda w, i: w.set_velocity(i, (1, 0, 0)), "cannot track a velocity while ARMED"),
        (lambda w, i: w.arm(i), lambda w, i: w.hold(i), "cannot hold while ARMED"),
        (lambda w, i: (w.arm(i), w.takeoff(i, 1.0, 1.0)), lambda w, i: w.disarm(i), "cannot disarm while TAKING_OFF"),
        (
            lambda w, i: (w.arm(i), w.takeoff(i, 1.0, 1.0)),
            lambda w, i: w.set_velocity(i, (1, 0, 0)),
            "cannot track a velocity while TAKING_OFF",
        ),
        (lambda w, i: w.emergency_stop(i), lambda w, i: w.land(i), "cannot land while STOPPED"),
        (lambda w, i: None, lambda w, i: w.reset(i) or w.arm(i) or w.reset(i), "only a stopped vehicle resets"),
    ],
)
def test_misuse_raises_typed_errors(prepare, command, message) -> None:
    world = make_world()
    index = world.add_vehicle("a", (1.0, 1.0, 0.0))
    prepare(world, index)
    with pytest.raises(SimCommandError, match=message):
        command(world, index)


def test_takeoff_checks_its_arguments_and_the_ceiling() -> None:
    world = make_world()
    index = world.add_vehicle("a", (1.0, 1.0, 0.0))
    world.arm(index)
    with pytest.raises(SimConfigError, match="height_m"):
        world.takeoff(index, -1.0, 1.0)
    with pytest.raises(SimConfigError, match="duration_s"):
        world.takeoff(index, 1.0, 0.0)
    with pytest.raises(SimConfigError, match="ceiling"):
        world.takeoff(index, 6.0, 1.0)
    assert world.mode(index) is VehicleMode.ARMED


def test_land_on_the_floor_disarms_and_emergency_stop_on_the_floor_stops() -> None:
    world = make_world()
    index = world.add_vehicle("a", (1.0, 1.0, 0.0))
    world.arm(index)
    world.land(index)
    assert world.mode(index) is VehicleMode.IDLE
    world.emergency_stop(index)
    assert world.mode(index) is VehicleMode.STOPPED


# -------------------------------------------------------------------- time


def test_step_to_advances_in_whole_physics_steps() -> None:
    world = make_world()
    index = airborne(world)
    start_s = world.time_s
    world.set_velocity(index, (0.3, 0.0, 0.0))
    world.step_to(start_s + 0.015)
    assert world.time_s == pytest.approx(start_s + 0.01)
    world.step_to(start_s + 0.019)
    assert world.time_s == pytest.approx(start_s + 0.01)
    world.step_to(start_s + 0.02)
    assert world.time_s == pytest.approx(start_s + 0.02)
    world.step_to(start_s)  # the past: nothing happens
    assert world.time_s == pytest.approx(start_s + 0.02)


def test_step_to_in_pieces_equals_one_jump() -> None:
    def fly(pieces: list[float]) -> np.ndarray:
        world = make_world()
        index = airborne(world)
        world.set_velocity(index, (0.4, 0.2, 0.1))
        start_s = world.time_s
        for time_s in pieces:
            world.step_to(start_s + time_s)
        return world.position_m(index)

    jagged = list(np.cumsum(np.random.default_rng(2).uniform(0.0, 0.037, 200)))
    jagged = [t for t in jagged if t < 3.0] + [3.0]
    assert np.array_equal(fly(jagged), fly([3.0]))


def test_no_drift_over_many_steps() -> None:
    world = make_world()
    world.step_to(1000.0)
    assert world.time_s == pytest.approx(1000.0, abs=1e-9)


async def test_the_sim_clock_steps_the_world() -> None:
    clock = SimClock()
    world = SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(0))
    index = world.add_vehicle("a", (1.0, 1.0, 2.0))
    world.emergency_stop(index)
    await clock.sleep(0.3)
    assert world.time_s == pytest.approx(0.3)
    assert world.position_m(index)[2] < 2.0
    world.close()
    await clock.sleep(0.3)
    assert world.time_s == pytest.approx(0.3)


async def test_run_steps_the_world_on_a_clock_that_does_not() -> None:
    class ForwardingClock:
        """A clock that is not a SimClock (as a WallClock is not), on simulated time."""

        def __init__(self, inner: SimClock) -> None:
            self.inner = inner

        def now_s(self) -> float:
            return self.inner.now_s()

        async def sleep(self, duration_s: float) -> None:
            await self.inner.sleep(duration_s)

        async def sleep_until(self, time_s: float) -> None:
            await self.inner.sleep_until(time_s)

    inner = SimClock()
    clock = ForwardingClock(inner)
    world = SimWorld(clock, ARENA_MIN_M, ARENA_MAX_M, rng=np.random.default_rng(0))
    world.ensure_running()
    world.ensure_running()
    await clock.sleep(1.0)
    assert world.time_s == pytest.approx(1.0, abs=world.physics_dt_s + 1e-9)
    world.close()


# ------------------------------------------------------------------- noise


def test_pose_noise_is_seeded_and_has_the_given_spread() -> None:
    def measured(seed: int) -> np.ndarray:
        world = make_world(seed=seed, pose_noise_m=0.05)
        world.add_vehicle("a", (1.0, 1.0, 0.0))
        world.add_vehicle("b", (3.0, 1.0, 0.0))
        return np.stack([world.measured_positions() for _ in range(2000)])

    first, again, other = measured(11), measured(11), measured(12)
    assert np.array_equal(first, again)
    assert not np.array_equal(first, other)
    errors = first - np.array([[1.0, 1.0, 0.0], [3.0, 1.0, 0.0]])
    assert np.std(errors) == pytest.approx(0.05, rel=0.05)
    assert abs(np.mean(errors)) < 0.005


def test_no_noise_measures_the_truth() -> None:
    world = make_world()
    world.add_vehicle("a", (1.0, 2.0, 0.0))
    assert np.array_equal(world.measured_positions(), world.positions_m)
    assert np.array_equal(world.snapshot(0).position_m, world.position_m(0))


# -------------------------------------------------------------- collisions


def head_on(world: SimWorld) -> tuple[int, int]:
    a = airborne(world, "a", (4.0, 5.0, 0.0))
    b = airborne(world, "b", (6.0, 5.0, 0.0))
    return a, b


def test_head_on_collision_is_counted_once_with_a_record() -> None:
    world = make_world()
    records: list[CollisionRecord] = []
    world.on_collision(records.append)
    a, b = head_on(world)
    world.set_velocity(a, (0.5, 0.0, 0.0))
    world.set_velocity(b, (-0.5, 0.0, 0.0))
    run_for(world, 6.0)  # they meet, pass through each other and part
    assert world.collision_count == 1
    assert len(records) == 1
    record = records[0]
    assert (record.vehicle_a, record.vehicle_b) == ("a", "b")
    assert record.distance_m < 0.1
    assert record.time_s == pytest.approx(world.time_s - 6.0 + (1.9 / 1.0) + world.params.tau_s, abs=0.1)
    assert world.min_separation_m < 0.02
    assert not world.contact_matrix().any()
    world.set_velocity(a, (-0.5, 0.0, 0.0))
    world.set_velocity(b, (0.5, 0.0, 0.0))
    run_for(world, 8.0)
    assert world.collision_count == 2


def test_a_lasting_contact_is_one_collision() -> None:
    world = make_world()
    a, b = head_on(world)
    world.hold(a, (5.0, 5.0, 1.0))
    world.hold(b, (5.05, 5.0, 1.0))
    run_for(world, 6.0)
    assert world.collision_count == 1
    assert world.contact_matrix()[a, b] and world.contact_matrix()[b, a]
    assert world.contact_pairs() == [("a", "b")]


def test_crash_on_collision_cuts_both_motors() -> None:
    world = make_world(crash_on_collision=True)
    failsafes: list[FailsafeRecord] = []
    world.on_failsafe(failsafes.append)
    a, b = head_on(world)
    world.set_velocity(a, (0.5, 0.0, 0.0))
    world.set_velocity(b, (-0.5, 0.0, 0.0))
    run_for(world, 5.0)
    assert world.mode(a) is VehicleMode.STOPPED and world.mode(b) is VehicleMode.STOPPED
    assert {record.vehicle_id for record in failsafes} == {"a", "b"}
    assert all(record.reason == "collision" for record in failsafes)


def test_lower_collision_rate_checks_less_often() -> None:
    world = make_world(collision_rate_hz=10.0)
    records: list[CollisionRecord] = []
    world.on_collision(records.append)
    a, b = head_on(world)
    world.hold(a, (5.0, 5.0, 1.0))
    world.hold(b, (5.05, 5.0, 1.0))
    run_for(world, 5.0)
    assert len(records) == 1
    assert round(records[0].time_s * 10.0, 6) == round(records[0].time_s * 10.0)


def test_a_failing_listener_is_counted_and_stepping_goes_on() -> None:
    world = make_world()

    def broken(record: CollisionRecord) -> None:
        raise RuntimeError("listener bug")

    world.on_collision(broken)
    a, b = head_on(world)
    world.hold(a, (5.0, 5.0, 1.0))
    world.hold(b, (5.05, 5.0, 1.0))
    run_for(world, 5.0)
    assert world.listener_errors == 1
    assert world.collision_count == 1


# --------------------------------------------------------------- telemetry


def test_telemetry_listeners_tick_at_their_rate_and_share_a_frame() -> None:
    world = make_world(telemetry_rate_hz=20.0)
    world.add_vehicle("a", (1.0, 1.0, 0.0))
    first: list[TelemetryFrame] = []
    second: list[TelemetryFrame] = []
    slow: list[TelemetryFrame] = []
    world.add_telemetry_listener(first.append)
    subscription = world.add_telemetry_listener(second.append)
    world.add_telemetry_listener(slow.append, rate_hz=4.0)
    world.step_to(1.0)
    assert len(first) == 20 and len(slow) == 4
    assert all(a is b for a, b in zip(first, second, strict=False))
    assert [round(frame.time_s, 9) for frame in first] == [round(0.05 * k, 9) for k in range(1, 21)]
    assert first[0].vehicle_ids == ("a",) and first[0].positions_m.shape == (1, 3)
    assert not first[0].positions_m.flags.writeable
    subscription.cancel()
    subscription.cancel()
    world.step_to(2.0)
    assert len(first) == 40 and len(second) == 20
    assert world.telemetry_listener_count == 2


def test_frames_carry_every_vehicle() -> None:
    world = make_world()
    world.add_vehicle("a", (1.0, 1.0, 0.0))
    world.add_vehicle("b", (2.0, 1.0, 1.0))
    world.arm(0)
    frame = world.telemetry_frame()
    snapshot = frame.vehicle(1)
    assert snapshot.vehicle_id == "b" and snapshot.mode is VehicleMode.HOLD and snapshot.armed
    assert frame.vehicle(0).mode is VehicleMode.ARMED
    assert frame.armed.tolist() == [True, True]
    assert np.all(frame.battery_voltage_v > 3.5)


# ----------------------------------------------------------------- battery


def test_battery_drains_faster_in_flight_than_armed_on_the_ground() -> None:
    world = make_world(battery_capacity_s=100.0)
    flying = airborne(world, "a", (2.0, 2.0, 0.0))
    grounded = world.add_vehicle("b", (4.0, 4.0, 0.0))
    world.arm(grounded)
    idle = world.add_vehicle("c", (6.0, 4.0, 0.0))
    before = world.battery_fraction.copy()
    run_for(world, 10.0)
    used = before - world.battery_fraction
    assert used[flying] == pytest.approx(0.1, rel=0.01)  # hovering: 10 s of a 100 s battery
    assert used[grounded] == pytest.approx(0.1 * world.battery_params.idle_load, rel=0.01)
    assert used[idle] == 0.0
    assert world.battery_voltage_v[flying] < world.battery_voltage_v[idle]


def test_low_battery_lands_and_an_empty_one_cuts_the_motors() -> None:
    world = make_world(battery_capacity_s=8.0, battery=BatteryParams(low_fraction=0.3))
    failsafes: list[FailsafeRecord] = []
    world.on_failsafe(failsafes.append)
    index = airborne(world, height_m=2.0)
    run_for(world, 3.5)
    assert world.mode(index) is VehicleMode.LANDING
    assert failsafes[0].action == "land" and "battery low" in failsafes[0].reason
    run_for(world, 10.0)  # landing from 2 m takes longer than the charge left
    assert [record.action for record in failsafes] == ["land", "motors off"]
    assert world.mode(index) is VehicleMode.STOPPED
    assert world.position_m(index)[2] == world.floor_z_m
    world.reset(index)
    with pytest.raises(SimCommandError, match="battery at 0%"):
        world.arm(index)


def test_an_empty_battery_in_the_air_falls() -> None:
    world = make_world(battery_capacity_s=4.0, battery=BatteryParams(low_fraction=0.0))
    failsafes: list[FailsafeRecord] = []
    world.on_failsafe(failsafes.append)
    index = airborne(world, height_m=2.0)
    run_for(world, 2.0)
    assert [record.action for record in failsafes] == ["motors off"]
    assert world.mode(index) in (VehicleMode.FALLING, VehicleMode.STOPPED)


# ------------------------------------------------------------------- scale


def test_a_thousand_vehicles_step_together() -> None:
    world = make_world(separation_watch_m=0.5)
    world_max = np.array(ARENA_MAX_M)
    grid = np.array([(0.3 * (k % 30) + 0.5, 0.3 * ((k // 30) % 30) + 0.5, 0.3 * (k // 900) + 1.0) for k in range(1000)])
    assert np.all(grid < world_max)
    for k, position in enumerate(grid):
        world.add_vehicle(f"v{k}", position)
    velocities = np.random.default_rng(5).normal(0.0, 0.5, (1000, 3))
    world.set_velocities(np.arange(1000), velocities)
    run_for(world, 0.5)
    assert world.count == 1000
    assert np.all(world.modes == VehicleMode.VELOCITY)
    assert world.collision_count > 0  # 0.3 m apart at random velocities: some meet
    assert world.min_separation_m < 0.3
