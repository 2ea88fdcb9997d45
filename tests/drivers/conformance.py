"""The driver conformance suite: what every :class:`~drivers.base.Driver` must do.

A driver's test module subclasses :class:`DriverConformance` (the subclass's
name starts with ``Test`` so pytest collects it) and implements
:meth:`DriverConformance.open_harness`: an async context manager yielding a
:class:`DriverHarness` with a fresh, unconnected driver on a vehicle resting
on the floor, the clock the driver waits on, a :class:`Recorder` wired to the
driver's ``on_state`` / ``on_event`` sinks, and, where the vehicle's truth is
known (a simulator), a function returning its true position.

The suite only waits through the harness's clock and uses tolerant bounds, so
it runs the same on a fast SimClock, a paced ``SimClock(realtime=True)`` or a
WallClock against a SITL vehicle over UDP. Tolerances are class attributes a
subclass may loosen for a slower vehicle.

    class TestMyDriver(DriverConformance):
        @contextlib.asynccontextmanager
        async def open_harness(self):
            ...
            yield DriverHarness(driver, clock, recorder, floor_z_m=0.0)
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import pytest

from drivers.base import Driver
from drivers.errors import DriverError, LinkLost, NotReady
from drivers.events import CommandEvent, Event, FailsafeTriggered, LinkChanged
from drivers.state import FlightState, LinkState, VehicleState
from sim.kernel.clock import Clock

E = TypeVar("E", bound=Event)


@dataclass
class Recorder:
    """Keeps every state and event a driver publishes; pass its methods as the sinks."""

    states: list[VehicleState] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)

    def on_state(self, state: VehicleState) -> None:
        self.states.append(state)

    def on_event(self, event: Event) -> None:
        self.events.append(event)

    def events_of(self, kind: type[E]) -> list[E]:
        return [event for event in self.events if isinstance(event, kind)]


@dataclass
class DriverHarness:
    """A driver under test and what the suite needs around it."""

    driver: Driver
    clock: Clock
    recorder: Recorder
    floor_z_m: float = 0.0
    true_position_m: Callable[[], np.ndarray] | None = None

    @property
    def state(self) -> VehicleState:
        return self.driver.state

    def position_m(self) -> np.ndarray:
        """The truth where the harness knows it, else the driver's telemetry."""
        if self.true_position_m is not None:
            return np.asarray(self.true_position_m(), dtype=float)
        return np.asarray(self.driver.state.position_m, dtype=float)


async def wait_until(clock: Clock, condition: Callable[[], bool], timeout_s: float, what: str, poll_s: float = 0.05) -> None:
    """Poll ``condition`` on ``clock``; fail the test naming ``what`` after ``timeout_s``."""
    deadline_s = clock.now_s() + timeout_s
    while not condition():
        if clock.now_s() >= deadline_s:
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what}")
        await clock.sleep(poll_s)


async def stream_velocity(harness: DriverHarness, v_world_mps: np.ndarray, duration_s: float, rate_hz: float) -> None:
    """Send ``v_world_mps`` at ``rate_hz`` for ``duration_s``, as a mission loop does."""
    clock = harness.clock
    end_s = clock.now_s() + duration_s
    period_s = 1.0 / rate_hz
    while clock.now_s() < end_s - 1e-9:
        await harness.driver.set_velocity(np.asarray(v_world_mps, dtype=float))
        await clock.sleep(min(period_s, end_s - clock.now_s()))


class DriverConformance:
    """The tests. Subclass and implement :meth:`open_harness`."""

    takeoff_height_m: float = 1.0
    takeoff_duration_s: float = 2.0
    height_tolerance_m: float = 0.15
    state_timeout_s: float = 5.0
    min_state_rate_hz: float = 5.0
    setpoint_rate_hz: float = 10.0
    tracking_duration_s: float = 2.0
    displacement_tolerance_m: float = 0.3
    cross_track_tolerance_m: float = 0.15
    speed_tolerance_mps: float = 0.15
    hold_settle_s: float = 2.0
    hold_speed_mps: float = 0.1
    hold_drift_m: float = 0.1
    land_timeout_s: float = 20.0
    fall_timeout_s: float = 5.0
    floor_tolerance_m: float = 0.1
    failsafe_margin_s: float = 2.0

    def open_harness(self) -> contextlib.AbstractAsyncContextManager[DriverHarness]:
        """A fresh harness (see the module docstring); closes everything on exit."""
        raise NotImplementedError(f"{type(self).__name__} must implement open_harness()")

    @pytest.fixture
    async def harness(self) -> AsyncIterator[DriverHarness]:
        async with self.open_harness() as harness:
            yield harness

    # ----------------------------------------------------------- helpers

    async def wait_state(
        self, harness: DriverHarness, condition: Callable[[VehicleState], bool], what: str, timeout_s: float | None = None
    ) -> VehicleState:
        await wait_until(
            harness.clock, lambda: condition(harness.driver.state), self.state_timeout_s if timeout_s is None else timeout_s, what
        )
        return harness.driver.state

    async def take_off(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        await harness.driver.arm()
        await harness.driver.takeoff(self.takeoff_height_m, self.takeoff_duration_s)

    def target_z_m(self, harness: DriverHarness) -> float:
        return harness.floor_z_m + self.takeoff_height_m

    # ------------------------------------------------------------- link

    async def test_connect_publishes_connected_state_with_position(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        state = await self.wait_state(
            harness, lambda s: s.link_state is LinkState.CONNECTED and s.has_position, "a connected state with a position"
        )
        assert state.vehicle_id == harness.driver.vehicle_id
        assert abs(state.position_m[2] - harness.floor_z_m) < self.floor_tolerance_m + self.height_tolerance_m
        assert not state.flight_state.airborne
        assert harness.recorder.states, "states must also go to context.on_state"

    async def test_connect_emits_link_changed(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        await self.wait_state(harness, lambda s: s.link_state is LinkState.CONNECTED, "CONNECTED")
        changes = harness.recorder.events_of(LinkChanged)
        assert any(change.new is LinkState.CONNECTED and change.vehicle_id == harness.driver.vehicle_id for change in changes)

    async def test_states_keep_coming_while_connected(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        start_s = harness.clock.now_s()
        await harness.clock.sleep(2.0)
        times_s = [state.time_s for state in harness.recorder.states if state.time_s > start_s]
        assert len(times_s) >= 2.0 * self.min_state_rate_hz, f"only {len(times_s)} states in 2 s"
        assert all(later >= earlier for earlier, later in itertools.pairwise(times_s)), "state times must not go backwards"
        assert harness.driver.state.age_s(harness.clock.now_s()) < 1.0

    # ------------------------------------------------------ arm, takeoff

    async def test_arm_reports_armed(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        await harness.driver.arm()
        state = await self.wait_state(harness, lambda s: s.armed, "armed")
        assert not state.flight_state.airborne
        assert any(event.command == "arm" for event in harness.recorder.events_of(CommandEvent))

    async def test_takeoff_reaches_height(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        assert abs(harness.position_m()[2] - self.target_z_m(harness)) <= self.height_tolerance_m
        state = await self.wait_state(harness, lambda s: s.flight_state.airborne and s.armed, "airborne and armed")
        assert abs(state.position_m[2] - self.target_z_m(harness)) <= self.height_tolerance_m + self.floor_tolerance_m
        assert any(event.command == "takeoff" for event in harness.recorder.events_of(CommandEvent))

    async def test_takeoff_before_arm_raises_not_ready(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        with pytest.raises(NotReady):
            await harness.driver.takeoff(self.takeoff_height_m, self.takeoff_duration_s)
        await harness.clock.sleep(0.5)
        assert abs(harness.position_m()[2] - harness.floor_z_m) < self.floor_tolerance_m

    async def test_set_velocity_before_takeoff_raises_not_ready(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        with pytest.raises(NotReady):
            await harness.driver.set_velocity(np.array([0.5, 0.0, 0.0]))
        await harness.driver.arm()
        with pytest.raises(NotReady):
            await harness.driver.set_velocity(np.array([0.5, 0.0, 0.0]))

    async def test_set_velocity_rejects_malformed_vectors(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        for bad in (np.array([0.1, 0.2]), np.array([np.nan, 0.0, 0.0]), np.array([0.0, np.inf, 0.0])):
            with pytest.raises(ValueError):
                await harness.driver.set_velocity(bad)

    # ---------------------------------------------------------- flying

    @pytest.mark.parametrize(
        "v_world_mps",
        [(0.5, 0.0, 0.0), (0.0, 0.5, 0.0), (0.0, 0.0, 0.25)],
        ids=["east", "north", "up"],
    )
    async def test_velocity_tracking_world_enu(self, harness: DriverHarness, v_world_mps: tuple[float, float, float]) -> None:
        await self.take_off(harness)
        velocity = np.array(v_world_mps)
        start_m = harness.position_m()
        await stream_velocity(harness, velocity, self.tracking_duration_s, self.setpoint_rate_hz)
        moved_m = harness.position_m() - start_m
        speed_mps = float(np.linalg.norm(velocity))
        direction = velocity / speed_mps
        along_m = float(moved_m @ direction)
        across_m = float(np.linalg.norm(moved_m - along_m * direction))
        expected_m = speed_mps * self.tracking_duration_s
        assert abs(along_m - expected_m) <= self.displacement_tolerance_m, (
            f"moved {along_m:.2f} m along {v_world_mps}, expected about {expected_m:.2f} m"
        )
        assert across_m <= self.cross_track_tolerance_m, f"drifted {across_m:.2f} m off the commanded direction"
        state_speed_mps = float(harness.driver.state.velocity_mps @ direction)
        assert abs(state_speed_mps - speed_mps) <= self.speed_tolerance_mps, (
            f"reported {state_speed_mps:.2f} m/s, commanded {speed_mps:.2f}"
        )
        assert harness.driver.state.flight_state is FlightState.FLYING

    async def test_hold_stops(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        await stream_velocity(harness, np.array([0.5, 0.0, 0.0]), 1.0, self.setpoint_rate_hz)
        await harness.driver.hold()
        await harness.clock.sleep(self.hold_settle_s)
        settled_m = harness.position_m()
        state = await self.wait_state(harness, lambda s: float(np.linalg.norm(s.velocity_mps)) < self.hold_speed_mps, "hold to stop")
        assert state.flight_state is FlightState.HOLDING
        await harness.clock.sleep(1.0)
        assert float(np.linalg.norm(harness.position_m() - settled_m)) <= self.hold_drift_m
        assert any(event.command == "hold" for event in harness.recorder.events_of(CommandEvent))

    async def test_land_ends_landed_and_disarmed(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        await harness.driver.land()
        state = await self.wait_state(
            harness, lambda s: s.flight_state is FlightState.LANDED and not s.armed, "LANDED and disarmed", self.land_timeout_s
        )
        assert abs(harness.position_m()[2] - harness.floor_z_m) <= self.floor_tolerance_m
        assert abs(state.position_m[2] - harness.floor_z_m) <= self.floor_tolerance_m + self.height_tolerance_m

    async def test_emergency_stop_falls_to_floor(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        await harness.driver.emergency_stop()
        await wait_until(
            harness.clock,
            lambda: abs(harness.position_m()[2] - harness.floor_z_m) <= self.floor_tolerance_m,
            self.fall_timeout_s,
            "the vehicle to reach the floor",
        )
        state = await self.wait_state(harness, lambda s: s.flight_state is FlightState.STOPPED and not s.armed, "STOPPED and disarmed")
        assert not state.flight_state.airborne
        with pytest.raises(NotReady):
            await harness.driver.set_velocity(np.array([0.5, 0.0, 0.0]))

    # --------------------------------------------------------- failsafes

    async def test_setpoint_timeout_holds_with_failsafe_event(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        timeout_s = harness.driver.setpoint_timeout_s
        await harness.driver.set_velocity(np.array([0.3, 0.0, 0.0]))
        last_setpoint_s = harness.clock.now_s()
        vehicle_id = harness.driver.vehicle_id

        def triggered() -> bool:
            return any(event.vehicle_id == vehicle_id for event in harness.recorder.events_of(FailsafeTriggered))

        await wait_until(harness.clock, triggered, timeout_s + self.failsafe_margin_s, "a FailsafeTriggered event")
        event = next(event for event in harness.recorder.events_of(FailsafeTriggered) if event.vehicle_id == vehicle_id)
        assert event.time_s - last_setpoint_s >= timeout_s - 0.05, "the failsafe fired before the setpoint timeout"
        assert event.action == "hold"
        state = await self.wait_state(
            harness,
            lambda s: s.flight_state is FlightState.HOLDING and float(np.linalg.norm(s.velocity_mps)) < self.hold_speed_mps,
            "the hold to stop the vehicle",
            self.hold_settle_s + self.state_timeout_s,
        )
        assert state.flight_state.airborne

    async def test_no_failsafe_while_setpoints_stream(self, harness: DriverHarness) -> None:
        await self.take_off(harness)
        duration_s = harness.driver.setpoint_timeout_s * 2.5
        await stream_velocity(harness, np.array([0.2, 0.0, 0.0]), duration_s, self.setpoint_rate_hz)
        assert not [event for event in harness.recorder.events_of(FailsafeTriggered) if event.vehicle_id == harness.driver.vehicle_id]
        assert harness.driver.state.flight_state is FlightState.FLYING

    # ------------------------------------------------------------- close

    async def test_close_is_idempotent(self, harness: DriverHarness) -> None:
        await harness.driver.connect()
        await harness.driver.close()
        await harness.driver.close()
        assert harness.driver.state.link_state is not LinkState.CONNECTED
        with pytest.raises((NotReady, LinkLost)):
            await harness.driver.set_velocity(np.array([0.1, 0.0, 0.0]))
        with pytest.raises(DriverError):
            await harness.driver.arm()

    async def test_close_before_connect_is_harmless(self, harness: DriverHarness) -> None:
        await harness.driver.close()
        await harness.driver.close()
