"""The simulated world: every vehicle of a simulation, stepped as arrays.

All vehicles live in ``(N, 3)`` arrays and one :meth:`SimWorld.step` moves
them all with a handful of numpy operations (no loop over vehicles), so a
thousand vehicles step at 100 Hz far faster than real time.

Time: on a :class:`~sim.kernel.clock.SimClock` the world registers itself as a
stepper, so it advances exactly when the clock does, in fixed physics steps
(an accumulator carries the remainder). On any other clock, :meth:`run` (or
:meth:`ensure_running`) steps it from a task.

Per physics step, in order: setpoints by mode, the velocity model
(:mod:`sim.vehicle_model`), free fall of vehicles whose motors are off,
position integration, the arena box (the floor stops vehicles: landings end
disarmed, falls end stopped), takeoff completion, battery drain and its
failsafes, the collision check, and the telemetry ticks due.

Collisions are checked every physics step by default, with the uniform-grid
neighbour search of :mod:`sim.collisions` (no all-pairs matrix). Its cost
grows with the pairs inside ``separation_watch_m``: for 1,000 vehicles about
1 ms a check when spread over a large hall, about 2.5 ms when crowded 0.3 m
apart in a 10 x 10 x 5 m room (the physics itself is about 0.35 ms a step).
For such crowds, ``collision_rate_hz`` (e.g. 20) checks less often; a
contact shorter than the check period may then go unseen.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim import battery as battery_model
from sim.battery import BatteryParams
from sim.collisions import CollisionRecord, ContactTracker
from sim.errors import SimCommandError, SimConfigError, UnknownVehicle
from sim.kernel.clock import Clock, SimClock
from sim.kernel.fanout import Fanout
from sim.kernel.validation import finite_vector3, non_negative, positive
from sim.modes import ARMED, CONTROLLED, VehicleMode
from sim.telemetry import (
    FrameListener,
    TelemetryFrame,
    TelemetrySchedule,
    TelemetrySubscription,
    VehicleSnapshot,
)
from sim.vehicle_model import MultirotorParams, velocity_model

log = logging.getLogger(__name__)

_STEP_EPSILON = 1e-9
_IDLE, _ARMED, _TAKING_OFF, _VELOCITY, _HOLD, _LANDING, _FALLING, _STOPPED = (int(mode) for mode in VehicleMode)
_FLOOR_EPSILON_M = 1e-6


@dataclass(frozen=True)
class FailsafeRecord:
    """The simulated vehicle's own failsafe acted (low or empty battery, crash)."""

    time_s: float
    vehicle_id: str
    reason: str
    action: str


DEFAULT_MULTIROTOR = MultirotorParams()
DEFAULT_BATTERY = BatteryParams()

CollisionListener = Callable[[CollisionRecord], None]
FailsafeListener = Callable[[FailsafeRecord], None]


def _vector3(value: object, name: str) -> np.ndarray:
    return finite_vector3(value, name, SimConfigError)


def _positive(value: object, name: str) -> float:
    return positive(value, name, SimConfigError)


class SimWorld:
    """Simulated multirotors in an axis-aligned arena (world ENU, metres).

    Args:
        clock: the clock the world follows (a SimClock steps it directly).
        arena_min_m, arena_max_m: opposite corners of the arena; the floor is
            ``arena_min_m[2]``. Vehicles cannot leave the box.
        physics_rate_hz: fixed integration rate.
        params: the multirotor model of every vehicle.
        rng: the generator of the pose noise (explicit, for determinism).
        pose_noise_m: standard deviation of the noise on measured positions.
        battery_capacity_s: hover endurance of a full battery.
        battery: other battery parameters (its capacity is replaced by
            ``battery_capacity_s``).
        telemetry_rate_hz: default rate of telemetry listeners.
        collision_rate_hz: rate of the collision check; ``None``: every step.
        separation_watch_m: pairs closer than this feed ``min_separation_m``.
        crash_on_collision: colliding airborne vehicles lose their motors.
    """

    def __init__(
        self,
        clock: Clock,
        arena_min_m: object,
        arena_max_m: object,
        *,
        physics_rate_hz: float = 100.0,
        params: MultirotorParams = DEFAULT_MULTIROTOR,
        rng: np.random.Generator,
        pose_noise_m: float = 0.0,
        battery_capacity_s: float = 420.0,
        battery: BatteryParams = DEFAULT_BATTERY,
        telemetry_rate_hz: float = 20.0,
        collision_rate_hz: float | None = None,
        separation_watch_m: float = 0.5,
        crash_on_collision: bool = False,
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise SimConfigError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.arena_min_m = _vector3(arena_min_m, "arena_min_m")
        self.arena_max_m = _vector3(arena_max_m, "arena_max_m")
        for axis in range(3):
            if not self.arena_max_m[axis] > self.arena_min_m[axis]:
                raise SimConfigError(
                    f"arena_max_m[{axis}] ({self.arena_max_m[axis]}) must be greater than arena_min_m[{axis}] ({self.arena_min_m[axis]})"
                )
        self.arena_min_m.flags.writeable = False
        self.arena_max_m.flags.writeable = False
        self.physics_rate_hz = _positive(physics_rate_hz, "physics_rate_hz")
        self.physics_dt_s = 1.0 / self.physics_rate_hz
        self.pose_noise_m = non_negative(pose_noise_m, "pose_noise_m", SimConfigError)
        self.params = params
        self.battery_params = BatteryParams(
            capacity_s=_positive(battery_capacity_s, "battery_capacity_s"),
            cell_count=battery.cell_count,
            idle_load=battery.idle_load,
            sag_cell_v=battery.sag_cell_v,
            low_fraction=battery.low_fraction,
        )
        self.telemetry_rate_hz = _positive(telemetry_rate_hz, "telemetry_rate_hz")
        if collision_rate_hz is None:
            self._collision_interval_steps = 1
        else:
            self._collision_interval_steps = max(1, round(self.physics_rate_hz / _positive(collision_rate_hz, "collision_rate_hz")))
        self.crash_on_collision = bool(crash_on_collision)
        self._model = velocity_model(params.model)
        self._clock = clock
        self._rng = rng

        self._ids: list[str] = []
        self._ids_tuple: tuple[str, ...] = ()
        self._index: dict[str, int] = {}
        self._positions_m = np.empty((0, 3))
        self._velocities_mps = np.empty((0, 3))
        self._commanded_mps = np.empty((0, 3))
        self._targets_m = np.empty((0, 3))
        self._climb_mps = np.empty(0)
        self._radii_m = np.empty(0)
        self._modes = np.empty(0, dtype=np.int8)
        self._battery_fraction = np.empty(0)
        self._load = np.empty(0)

        self._origin_s = float(clock.now_s())
        self._fixed_steps = 0
        self._extra_s = 0.0
        self._steps_since_collision_check = 0
        self._pending_failsafes: list[FailsafeRecord] = []
        self._contacts = ContactTracker(_positive(separation_watch_m, "separation_watch_m"))
        self._telemetry = TelemetrySchedule()
        self._collision_fanout: Fanout[CollisionRecord] = Fanout("collision")
        self._failsafe_fanout: Fanout[FailsafeRecord] = Fanout("failsafe")
        self._runner: asyncio.Task[None] | None = None
        self._closed = False
        if isinstance(clock, SimClock):
            clock.add_stepper(self.step_to)

    # ---------------------------------------------------------------- vehicles

    @property
    def count(self) -> int:
        return len(self._ids)

    def __len__(self) -> int:
        return len(self._ids)

    @property
    def vehicle_ids(self) -> tuple[str, ...]:
        return self._ids_tuple

    @property
    def floor_z_m(self) -> float:
        return float(self.arena_min_m[2])

    @property
    def clock(self) -> Clock:
        return self._clock

    def add_vehicle(self, vehicle_id: str, position_m: object, radius_m: float | None = None) -> int:
        """Place a vehicle and return its index.

        On the floor (``z`` at ``arena_min_m[2]``) it starts IDLE; above the
        floor it starts armed and holding its position.
        """
        if not isinstance(vehicle_id, str) or not vehicle_id:
            raise SimConfigError(f"vehicle_id must be a non-empty string, got {vehicle_id!r}")
        if vehicle_id in self._index:
            raise SimConfigError(f"vehicle {vehicle_id!r} is already in the world")
        position = _vector3(position_m, f"position_m of {vehicle_id}")
        radius = self.params.radius_m if radius_m is None else _positive(radius_m, f"radius_m of {vehicle_id}")
        if np.any(position < self.arena_min_m) or np.any(position > self.arena_max_m):
            raise SimConfigError(
                f"position_m of {vehicle_id} {position.tolist()} is outside the arena {self.arena_min_m.tolist()} .. {self.arena_max_m.tolist()}"
            )
        if self.count:
            distances_m = np.linalg.norm(self._positions_m - position, axis=1)
            overlapping = np.flatnonzero(distances_m < self._radii_m + radius)
            if overlapping.size:
                other = self._ids[int(overlapping[0])]
                raise SimConfigError(
                    f"{vehicle_id} at {position.tolist()} overlaps {other} (centres {distances_m[overlapping[0]]:.3f} m apart)"
                )
        on_floor = position[2] <= self.floor_z_m + _FLOOR_EPSILON_M
        if on_floor:
            position[2] = self.floor_z_m
        index = self.count
        self._ids.append(vehicle_id)
        self._ids_tuple = tuple(self._ids)
        self._index[vehicle_id] = index
        self._positions_m = np.vstack([self._positions_m, position])
        self._velocities_mps = np.vstack([self._velocities_mps, np.zeros(3)])
        self._commanded_mps = np.vstack([self._commanded_mps, np.zeros(3)])
        self._targets_m = np.vstack([self._targets_m, position])
        self._climb_mps = np.append(self._climb_mps, 0.0)
        self._radii_m = np.append(self._radii_m, radius)
        self._modes = np.append(self._modes, np.int8(VehicleMode.IDLE if on_floor else VehicleMode.HOLD))
        self._battery_fraction = np.append(self._battery_fraction, 1.0)
        self._load = np.append(self._load, 0.0 if on_floor else 1.0)
        return index

    def set_battery_fraction(self, index: int, fraction: float) -> None:
        """Set one vehicle's charge (0..1): a simulation that starts with a part-used battery."""
        index = self._checked(index)
        value = float(fraction)
        if not 0.0 <= value <= 1.0:
            raise SimConfigError(f"battery fraction of {self._ids[index]!r} must be within 0..1, got {fraction!r}")
        self._battery_fraction[index] = value

    def index_of(self, vehicle_id: str) -> int:
        try:
            return self._index[vehicle_id]
        except KeyError:
            raise UnknownVehicle(f"no vehicle {vehicle_id!r} in the world") from None

    def _checked(self, index: int) -> int:
        if not isinstance(index, (int, np.integer)) or not 0 <= index < self.count:
            raise UnknownVehicle(f"no vehicle at index {index!r} (the world has {self.count})")
        return int(index)

    def mode(self, index: int) -> VehicleMode:
        return VehicleMode(int(self._modes[self._checked(index)]))

    def position_m(self, index: int) -> np.ndarray:
        """True position of one vehicle (a copy)."""
        return self._positions_m[self._checked(index)].copy()

    def velocity_mps(self, index: int) -> np.ndarray:
        return self._velocities_mps[self._checked(index)].copy()

    @property
    def positions_m(self) -> np.ndarray:
        """True positions, (N, 3) (a read-only copy)."""
        return self._read_only(self._positions_m)

    @property
    def velocities_mps(self) -> np.ndarray:
        return self._read_only(self._velocities_mps)

    @property
    def radii_m(self) -> np.ndarray:
        return self._read_only(self._radii_m)

    @property
    def modes(self) -> np.ndarray:
        """Mode of every vehicle as :class:`VehicleMode` integers, (N,)."""
        return self._read_only(self._modes)

    @property
    def armed(self) -> np.ndarray:
        return ARMED[self._modes]

    @property
    def battery_fraction(self) -> np.ndarray:
        return self._read_only(self._battery_fraction)

    @property
    def battery_voltage_v(self) -> np.ndarray:
        return battery_model.voltage_v(self._battery_fraction, self._load, self.battery_params)

    @staticmethod
    def _read_only(array: np.ndarray) -> np.ndarray:
        copy = array.copy()
        copy.flags.writeable = False
        return copy

    def measured_positions(self) -> np.ndarray:
        """Positions as a tracker would measure them: truth plus the world's pose noise."""
        if self.pose_noise_m == 0.0:
            return self._positions_m.copy()
        return self._positions_m + self._rng.normal(0.0, self.pose_noise_m, self._positions_m.shape)

    def snapshot(self, index: int) -> VehicleSnapshot:
        """One vehicle's telemetry now (position measured with noise)."""
        index = self._checked(index)
        position = self._positions_m[index].copy()
        if self.pose_noise_m:
            position += self._rng.normal(0.0, self.pose_noise_m, 3)
        mode = VehicleMode(int(self._modes[index]))
        return VehicleSnapshot(
            time_s=self.time_s,
            vehicle_id=self._ids[index],
            position_m=position,
            velocity_mps=self._velocities_mps[index].copy(),
            mode=mode,
            armed=mode.armed,
            battery_fraction=float(self._battery_fraction[index]),
            battery_voltage_v=float(battery_model.voltage_v(self._battery_fraction[index], self._load[index], self.battery_params)),
        )

    # ---------------------------------------------------------------- commands

    def _refuse(self, index: int, command: str, why: str) -> SimCommandError:
        return SimCommandError(f"{self._ids[index]}: cannot {command} while {VehicleMode(int(self._modes[index])).name}: {why}")

    def _set_mode(self, index: int, mode: VehicleMode) -> None:
        self._modes[index] = mode
        if not mode.controlled and mode is not VehicleMode.FALLING:
            self._velocities_mps[index] = 0.0

    def arm(self, index: int) -> None:
        """Arm the motors of a vehicle on the floor."""
        index = self._checked(index)
        mode = self.mode(index)
        if mode is VehicleMode.ARMED:
            return
        if mode is not VehicleMode.IDLE:
            raise self._refuse(index, "arm", "only an idle vehicle on the floor arms")
        if self._battery_fraction[index] <= self.battery_params.low_fraction:
            raise self._refuse(index, "arm", f"battery at {self._battery_fraction[index]:.0%}")
        self._set_mode(index, VehicleMode.ARMED)

    def disarm(self, index: int) -> None:
        index = self._checked(index)
        mode = self.mode(index)
        if mode is VehicleMode.IDLE:
            return
        if mode is not VehicleMode.ARMED:
            raise self._refuse(index, "disarm", "only on the floor; in the air use land or emergency_stop")
        self._set_mode(index, VehicleMode.IDLE)

    def takeoff(self, index: int, height_m: float, duration_s: float) -> None:
        """Climb to ``height_m`` above the floor at about ``height_m / duration_s``."""
        index = self._checked(index)
        height_m = _positive(height_m, "takeoff height_m")
        duration_s = _positive(duration_s, "takeoff duration_s")
        if self.mode(index) is not VehicleMode.ARMED:
            raise self._refuse(index, "take off", "arm it on the floor first")
        target_z_m = self.floor_z_m + height_m
        if target_z_m > self.arena_max_m[2]:
            raise SimConfigError(f"takeoff height_m {height_m} puts {self._ids[index]} above the arena ceiling at {self.arena_max_m[2]} m")
        self._targets_m[index] = (self._positions_m[index, 0], self._positions_m[index, 1], target_z_m)
        self._climb_mps[index] = min(height_m / duration_s, self.params.max_climb_speed_mps)
        self._set_mode(index, VehicleMode.TAKING_OFF)

    def set_velocity(self, index: int, v_world_mps: object) -> None:
        """Track a world-frame velocity (from HOLD or VELOCITY)."""
        index = self._checked(index)
        velocity = _vector3(v_world_mps, "v_world_mps")
        if self._modes[index] not in (VehicleMode.VELOCITY, VehicleMode.HOLD):
            raise self._refuse(index, "track a velocity", "only from HOLD or VELOCITY (take off first)")
        self._commanded_mps[index] = velocity
        self._modes[index] = VehicleMode.VELOCITY

    def set_velocities(self, indices: object, v_world_mps: object) -> None:
        """Vectorised :meth:`set_velocity`: ``indices`` (K,), ``v_world_mps`` (K, 3)."""
        indices = np.asarray(indices)
        velocities = np.asarray(v_world_mps, dtype=float)
        if indices.ndim != 1 or not np.issubdtype(indices.dtype, np.integer):
            raise SimConfigError(f"indices must be a 1-d integer array, got shape {indices.shape} of {indices.dtype}")
        if velocities.shape != (indices.size, 3):
            raise SimConfigError(f"v_world_mps must have shape ({indices.size}, 3), got {velocities.shape}")
        if not np.all(np.isfinite(velocities)):
            raise SimConfigError("v_world_mps must be finite")
        if indices.size and (indices.min() < 0 or indices.max() >= self.count):
            raise UnknownVehicle(f"indices out of range 0..{self.count - 1}")
        modes = self._modes[indices]
        refused = (modes != VehicleMode.VELOCITY) & (modes != VehicleMode.HOLD)
        if np.any(refused):
            raise self._refuse(int(indices[np.argmax(refused)]), "track a velocity", "only from HOLD or VELOCITY (take off first)")
        self._commanded_mps[indices] = velocities
        self._modes[indices] = VehicleMode.VELOCITY

    def hold(self, index: int, position_m: object | None = None) -> None:
        """Hold ``position_m``, by default where the vehicle is (ends a takeoff or landing).

        Holding again without a position keeps the position already held.
        """
        index = self._checked(index)
        mode = self.mode(index)
        if not mode.controlled:
            raise self._refuse(index, "hold", "only in the air with the motors on")
        if position_m is not None:
            target = _vector3(position_m, "hold position_m")
            if np.any(target < self.arena_min_m) or np.any(target > self.arena_max_m):
                raise SimConfigError(f"hold position_m {target.tolist()} is outside the arena")
            self._targets_m[index] = target
        elif mode is not VehicleMode.HOLD:
            self._targets_m[index] = self._positions_m[index]
        self._set_mode(index, VehicleMode.HOLD)

    def land(self, index: int) -> None:
        """Descend where the vehicle is; it disarms on the floor."""
        index = self._checked(index)
        mode = self.mode(index)
        if mode in (VehicleMode.IDLE, VehicleMode.LANDING):
            return
        if mode is VehicleMode.ARMED:
            self._set_mode(index, VehicleMode.IDLE)
            return
        if not mode.controlled:
            raise self._refuse(index, "land", "the motors are off")
        self._targets_m[index, :2] = self._positions_m[index, :2]
        self._set_mode(index, VehicleMode.LANDING)

    def emergency_stop(self, index: int) -> None:
        """Cut the motors: in the air the vehicle falls to the floor; it stays STOPPED."""
        index = self._checked(index)
        mode = self.mode(index)
        if mode is VehicleMode.STOPPED:
            return
        self._commanded_mps[index] = 0.0
        self._set_mode(index, VehicleMode.FALLING if mode.airborne else VehicleMode.STOPPED)

    def reset(self, index: int) -> None:
        """Make a STOPPED vehicle IDLE again (a reboot after an emergency stop)."""
        index = self._checked(index)
        mode = self.mode(index)
        if mode is VehicleMode.IDLE:
            return
        if mode is not VehicleMode.STOPPED:
            raise self._refuse(index, "reset", "only a stopped vehicle resets")
        self._set_mode(index, VehicleMode.IDLE)

    # --------------------------------------------------------------- listeners

    def on_collision(self, listener: CollisionListener) -> CollisionListener:
        """Call ``listener(CollisionRecord)`` at every contact onset; returns it."""
        self._collision_fanout.add(listener)
        return listener

    def remove_collision_listener(self, listener: CollisionListener) -> None:
        self._collision_fanout.remove(listener)

    def on_failsafe(self, listener: FailsafeListener) -> FailsafeListener:
        """Call ``listener(FailsafeRecord)`` whenever a vehicle's own failsafe acts."""
        self._failsafe_fanout.add(listener)
        return listener

    def remove_failsafe_listener(self, listener: FailsafeListener) -> None:
        self._failsafe_fanout.remove(listener)

    def add_telemetry_listener(self, listener: FrameListener, rate_hz: float | None = None) -> TelemetrySubscription:
        """Call ``listener(TelemetryFrame)`` at ``rate_hz`` (default: the world's telemetry rate)."""
        return self._telemetry.add(self.telemetry_rate_hz if rate_hz is None else rate_hz, listener, self.time_s)

    @property
    def telemetry_listener_count(self) -> int:
        return self._telemetry.listener_count

    @property
    def listener_errors(self) -> int:
        """Collision and failsafe listener calls that raised (each was logged and skipped)."""
        return self._collision_fanout.errors + self._failsafe_fanout.errors

    # -------------------------------------------------------------- collisions

    @property
    def collision_count(self) -> int:
        """Contact onsets so far (a pair that stays in contact counts once)."""
        return self._contacts.collision_count

    @property
    def min_separation_m(self) -> float:
        """Smallest centre distance seen between two vehicles (``inf`` until a
        pair comes within ``separation_watch_m``)."""
        return self._contacts.min_separation_m

    def contact_matrix(self) -> np.ndarray:
        """(N, N) booleans: which pairs are in contact at the last check."""
        return self._contacts.contact_matrix(self.count)

    def contact_pairs(self) -> list[tuple[str, str]]:
        index_a, index_b = self._contacts.contact_pairs
        return [(self._ids[a], self._ids[b]) for a, b in zip(index_a.tolist(), index_b.tolist(), strict=True)]

    def _check_collisions(self) -> None:
        if self.count < 2:
            return
        index_a, index_b, distances_m = self._contacts.update(self._positions_m, self._radii_m)
        if not index_a.size:
            return
        time_s = self.time_s
        crashed: list[FailsafeRecord] = []
        if self.crash_on_collision:
            struck = np.unique(np.concatenate([index_a, index_b]))
            struck = struck[CONTROLLED[self._modes[struck]] & (self._positions_m[struck, 2] > self.floor_z_m + _FLOOR_EPSILON_M)]
            self._modes[struck] = VehicleMode.FALLING
            crashed = [FailsafeRecord(time_s, self._ids[i], "collision", "motors off") for i in struck.tolist()]
        for a, b, distance in zip(index_a.tolist(), index_b.tolist(), distances_m.tolist(), strict=True):
            self._collision_fanout.emit(CollisionRecord(time_s, self._ids[a], self._ids[b], distance))
        for record in crashed:
            self._failsafe_fanout.emit(record)

    # -------------------------------------------------------------------- time

    @property
    def time_s(self) -> float:
        return self._origin_s + self._fixed_steps * self.physics_dt_s + self._extra_s

    def step_to(self, time_s: float) -> None:
        """Advance in fixed physics steps up to ``time_s`` (the remainder waits)."""
        target_steps = math.floor((time_s - self._origin_s - self._extra_s) / self.physics_dt_s + _STEP_EPSILON)
        while self._fixed_steps < target_steps:
            self._advance(self.physics_dt_s)
            self._fixed_steps += 1
            self._after_step()

    def step(self, dt_s: float | None = None) -> None:
        """One integration step of ``dt_s`` (default: one physics period)."""
        if dt_s is None:
            self._advance(self.physics_dt_s)
            self._fixed_steps += 1
        else:
            dt_s = _positive(dt_s, "dt_s")
            self._advance(dt_s)
            self._extra_s += dt_s
        self._after_step()

    def _after_step(self) -> None:
        self._steps_since_collision_check += 1
        if self._steps_since_collision_check >= self._collision_interval_steps:
            self._steps_since_collision_check = 0
            self._check_collisions()
        for record in self._pending_failsafes:
            self._failsafe_fanout.emit(record)
        self._pending_failsafes = []
        self._telemetry.fire_due(self.time_s, self.telemetry_frame)

    def _advance(self, dt_s: float) -> None:
        """Integrate every vehicle over ``dt_s`` (the physics, vectorised)."""
        if not self.count:
            return
        params = self.params
        modes = self._modes
        positions, velocities = self._positions_m, self._velocities_mps
        controlled = CONTROLLED[modes]
        falling = modes == _FALLING
        if not (controlled.any() or falling.any() or velocities.any()):
            # Every vehicle rests: nothing moves, only the batteries of armed vehicles drain.
            self._drain_batteries(dt_s, controlled, None)
            return
        taking_off = modes == _TAKING_OFF
        landing = modes == _LANDING
        tracking = modes == _VELOCITY

        setpoints = params.hold_gain_per_s * (self._targets_m - positions)
        vertical = setpoints[:, 2]
        setpoints[:, 2] = np.where(
            landing, -params.landing_speed_mps, np.where(taking_off, np.clip(vertical, -self._climb_mps, self._climb_mps), vertical)
        )
        setpoints = np.where(tracking[:, None], self._commanded_mps, setpoints)

        new_velocities = np.where(controlled[:, None], self._model(velocities, setpoints, dt_s, params), 0.0)
        if falling.any():
            new_velocities[falling] = velocities[falling] - np.array([0.0, 0.0, params.gravity_mps2 * dt_s])
        accelerations = (new_velocities - velocities) / dt_s
        moved = positions + 0.5 * (velocities + new_velocities) * dt_s

        new_positions = np.clip(moved, self.arena_min_m, self.arena_max_m)
        # A wall stops the velocity component that points out through it.
        outward = ((moved < self.arena_min_m) & (new_velocities < 0)) | ((moved > self.arena_max_m) & (new_velocities > 0))
        new_velocities[outward] = 0.0

        on_floor = new_positions[:, 2] <= self.floor_z_m + _FLOOR_EPSILON_M
        touched_down = landing & on_floor
        impacted = falling & on_floor
        reached = taking_off & (np.abs(new_positions[:, 2] - self._targets_m[:, 2]) <= params.takeoff_tolerance_m)
        if touched_down.any() or impacted.any() or reached.any():
            modes[touched_down] = _IDLE
            modes[impacted] = _STOPPED
            modes[reached] = _HOLD
            new_velocities[touched_down | impacted] = 0.0

        self._positions_m, self._velocities_mps = new_positions, new_velocities
        self._drain_batteries(dt_s, controlled, accelerations)

    def _drain_batteries(self, dt_s: float, controlled: np.ndarray, accelerations: np.ndarray | None) -> None:
        """Drain each battery by its load over ``dt_s``; ``accelerations`` None: nothing flies."""
        modes = self._modes
        if accelerations is None:
            load = np.zeros(len(modes))
        else:
            load = np.where(controlled, battery_model.thrust_load(accelerations, self.params.gravity_mps2), 0.0)
        load[modes == _ARMED] = self.battery_params.idle_load
        self._load = load
        self._battery_fraction = battery_model.drain(self._battery_fraction, load, dt_s, self.battery_params)
        motors_on = ARMED[modes]
        empty = motors_on & (self._battery_fraction <= 0.0)
        low = CONTROLLED[modes] & (modes != _LANDING) & ~empty & (self._battery_fraction <= self.battery_params.low_fraction)
        if not (np.any(empty) or np.any(low)):
            return
        time_s = self.time_s + dt_s
        for index in np.flatnonzero(low).tolist():
            self._targets_m[index, :2] = self._positions_m[index, :2]
            modes[index] = _LANDING
            self._pending_failsafes.append(
                FailsafeRecord(time_s, self._ids[index], f"battery low ({self._battery_fraction[index]:.0%})", "land")
            )
        for index in np.flatnonzero(empty).tolist():
            airborne = modes[index] != _ARMED
            self._set_mode(index, VehicleMode.FALLING if airborne else VehicleMode.STOPPED)
            self._pending_failsafes.append(FailsafeRecord(time_s, self._ids[index], "battery empty", "motors off"))

    def telemetry_frame(self) -> TelemetryFrame:
        """All vehicles' telemetry now (positions measured with noise)."""
        arrays = (
            self.measured_positions(),
            self._velocities_mps.copy(),
            self._modes.copy(),
            ARMED[self._modes],
            self._battery_fraction.copy(),
            self.battery_voltage_v,
        )
        for array in arrays:
            array.flags.writeable = False
        return TelemetryFrame(self.time_s, self._ids_tuple, *arrays)

    # ------------------------------------------------------------ wall clocks

    async def run(self) -> None:
        """Step the world along a clock that does not step it (a WallClock)."""
        while not self._closed:
            await self._clock.sleep(self.physics_dt_s)
            self.step_to(self._clock.now_s())

    def ensure_running(self) -> None:
        """Start :meth:`run` in a task unless the clock steps the world itself."""
        if isinstance(self._clock, SimClock) or self._closed:
            return
        if self._runner is None or self._runner.done():
            self._runner = asyncio.get_running_loop().create_task(self.run(), name="SimWorld")

    def close(self) -> None:
        """Detach from the clock and stop the stepping task (idempotent)."""
        self._closed = True
        if isinstance(self._clock, SimClock):
            self._clock.remove_stepper(self.step_to)
        if self._runner is not None:
            self._runner.cancel()
            self._runner = None
