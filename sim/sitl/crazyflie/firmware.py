"""The flight firmware of SITL Crazyflies: supervisor, commander watchdog, high-level commander.

It imitates crazyflie-firmware's supervisor as of release 2026.08 (CRTP
protocol 12, :data:`~sim.sitl.crazyflie.profiles.CURRENT`) built with
``CONFIG_MOTORS_REQUIRE_ARMING`` (as for the Crazyflie 2.1 Brushless);
``require_arming=False`` gives the brushed 2.1's auto-arming of the older
build (:data:`~sim.sitl.crazyflie.profiles.LEGACY`). It runs on top of the
simulated world's vehicles. Every vehicle's state lives in arrays and
:meth:`FleetFirmware.tick` updates them all at once; packets change one
vehicle's state as they arrive.

Supervisor (``supervisor.c``, ``supervisor_state_machine.c``):

- pre-flight (checks passed, "can be armed") -> ready to fly once armed
  (an arming request) -> flying once the motors lift it -> back to pre-flight,
  disarmed, when it is down again (landed, or fell after a stop setpoint).
- Commander watchdog: no setpoint for 0.5 s (``COMMANDER_WDT_TIMEOUT_STABILIZE``)
  while flying: "warning, level out": roll and pitch level, so the simulated
  vehicle stops moving sideways; the height setpoint stays as it was. No
  setpoint for 2 s (``COMMANDER_WDT_TIMEOUT_SHUTDOWN``), an emergency stop,
  or a disarm while flying: the motors stop and the supervisor locks;
  only a reboot unlocks it.
- Motors run only when armed; setpoints to an unarmed vehicle do nothing.

Commander: a low-level setpoint (port 3 RPYT, port 7 generic) takes
priority over the high-level commander and disables it; ``notify setpoint
stop`` (port 7, channel 1) hands priority back and ages the last setpoint so
it times out after the given ``remainValidMillisecs`` unless the high-level
commander takes over. The high-level commander (port 8) feeds setpoints while
its planner is active (take-off, hover at the end of a trajectory, go-to,
land; idle after a landing feeds the null setpoint), so its flights never
trip the watchdog; its commands take effect only while it has priority.
"""

from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable

import numpy as np

from sim.errors import SimCommandError, SimError
from sim.modes import CONTROLLED, VehicleMode
from sim.sitl.crazyflie.profiles import CURRENT
from sim.world import SimWorld

log = logging.getLogger(__name__)

FIRMWARE_RELEASE = CURRENT.release
PROTOCOL_VERSION = CURRENT.protocol_version
WDT_STABILIZE_S = 0.5
WDT_SHUTDOWN_S = 2.0
EMERGENCY_STOP_WATCHDOG_S = 1.0
TAKEOFF_FROM_VELOCITY_M = 0.1
"""A velocity setpoint that climbs lifts a vehicle off the floor to this height first."""

_IDLE, _ARMED, _TAKING_OFF, _VELOCITY, _HOLD, _LANDING, _FALLING, _STOPPED = (int(mode) for mode in VehicleMode)

Say = Callable[[int, str], None]


class SupervisorState(enum.IntEnum):
    PRE_FLIGHT = 0  # checks passed, can be armed
    READY = 1  # armed on the floor
    FLYING = 2
    LEVEL_OUT = 3  # commander watchdog warning
    LOCKED = 4  # motors stopped by an exception; reboot required


class Source(enum.IntEnum):
    """Who has the commander's priority."""

    HIGH_LEVEL = 0
    LOW_LEVEL = 1


class Setpoint(enum.IntEnum):
    """The kind of the last low-level setpoint; its values are (a, b, c, d)."""

    NONE = 0
    VELOCITY = 1  # vx, vy, vz (world frame), yaw rate
    HOVER = 2  # vx, vy (body frame = world: the simulated vehicle does not yaw), yaw rate, z
    POSITION = 3  # x, y, z, yaw
    STOP = 4  # motors off
    ATTITUDE = 5  # roll / pitch / thrust kinds: flown as a level hover at the current height


class Planner(enum.IntEnum):
    DISABLED = 0
    IDLE = 1
    FLYING = 2
    LANDING = 3


# Plain ints for the array comparisons of every tick: comparing an array with an IntEnum member is ~8x slower.
_PLANNER_DISABLED = int(Planner.DISABLED)
_PLANNER_LANDING = int(Planner.LANDING)
_SETPOINT_ATTITUDE = int(Setpoint.ATTITUDE)
_SETPOINT_HOVER = int(Setpoint.HOVER)
_SETPOINT_NONE = int(Setpoint.NONE)
_SETPOINT_POSITION = int(Setpoint.POSITION)
_SETPOINT_VELOCITY = int(Setpoint.VELOCITY)
_SOURCE_HIGH_LEVEL = int(Source.HIGH_LEVEL)
_SOURCE_LOW_LEVEL = int(Source.LOW_LEVEL)
_SUPERVISORSTATE_FLYING = int(SupervisorState.FLYING)
_SUPERVISORSTATE_LEVEL_OUT = int(SupervisorState.LEVEL_OUT)
_SUPERVISORSTATE_LOCKED = int(SupervisorState.LOCKED)
_SUPERVISORSTATE_PRE_FLIGHT = int(SupervisorState.PRE_FLIGHT)
_SUPERVISORSTATE_READY = int(SupervisorState.READY)


class Plan(enum.IntEnum):
    """A high-level command waiting for priority."""

    NONE = 0
    TAKEOFF = 1
    GO_TO = 2
    LAND = 3
    STOP = 4


# bits of supervisor.info (supervisor.c)
INFO_CAN_BE_ARMED = 1 << 0
INFO_IS_ARMED = 1 << 1
INFO_AUTO_ARMED = 1 << 2
INFO_CAN_FLY = 1 << 3
INFO_IS_FLYING = 1 << 4
INFO_IS_TUMBLED = 1 << 5
INFO_IS_LOCKED = 1 << 6


class FleetFirmware:
    """The firmware of every SITL Crazyflie of a fleet, over the world's vehicles ``rows``."""

    def __init__(self, world: SimWorld, rows: np.ndarray, say: Say, *, require_arming: bool = True) -> None:
        count = len(rows)
        self.world = world
        self.rows = np.asarray(rows, dtype=np.intp)
        self.say = say
        self.require_arming = require_arming
        self.state = np.full(count, int(SupervisorState.PRE_FLIGHT), dtype=np.int8)
        self.armed = np.zeros(count, dtype=bool)
        self.setpoint_s = np.full(count, -math.inf)
        self.source = np.full(count, int(Source.HIGH_LEVEL), dtype=np.int8)
        self.setpoint_kind = np.zeros(count, dtype=np.int8)
        self.setpoint_values = np.zeros((count, 4))
        self.planner = np.full(count, int(Planner.DISABLED), dtype=np.int8)
        self.plan = np.zeros(count, dtype=np.int8)
        self.plan_target_m = np.zeros((count, 3))
        self.plan_duration_s = np.zeros(count)
        self.motors_cut = np.zeros(count, dtype=bool)
        self.emergency_stop_deadline_s = np.full(count, math.inf)
        self.external_position_m = np.full((count, 3), math.nan)
        self.external_poses = np.zeros(count, dtype=np.int64)
        self.setpoints = np.zeros(count, dtype=np.int64)
        self.high_level_commands = np.zeros(count, dtype=np.int64)
        self.refused_commands = np.zeros(count, dtype=np.int64)
        self.lock_reasons: list[str] = [""] * count
        if not require_arming:
            for index in range(count):
                self._auto_arm(index)

    # ------------------------------------------------------------ queries

    def info_bits(self) -> np.ndarray:
        """``supervisor.info`` of every vehicle."""
        state = self.state
        bits = np.where(state == _SUPERVISORSTATE_PRE_FLIGHT, INFO_CAN_BE_ARMED, 0)
        bits |= np.where(self.armed, INFO_IS_ARMED, 0)
        if not self.require_arming:
            bits |= INFO_AUTO_ARMED
        bits |= np.where(
            (state == _SUPERVISORSTATE_READY) | (state == _SUPERVISORSTATE_FLYING) | (state == _SUPERVISORSTATE_LEVEL_OUT), INFO_CAN_FLY, 0
        )
        bits |= np.where((state == _SUPERVISORSTATE_FLYING) | (state == _SUPERVISORSTATE_LEVEL_OUT), INFO_IS_FLYING, 0)
        bits |= np.where(state == _SUPERVISORSTATE_LOCKED, INFO_IS_LOCKED, 0)
        return bits.astype(np.uint16)

    def state_of(self, index: int) -> SupervisorState:
        return SupervisorState(int(self.state[index]))

    def _mode(self, index: int) -> int:
        return int(self.world.modes[self.rows[index]])

    # ------------------------------------------------------------ arming

    def request_arming(self, index: int, do_arm: bool) -> bool:
        """``supervisorRequestArming``: True if the request succeeded."""
        if do_arm == bool(self.armed[index]):
            return True
        if not do_arm:
            self.armed[index] = False
            if self.state[index] == _SUPERVISORSTATE_READY:
                self._disarm_on_floor(index)
                self.say(index, "SUP: Disarming\n")
            return True
        if self.state[index] != _SUPERVISORSTATE_PRE_FLIGHT:
            return False
        try:
            self.world.arm(int(self.rows[index]))
        except SimError as error:
            self.say(index, f"SUP: Arming refused: {error}\n")
            return False
        self.armed[index] = True
        self.state[index] = SupervisorState.READY
        if self.require_arming:
            self.say(index, "SUP: Ready to fly\n")
        return True

    def _auto_arm(self, index: int) -> None:
        try:
            self.world.arm(int(self.rows[index]))
        except SimError:
            return
        self.armed[index] = True
        self.state[index] = SupervisorState.READY

    def _disarm_on_floor(self, index: int) -> None:
        self.state[index] = SupervisorState.PRE_FLIGHT
        row = int(self.rows[index])
        if self.world.mode(row) is VehicleMode.ARMED:
            self.world.disarm(row)

    # --------------------------------------------------------- low level

    def low_level_setpoint(self, index: int, kind: Setpoint, values: tuple[float, float, float, float], now_s: float) -> None:
        """A setpoint on port 3 or 7: it takes priority and disables the high-level commander."""
        if not all(math.isfinite(value) for value in values):
            self.refused_commands[index] += 1
            return
        self.setpoints[index] += 1
        self.setpoint_s[index] = now_s
        self.source[index] = Source.LOW_LEVEL
        self.planner[index] = Planner.DISABLED
        self.plan[index] = Plan.NONE
        self.setpoint_kind[index] = kind
        self.setpoint_values[index] = values
        if self.state[index] not in (SupervisorState.READY, SupervisorState.FLYING, SupervisorState.LEVEL_OUT):
            return
        mode = self._mode(index)
        row = int(self.rows[index])
        if kind is Setpoint.STOP:
            if CONTROLLED[mode]:
                self.motors_cut[index] = True
                self.world.emergency_stop(row)
            return
        if mode == _ARMED:
            self._lift_off(index, kind, values)
        elif mode in (_HOLD, _VELOCITY):
            self._fly_low_level(np.array([index]))

    def _lift_off(self, index: int, kind: Setpoint, values: tuple[float, float, float, float]) -> None:
        """A vehicle armed on the floor climbs when its setpoint asks for height."""
        floor_m = self.world.floor_z_m
        if kind is Setpoint.VELOCITY and values[2] > 0.05:
            height_m, climb_mps = TAKEOFF_FROM_VELOCITY_M, values[2]
        elif kind in (Setpoint.HOVER, Setpoint.POSITION) and values[3 if kind is Setpoint.HOVER else 2] > floor_m + 0.05:
            height_m = values[3 if kind is Setpoint.HOVER else 2] - floor_m
            climb_mps = self.world.params.max_climb_speed_mps / 2.0
        else:
            return
        height_m = min(height_m, float(self.world.arena_max_m[2]) - floor_m - 0.01)
        self._world_call(index, self.world.takeoff, height_m, max(height_m / max(climb_mps, 1e-3), 0.05))

    def _fly_low_level(self, indices: np.ndarray) -> None:
        """Steer ``indices`` (in the air, low level in charge) by their last setpoints."""
        world = self.world
        current = world.modes[self.rows[indices]]
        indices = indices[(current == _HOLD) | (current == _VELOCITY)]
        if not indices.size:
            return
        rows = self.rows[indices]
        positions = world.positions_m[rows]
        kinds = self.setpoint_kind[indices]
        values = self.setpoint_values[indices]
        gain = world.params.hold_gain_per_s
        commands = np.zeros((indices.size, 3))
        velocity = kinds == _SETPOINT_VELOCITY
        hover = kinds == _SETPOINT_HOVER
        position = kinds == _SETPOINT_POSITION
        commands[velocity] = values[velocity, :3]
        commands[hover, :2] = values[hover, :2]
        commands[hover, 2] = gain * (values[hover, 3] - positions[hover, 2])
        commands[position] = gain * (values[position, :3] - positions[position])
        level = (self.state[indices] == _SUPERVISORSTATE_LEVEL_OUT) | (kinds == _SETPOINT_ATTITUDE) | (kinds == _SETPOINT_NONE)
        commands[level, :2] = 0.0
        commands[(kinds == _SETPOINT_ATTITUDE) | (kinds == _SETPOINT_NONE), 2] = 0.0
        climb = world.params.max_climb_speed_mps
        commands[:, 2] = np.clip(commands[:, 2], -climb, climb)
        world.set_velocities(rows, commands)

    def notify_setpoint_stop(self, index: int, remain_valid_s: float, now_s: float) -> None:
        """Hand priority back: the last setpoint stays valid ``remain_valid_s`` more."""
        self.source[index] = Source.HIGH_LEVEL
        self.setpoint_s[index] = min(self.setpoint_s[index], now_s - WDT_SHUTDOWN_S + max(0.0, remain_valid_s))
        if self.plan[index] != Plan.NONE:
            self._apply_plan(index)

    # -------------------------------------------------------- high level

    def high_level(self, index: int, plan: Plan, target_m: tuple[float, float, float], duration_s: float) -> None:
        """A high-level command; it flies at once if the high-level commander has priority."""
        self.high_level_commands[index] += 1
        self.plan[index] = plan
        self.plan_target_m[index] = target_m
        self.plan_duration_s[index] = duration_s
        self.planner[index] = {
            Plan.TAKEOFF: Planner.FLYING,
            Plan.GO_TO: Planner.FLYING,
            Plan.LAND: Planner.LANDING,
            Plan.STOP: Planner.IDLE,
        }[plan]
        if self.source[index] == _SOURCE_HIGH_LEVEL:
            self._apply_plan(index)

    def _apply_plan(self, index: int) -> None:
        plan = Plan(int(self.plan[index]))
        self.plan[index] = Plan.NONE
        target = self.plan_target_m[index]
        mode = self._mode(index)
        world = self.world
        row = int(self.rows[index])
        motors_allowed = self.state[index] in (SupervisorState.READY, SupervisorState.FLYING, SupervisorState.LEVEL_OUT)
        if plan is Plan.STOP:
            if CONTROLLED[mode]:
                self.motors_cut[index] = True
                world.emergency_stop(row)
            return
        if not motors_allowed:
            self.refused_commands[index] += 1
            return
        if plan is Plan.TAKEOFF:
            if mode == _ARMED:
                height_m = float(target[2]) - world.floor_z_m
                if height_m <= 0.0:
                    self.refused_commands[index] += 1
                    return
                self._world_call(index, world.takeoff, height_m, max(float(self.plan_duration_s[index]), 0.05))
            elif CONTROLLED[mode]:
                position = world.position_m(row)
                self._world_call(index, world.hold, (position[0], position[1], float(target[2])))
        elif not CONTROLLED[mode]:
            self.refused_commands[index] += 1  # go-to and land fly only in the air
        elif plan is Plan.GO_TO:
            self._world_call(index, world.hold, np.clip(target, world.arena_min_m, world.arena_max_m))
        elif plan is Plan.LAND:
            self._world_call(index, world.land)

    def _world_call(self, index: int, command: Callable, *args) -> None:
        try:
            command(int(self.rows[index]), *args)
        except (SimError, SimCommandError) as error:
            self.refused_commands[index] += 1
            log.info("SITL Crazyflie %d: %s", index, error)

    # ------------------------------------------------------ safety inputs

    def emergency_stop(self, index: int, reason: str = "Emergency stop") -> None:
        """Motors off at once; the supervisor locks (``EMERGENCY_STOP``, ``stabilizer.stop``)."""
        if self.state[index] != _SUPERVISORSTATE_LOCKED:
            self._lock(index, reason)

    def emergency_stop_watchdog(self, index: int, now_s: float) -> None:
        """Arm or feed the emergency-stop watchdog: no feed for 1 s is an emergency stop."""
        self.emergency_stop_deadline_s[index] = now_s + EMERGENCY_STOP_WATCHDOG_S

    def external_position(self, index: int, position_m: tuple[float, float, float]) -> None:
        if all(math.isfinite(value) for value in position_m):
            self.external_position_m[index] = position_m
            self.external_poses[index] += 1
        else:
            self.refused_commands[index] += 1

    def _lock(self, index: int, reason: str) -> None:
        self.state[index] = SupervisorState.LOCKED
        self.armed[index] = False
        self.planner[index] = Planner.IDLE
        self.plan[index] = Plan.NONE
        self.lock_reasons[index] = reason
        row = int(self.rows[index])
        if self.world.mode(row) is not VehicleMode.STOPPED:
            self.world.emergency_stop(row)
        self.say(index, f"SUP: {reason}\nSUP: Locked, reboot required\n")

    def reboot(self, index: int) -> None:
        """Power-cycle: a vehicle on the floor comes back unlocked, disarmed, idle."""
        row = int(self.rows[index])
        mode = self.world.mode(row)
        if mode.airborne:
            raise SimCommandError(f"vehicle {index} is in the air; it reboots on the floor")
        if mode is VehicleMode.STOPPED:
            self.world.reset(row)
        elif mode is VehicleMode.ARMED:
            self.world.disarm(row)
        self.state[index] = SupervisorState.PRE_FLIGHT
        self.armed[index] = False
        self.setpoint_s[index] = -math.inf
        self.source[index] = Source.HIGH_LEVEL
        self.setpoint_kind[index] = Setpoint.NONE
        self.planner[index] = Planner.DISABLED
        self.plan[index] = Plan.NONE
        self.motors_cut[index] = False
        self.emergency_stop_deadline_s[index] = math.inf
        self.lock_reasons[index] = ""
        if not self.require_arming:
            self._auto_arm(index)

    # ----------------------------------------------------------------- tick

    def tick(self, now_s: float) -> None:
        """One supervisor step for every vehicle (the firmware runs it at 100 Hz)."""
        world = self.world
        modes = world.modes[self.rows].astype(np.intp)
        state = self.state
        feeding = (self.source == _SOURCE_HIGH_LEVEL) & (self.planner != _PLANNER_DISABLED)
        age_s = np.where(feeding, 0.0, now_s - self.setpoint_s)
        in_flight = (state == _SUPERVISORSTATE_FLYING) | (state == _SUPERVISORSTATE_LEVEL_OUT)
        unlocked = state != _SUPERVISORSTATE_LOCKED

        watchdog = unlocked & (now_s > self.emergency_stop_deadline_s)
        shutdown = in_flight & (age_s > WDT_SHUTDOWN_S)
        disarmed = in_flight & ~self.armed
        crashed = in_flight & (modes == _FALLING) & ~self.motors_cut
        for index in np.flatnonzero(watchdog | shutdown | disarmed | crashed).tolist():
            if watchdog[index]:
                reason = "Emergency stop watchdog timed out"
            elif shutdown[index]:
                reason = f"Commander watchdog: no setpoint for {WDT_SHUTDOWN_S:g} s, motors stopped"
            elif disarmed[index]:
                reason = "Disarmed in flight"
            else:
                reason = "Crashed (motors off in the air)"
            self._lock(index, reason)

        state = self.state
        down = ((state == _SUPERVISORSTATE_FLYING) | (state == _SUPERVISORSTATE_LEVEL_OUT)) & (
            (modes == _IDLE) | (modes == _STOPPED) | (modes == _ARMED)
        )
        for index in np.flatnonzero(down).tolist():
            self._landed(index, int(modes[index]))

        lifted = (state == _SUPERVISORSTATE_READY) & CONTROLLED[modes]
        state[lifted] = SupervisorState.FLYING
        warn = (state == _SUPERVISORSTATE_FLYING) & (age_s > WDT_STABILIZE_S)
        for index in np.flatnonzero(warn).tolist():
            self.say(index, f"SUP: Commander watchdog: no setpoint for {WDT_STABILIZE_S:g} s, levelling out\n")
        state[warn] = SupervisorState.LEVEL_OUT
        state[(state == _SUPERVISORSTATE_LEVEL_OUT) & (age_s <= WDT_STABILIZE_S)] = SupervisorState.FLYING

        low_level = (self.source == _SOURCE_LOW_LEVEL) | (self.planner == _PLANNER_DISABLED)
        steer = (
            low_level
            & ((state == _SUPERVISORSTATE_FLYING) | (state == _SUPERVISORSTATE_LEVEL_OUT))
            & ((modes == _HOLD) | (modes == _VELOCITY))
        )
        self._fly_low_level(np.flatnonzero(steer))

    def _landed(self, index: int, mode: int) -> None:
        """Down again after a flight: landed -> reset -> pre-flight, disarmed."""
        row = int(self.rows[index])
        if mode == _STOPPED:
            self.world.reset(row)
        elif mode == _ARMED:
            self.world.disarm(row)
        self.armed[index] = False
        self.motors_cut[index] = False
        self.state[index] = SupervisorState.PRE_FLIGHT
        if self.planner[index] == _PLANNER_LANDING:
            self.planner[index] = Planner.IDLE
        if self.require_arming:
            self.say(index, "SUP: Landed, disarming\n")
        else:
            self._auto_arm(index)
