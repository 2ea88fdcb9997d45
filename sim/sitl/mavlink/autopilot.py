"""The autopilot logic of the SITL vehicles: modes, arming, commands, setpoints, failsafes.

It drives the shared :class:`~sim.world.SimWorld` (the physics) the way the
imitated autopilot drives its motors, and answers as it does:

- Arming needs a position estimate and a mode that can run (PX4 refuses
  Offboard without a setpoint stream; neither flies manual modes, the SITL
  has no RC). PX4 answers a refusal with MAV_RESULT_TEMPORARILY_REJECTED,
  ArduPilot with MAV_RESULT_FAILED, each after a STATUSTEXT saying why.
- PX4 enters Offboard only after setpoints have streamed for more than a
  second (``OFFBOARD_WARMUP_S``); armed on the ground in Offboard it lifts
  off as soon as a setpoint asks to climb. ArduCopter in GUIDED needs
  MAV_CMD_NAV_TAKEOFF first and ignores setpoints on the ground; a velocity
  setpoint older than ``GUID_TIMEOUT`` makes it stop.
- Offboard loss (PX4): no setpoint for ``COM_OF_LOSS_T`` in Offboard holds
  for ``COM_FAIL_ACT_T``, then reacts as ``COM_OBL_RC_ACT`` says; when the
  setpoints come back the vehicle returns to Offboard (PX4's mode-fallback
  failsafe clears with its condition).
- GCS link loss: PX4 ``NAV_DLL_ACT`` after ``COM_DL_LOSS_T`` (then the same
  hold delay), ArduPilot ``FS_GCS_ENABLE`` after ``FS_GCS_TIMEOUT``; both
  off by default, as on the real autopilots.
- Auto-disarm: PX4 ``COM_DISARM_LAND`` after landing, ``COM_DISARM_PRFLT``
  when armed and never taking off; ArduCopter disarms once landed in LAND,
  and after ``DISARM_DELAY`` landed in other modes.
- Forced disarm (param2 = 21196) stops the motors in the air: the vehicle
  falls.

Timers run for all vehicles at once in :meth:`FleetAutopilot.tick`. Where the
flavours differ the autopilot asks its policy
(:mod:`sim.sitl.mavlink.flavours`); this module has no branch on the flavour.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.errors import SimError
from sim.modes import VehicleMode
from sim.sitl.mavlink.flavours import AutopilotPolicy, policy_for
from sim.sitl.mavlink.frames import WORLD_ORIGIN_ALT_M, ned_to_enu
from sim.sitl.mavlink.modes import Behaviour, ModeSpec
from sim.sitl.mavlink.state import FailsafeCause, FleetState, Reaction, SetpointKind
from sim.world import SimWorld

# Plain ints for the array comparisons of every tick: comparing an array with an IntEnum member is ~8x slower.
_BEHAVIOUR_LAND = int(Behaviour.LAND)
_BEHAVIOUR_OFFBOARD = int(Behaviour.OFFBOARD)
_BEHAVIOUR_RETURN = int(Behaviour.RETURN)
_BEHAVIOUR_TAKEOFF = int(Behaviour.TAKEOFF)
_FAILSAFECAUSE_NONE = int(FailsafeCause.NONE)
_FAILSAFECAUSE_OFFBOARD_LOSS = int(FailsafeCause.OFFBOARD_LOSS)
_SETPOINTKIND_VELOCITY = int(SetpointKind.VELOCITY)

log = logging.getLogger(__name__)

FORCE_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces the action (PX4; ArduPilot for disarming)."""

OFFBOARD_WARMUP_S = 1.0
LAND_DETECT_S = 0.5
VISION_TIMEOUT_S = 0.5
FLOOR_MARGIN_M = 0.03
LANDED_SPEED_MPS = 0.2
AIRBORNE_HEIGHT_M = 0.1
RETURN_ARRIVAL_M = 0.3
PX4_TAKEOFF_SPEED_MPS = 1.5

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED

_REACTION_BEHAVIOUR = {Reaction.HOLD: Behaviour.HOLD, Reaction.LAND: Behaviour.LAND, Reaction.RETURN: Behaviour.RETURN}

_WORLD_IDLE, _WORLD_ARMED, _WORLD_TAKING_OFF, _WORLD_VELOCITY, _WORLD_HOLD, _WORLD_LANDING, _WORLD_FALLING, _WORLD_STOPPED = (
    int(mode) for mode in VehicleMode
)

Say = Callable[[int, int, str], None]
"""``say(index, MAV_SEVERITY, text)``: a STATUSTEXT from vehicle ``index``."""


class FleetAutopilot:
    """The autopilots of all SITL vehicles of one flavour, over one shared world."""

    def __init__(
        self, world: SimWorld, state: FleetState, world_indices: np.ndarray, say: Say, on_home_changed: Callable[[int], None]
    ) -> None:
        self.world = world
        self.state = state
        self.autopilot = state.autopilot
        self.policy: AutopilotPolicy = policy_for(state.autopilot)
        self.world_indices = np.asarray(world_indices, dtype=int)
        self._say = say
        self._on_home_changed = on_home_changed
        self.refused = self.policy.refused
        self.world_errors = 0
        self.setpoints_ignored = 0
        self.landed = world.positions_m[self.world_indices, 2] <= world.floor_z_m + FLOOR_MARGIN_M
        for index in range(state.count):
            state.params[index, state.param_column[self.policy.system_id_param]] = state.system_ids[index]

    # ------------------------------------------------------------ helpers

    def _mode(self, name: str) -> ModeSpec:
        return self.policy.mode(name)

    def _mode_name(self, mode: ModeSpec) -> str:
        return self.policy.mode_name(mode)

    def _param(self, index: int, name: str) -> float:
        return float(self.state.params[index, self.state.param_column[name]])

    def _world_mode(self, index: int) -> VehicleMode:
        return self.world.mode(int(self.world_indices[index]))

    def _position(self, index: int) -> np.ndarray:
        return self.world.position_m(int(self.world_indices[index]))

    def _on_floor(self, index: int) -> bool:
        return bool(self._position(index)[2] <= self.world.floor_z_m + FLOOR_MARGIN_M)

    def _clamped(self, target_m: np.ndarray) -> np.ndarray:
        return np.clip(target_m, self.world.arena_min_m, self.world.arena_max_m)

    def _world_call(self, call: Callable[..., None], *args: object) -> bool:
        try:
            call(*args)
        except SimError as error:
            self.world_errors += 1
            log.debug("SITL world refused %s: %s", getattr(call, "__name__", call), error)
            return False
        return True

    def estimate_valid(self, now_s: float) -> np.ndarray:
        """Which vehicles have a position estimate (GPS on, or vision poses arriving)."""
        state = self.state
        return self.policy.estimate_valid(state, now_s - state.vision_last_s <= VISION_TIMEOUT_S)

    def offboard_signal(self, now_s: float) -> np.ndarray:
        """PX4's offboard signal: setpoints fresh within COM_OF_LOSS_T and streaming for over a second."""
        state = self.state
        timeout_s = self.policy.offboard_timeouts_s(state)
        fresh = now_s - state.last_setpoint_s <= np.maximum(timeout_s, 0.0)
        return fresh & (now_s - state.stream_start_s >= OFFBOARD_WARMUP_S)

    def can_run(self, index: int, mode: ModeSpec, now_s: float) -> str | None:
        """Why ``mode`` cannot run now, or ``None`` when it can."""
        behaviour = mode.behaviour
        if behaviour is Behaviour.MANUAL:
            return "no manual control input"
        if behaviour is Behaviour.MISSION:
            return "no mission uploaded"
        if behaviour is Behaviour.LAND:
            return None
        if not self.estimate_valid(now_s)[index]:
            return "no valid position estimate"
        if behaviour is Behaviour.OFFBOARD and self.policy.offboard_needs_signal and not self.offboard_signal(now_s)[index]:
            return "no offboard setpoint stream"
        return None

    # -------------------------------------------------------------- modes

    def set_mode(self, index: int, mode: ModeSpec, now_s: float, *, user: bool = True) -> int:
        """Switch modes as the autopilot would; returns the MAV_RESULT.

        Armed, a mode must be able to run. Disarmed, PX4 takes any mode (the
        arming checks come later); ArduCopter still checks what the mode needs.
        """
        state = self.state
        if user:
            armed = bool(state.armed[index])
            if armed or (self.policy.checks_modes_disarmed and mode.behaviour is not Behaviour.MANUAL):
                why = self.can_run(index, mode, now_s)
                if why is not None:
                    self._say(index, mavlink.MAV_SEVERITY_CRITICAL, self.policy.reject_mode_text(mode, why))
                    return self.refused
            state.clear_failsafe(index)
        state.set_mode(index, mode, user=user)
        self._enter(index, mode.behaviour, now_s)
        return ACCEPTED

    def _enter(self, index: int, behaviour: Behaviour, now_s: float) -> None:
        """Make the world do what ``behaviour`` means, for an armed vehicle."""
        if not self.state.armed[index]:
            return
        world_index = int(self.world_indices[index])
        world_mode = self._world_mode(index)
        if behaviour is Behaviour.HOLD:
            if world_mode.controlled:
                self._world_call(self.world.hold, world_index)
        elif behaviour is Behaviour.OFFBOARD:
            if now_s - self.state.last_setpoint_s[index] <= self._signal_timeout_s(index) and self.state.setpoint_kind[index]:
                self.apply_setpoint(index)
            elif world_mode.controlled:
                self._world_call(self.world.hold, world_index)
        elif behaviour is Behaviour.LAND:
            if world_mode.controlled and not self._on_floor(index):
                self._world_call(self.world.land, world_index)
        elif behaviour is Behaviour.TAKEOFF:
            if world_mode is VehicleMode.ARMED:
                self._lift_off(index, self._param(index, "MIS_TAKEOFF_ALT"), PX4_TAKEOFF_SPEED_MPS)
            elif world_mode.controlled:
                self._world_call(self.world.hold, world_index)
        elif behaviour is Behaviour.RETURN and world_mode.controlled:
            home = self.state.home_enu_m[index]
            target = self._clamped(np.array([home[0], home[1], self._position(index)[2]]))
            self._world_call(self.world.hold, world_index, target)

    def _lift_off(self, index: int, height_m: float, climb_mps: float) -> bool:
        ceiling_m = float(self.world.arena_max_m[2] - self.world.floor_z_m) - 0.05
        height_m = float(min(max(height_m, 0.05), ceiling_m))
        return self._world_call(self.world.takeoff, int(self.world_indices[index]), height_m, height_m / max(climb_mps, 1e-3))

    # ------------------------------------------------------------ arming

    def arm(self, index: int, now_s: float, forced: bool) -> int:
        state = self.state
        if state.armed[index]:
            return ACCEPTED
        if not self.policy.skips_arming_checks(forced):
            why = self._arming_problem(index, now_s)
            if why is not None:
                for text in self.policy.arming_refusal_texts(why):
                    self._say(index, mavlink.MAV_SEVERITY_CRITICAL, text)
                return self.refused
        world_index = int(self.world_indices[index])
        if self._world_mode(index) is VehicleMode.STOPPED:
            self._world_call(self.world.reset, world_index)
        if not self._world_call(self.world.arm, world_index):
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: motors not ready")
            return self.refused
        state.armed[index] = True
        state.armed_at_s[index] = now_s
        state.taken_off[index] = False
        state.home_enu_m[index] = self._position(index)
        self._on_home_changed(index)
        self._say(index, mavlink.MAV_SEVERITY_INFO, self.policy.armed_text)
        self._enter(index, state.behaviour_of(index), now_s)
        return ACCEPTED

    def _arming_problem(self, index: int, now_s: float) -> str | None:
        world_index = int(self.world_indices[index])
        if self.world.battery_fraction[world_index] <= self.world.battery_params.low_fraction:
            return "battery low"
        if not self.estimate_valid(now_s)[index]:
            return self.policy.no_estimate_text
        mode = self.state.modes[index]
        if self.policy.mode_not_armable(mode):
            return "Mode not armable"
        why = self.can_run(index, mode, now_s)
        if why is not None:
            return f"{self._mode_name(self.state.modes[index])} mode: {why}"
        return None

    def disarm(self, index: int, now_s: float, forced: bool, reason: str = "external command") -> int:
        state = self.state
        if not state.armed[index]:
            return ACCEPTED
        world_index = int(self.world_indices[index])
        world_mode = self._world_mode(index)
        if self._on_floor(index) or not world_mode.airborne:
            if world_mode is VehicleMode.ARMED:
                self._world_call(self.world.disarm, world_index)
            elif world_mode.controlled:
                self._world_call(self.world.land, world_index)
        elif forced:
            self._world_call(self.world.emergency_stop, world_index)
        else:
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, self.policy.disarm_denied_text)
            return self.refused
        self._mark_disarmed(index)
        self._say(index, mavlink.MAV_SEVERITY_INFO, self.policy.disarmed_text(reason))
        return ACCEPTED

    def _mark_disarmed(self, index: int) -> None:
        state = self.state
        state.armed[index] = False
        state.armed_at_s[index] = np.inf
        state.taken_off[index] = False
        state.clear_failsafe(index)
        if self.policy.holds_after_disarm_in_auto and state.behaviour_of(index) in (Behaviour.LAND, Behaviour.TAKEOFF, Behaviour.RETURN):
            state.set_mode(index, self._mode("HOLD"), user=True)

    def _kill_motors(self, index: int, reason: str) -> None:
        self._world_call(self.world.emergency_stop, int(self.world_indices[index]))
        self._mark_disarmed(index)
        self._say(index, mavlink.MAV_SEVERITY_EMERGENCY, reason)

    # ---------------------------------------------------------- commands

    def command(self, index: int, command: int, params: tuple[float, ...], now_s: float) -> int:
        """Handle one COMMAND_LONG / COMMAND_INT; returns its MAV_RESULT (streams and
        messages are the fleet's business and never reach here)."""
        p1, p2, p3, _p4, _p5, _p6, p7 = params
        if command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            if not math.isfinite(p1) or round(p1) not in (0, 1):
                return DENIED
            forced = math.isfinite(p2) and (round(p2) == FORCE_MAGIC or self.policy.is_forced_arm(p1, p2))
            return (
                self.arm(index, now_s, forced)
                if round(p1) == 1
                else self.disarm(index, now_s, forced, "external command (forced)" if forced else "external command")
            )
        if command == mavlink.MAV_CMD_DO_SET_MODE:
            mode = self._mode_from_command(p1, p2, p3)
            if mode is None:
                return DENIED
            return self.set_mode(index, mode, now_s)
        if command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return self.takeoff(index, p7, now_s)
        if command == mavlink.MAV_CMD_NAV_LAND:
            result = self.set_mode(index, self._mode("LAND"), now_s)
            land_text = self.policy.land_text
            if result == ACCEPTED and land_text is not None:
                self._say(index, mavlink.MAV_SEVERITY_INFO, land_text)
            return result
        if command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return self.set_mode(index, self._mode("RTL"), now_s)
        if command == mavlink.MAV_CMD_DO_FLIGHTTERMINATION:
            if not (math.isfinite(p1) and p1 > 0.5):
                return DENIED
            if not self.state.armed[index]:
                return DENIED
            self._kill_motors(index, "Flight termination active")
            return ACCEPTED
        return UNSUPPORTED

    def _mode_from_command(self, base_mode: float, custom_main: float, custom_sub: float) -> ModeSpec | None:
        if not (math.isfinite(base_mode) and math.isfinite(custom_main) and math.isfinite(custom_sub)):
            return None
        if not int(base_mode) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return None
        return self.policy.mode_from_command(int(custom_main), int(custom_sub))

    def set_mode_message(self, index: int, base_mode: int, custom_mode: int, now_s: float) -> int:
        """The legacy SET_MODE message."""
        if not base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED
        mode = self.policy.mode_for_custom(custom_mode)
        return DENIED if mode is None else self.set_mode(index, mode, now_s)

    def takeoff(self, index: int, altitude_m: float, now_s: float) -> int:
        """MAV_CMD_NAV_TAKEOFF to ``altitude_m`` (AMSL for PX4, above home for ArduCopter)."""
        if self.policy.takeoff_by_mode:
            return self._takeoff_by_mode(index, altitude_m, now_s)
        return self._takeoff_in_guided(index, altitude_m)

    def _takeoff_by_mode(self, index: int, altitude_m: float, now_s: float) -> int:
        """PX4: the Takeoff mode climbs to MIS_TAKEOFF_ALT, which the command may set."""
        state = self.state
        if math.isfinite(altitude_m):
            home_amsl_m = WORLD_ORIGIN_ALT_M + float(state.home_enu_m[index, 2])
            height_m = altitude_m - home_amsl_m
            if height_m <= 0:
                return DENIED
            state.params[index, state.param_column["MIS_TAKEOFF_ALT"]] = height_m
        return self.set_mode(index, self._mode("TAKEOFF"), now_s)

    def _takeoff_in_guided(self, index: int, altitude_m: float) -> int:
        """ArduCopter: armed in GUIDED on the ground, climb to ``altitude_m`` at WPNAV_SPEED_UP."""
        state = self.state
        if not (math.isfinite(altitude_m) and altitude_m > 0):
            return DENIED
        if not state.armed[index]:
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, "Takeoff: not armed")
            return self.refused
        if state.behaviour_of(index) is not Behaviour.OFFBOARD:
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, "Takeoff: switch to GUIDED first")
            return self.refused
        if self._world_mode(index) is not VehicleMode.ARMED:
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, "Takeoff: already flying")
            return self.refused
        climb_mps = self._param(index, "WPNAV_SPEED_UP") / 100.0
        if not self._lift_off(index, float(altitude_m), climb_mps):
            return self.refused
        state.setpoint_kind[index] = SetpointKind.NONE
        return ACCEPTED

    # --------------------------------------------------------- setpoints

    def setpoint(self, index: int, frame: int, type_mask: int, position_ned: np.ndarray, velocity_ned: np.ndarray, now_s: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED: note the stream, follow it in Offboard / GUIDED."""
        state = self.state
        if frame != mavlink.MAV_FRAME_LOCAL_NED:
            self.setpoints_ignored += 1
            return
        use_position = (type_mask & 0b111) != 0b111
        use_velocity = (type_mask & 0b111000) != 0b111000
        if not (use_position or use_velocity):
            self.setpoints_ignored += 1
            return
        current_enu = self._position(index)
        if use_position:
            wanted = np.where([(type_mask >> axis) & 1 == 0 for axis in range(3)], position_ned, np.nan)
            target_enu = state.origin_enu_m[index] + ned_to_enu(wanted)
            target_enu = np.where(np.isnan(target_enu), current_enu, target_enu)
            values = target_enu
            kind = SetpointKind.POSITION
        else:
            values = ned_to_enu(np.where([(type_mask >> (axis + 3)) & 1 == 0 for axis in range(3)], velocity_ned, 0.0))
            kind = SetpointKind.VELOCITY
        if not np.all(np.isfinite(values)):
            self.setpoints_ignored += 1
            return
        if now_s - state.last_setpoint_s[index] > self._signal_timeout_s(index):
            state.stream_start_s[index] = now_s
        state.last_setpoint_s[index] = now_s
        state.setpoint_kind[index] = kind
        state.setpoint_enu[index] = values
        if state.armed[index] and state.behaviour_of(index) is Behaviour.OFFBOARD:
            self.apply_setpoint(index)

    def _signal_timeout_s(self, index: int) -> float:
        return self.policy.signal_timeout_s(self.state, index)

    def apply_setpoint(self, index: int) -> None:
        """Fly the latest setpoint (lifting off first if PX4 is on the ground and it climbs)."""
        state = self.state
        kind = SetpointKind(int(state.setpoint_kind[index]))
        if kind is SetpointKind.NONE:
            return
        world_index = int(self.world_indices[index])
        world_mode = self._world_mode(index)
        values = state.setpoint_enu[index]
        if world_mode is VehicleMode.ARMED:
            if not self.policy.lifts_off_from_setpoint:
                return
            climbs = values[2] > self.world.floor_z_m + 0.05 if kind is SetpointKind.POSITION else values[2] > 0.05
            if not climbs or not self._world_call(self.world.takeoff, world_index, 0.05, 0.05):
                return
            world_mode = VehicleMode.TAKING_OFF
        if world_mode not in (VehicleMode.TAKING_OFF, VehicleMode.HOLD, VehicleMode.VELOCITY):
            return
        if kind is SetpointKind.POSITION:
            self._world_call(self.world.hold, world_index, self._clamped(values))
        else:
            if world_mode is VehicleMode.TAKING_OFF:
                self._world_call(self.world.hold, world_index)
            self._world_call(self.world.set_velocity, world_index, values)

    def vision(self, index: int, position_ned: np.ndarray, now_s: float) -> None:
        """VISION_POSITION_ESTIMATE / ATT_POS_MOCAP: an external pose for the estimator."""
        if not np.all(np.isfinite(position_ned)):
            return
        state = self.state
        state.vision_last_s[index] = now_s
        state.vision_ned_m[index] = position_ned
        state.vision_count[index] += 1

    # -------------------------------------------------------------- tick

    def tick(self, now_s: float) -> None:
        """Every timer of every vehicle: reconcile with the world, failsafes, auto-disarm."""
        state = self.state
        world = self.world
        rows = self.world_indices
        positions = world.positions_m[rows]
        velocities = world.velocities_mps[rows]
        speeds = np.sqrt(np.einsum("ai,ai->a", velocities, velocities))
        world_modes = world.modes[rows].astype(int)
        floor_z = world.floor_z_m
        anyone_armed = bool(state.armed.any())
        if anyone_armed:
            self._reconcile(now_s, world_modes)
            world_modes = world.modes[rows].astype(int)
        on_floor = positions[:, 2] <= floor_z + FLOOR_MARGIN_M
        resting = on_floor & (speeds < LANDED_SPEED_MPS) & (world_modes != _WORLD_TAKING_OFF)
        state.landed_since_s = np.where(resting, np.minimum(state.landed_since_s, now_s), np.inf)
        landed = resting & (now_s - state.landed_since_s >= LAND_DETECT_S)
        self.landed = landed
        if not anyone_armed:
            # Every timer below acts on armed vehicles only; a pending failsafe reaction still falls due.
            self._failsafe_reactions(now_s)
            return
        state.taken_off |= state.armed & (positions[:, 2] > floor_z + AIRBORNE_HEIGHT_M)
        behaviour = state.behaviour
        takeoff_done = state.armed & (behaviour == _BEHAVIOUR_TAKEOFF) & (world_modes == _WORLD_HOLD) & state.taken_off
        for index in np.flatnonzero(takeoff_done).tolist():
            state.set_mode(index, self._mode("HOLD"), user=True)
        home_distance = np.linalg.norm(positions[:, :2] - state.home_enu_m[:, :2], axis=-1)
        arrived = state.armed & (behaviour == _BEHAVIOUR_RETURN) & ~on_floor & (home_distance < RETURN_ARRIVAL_M)
        for index in np.flatnonzero(arrived).tolist():
            state.set_mode(index, self._mode("LAND"), user=False)
            self._enter(index, Behaviour.LAND, now_s)
        self._offboard_failsafe(now_s, on_floor)
        self._datalink_failsafe(now_s)
        self._failsafe_reactions(now_s)
        if self.policy.forgets_stale_velocity:
            self._guided_timeout(now_s, on_floor)
        self._auto_disarm(now_s, landed)

    def _reconcile(self, now_s: float, world_modes: np.ndarray) -> None:
        """Follow what the world did by itself: touchdown, motors off, battery landing."""
        state = self.state
        touched_down = state.armed & (world_modes == _WORLD_IDLE)
        for index in np.flatnonzero(touched_down).tolist():
            if not self._world_call(self.world.arm, int(self.world_indices[index])):
                self._mark_disarmed(index)
        motors_off = state.armed & ((world_modes == _WORLD_FALLING) | (world_modes == _WORLD_STOPPED))
        for index in np.flatnonzero(motors_off).tolist():
            self._mark_disarmed(index)
            self._say(index, mavlink.MAV_SEVERITY_EMERGENCY, "Motors stopped: vehicle falling")
        world_landing = state.armed & (world_modes == _WORLD_LANDING) & (state.behaviour != _BEHAVIOUR_LAND)
        for index in np.flatnonzero(world_landing).tolist():
            state.set_mode(index, self._mode("LAND"), user=False)
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, "Low battery: landing")

    def _offboard_failsafe(self, now_s: float, on_floor: np.ndarray) -> None:
        if not self.policy.has_offboard_loss_failsafe:
            return
        state = self.state
        signal = self.offboard_signal(now_s)
        fresh = now_s - state.last_setpoint_s <= np.maximum(state.param("COM_OF_LOSS_T"), 0.0)
        lost = state.armed & (state.behaviour == _BEHAVIOUR_OFFBOARD) & ~fresh & (state.failsafe_cause == _FAILSAFECAUSE_NONE)
        for index in np.flatnonzero(lost).tolist():
            reaction = self.policy.offboard_loss_reaction(int(self._param(index, "COM_OBL_RC_ACT")))
            self._trigger_failsafe(
                index, FailsafeCause.OFFBOARD_LOSS, reaction, self._param(index, "COM_FAIL_ACT_T"), "no offboard signal", now_s
            )
        user_offboard = np.array([mode.behaviour is Behaviour.OFFBOARD for mode in state.user_modes])
        regained = (state.failsafe_cause == _FAILSAFECAUSE_OFFBOARD_LOSS) & signal & user_offboard & state.armed & ~on_floor
        for index in np.flatnonzero(regained).tolist():
            state.clear_failsafe(index)
            state.set_mode(index, state.user_modes[index], user=False)
            self._say(index, mavlink.MAV_SEVERITY_INFO, "Failsafe cleared: offboard signal regained")
            self._enter(index, Behaviour.OFFBOARD, now_s)

    def _datalink_failsafe(self, now_s: float) -> None:
        state = self.state
        loss = self.policy.datalink_loss(state)
        actions, timeouts, table, delay = loss.actions, loss.timeouts_s, loss.reactions, loss.delays_s
        lost = (
            state.armed
            & state.taken_off
            & (actions > 0)
            & np.isfinite(state.last_gcs_heartbeat_s)
            & (now_s - state.last_gcs_heartbeat_s > timeouts)
            & (state.failsafe_cause == _FAILSAFECAUSE_NONE)
            & (state.behaviour != _BEHAVIOUR_LAND)
        )
        for index in np.flatnonzero(lost).tolist():
            reaction = table.get(int(actions[index]), Reaction.NONE)
            if reaction is not Reaction.NONE:
                self._trigger_failsafe(
                    index, FailsafeCause.DATALINK_LOSS, reaction, float(delay[index]), "no connection to the ground station", now_s
                )

    def _trigger_failsafe(self, index: int, cause: FailsafeCause, reaction: Reaction, delay_s: float, why: str, now_s: float) -> None:
        state = self.state
        state.failsafe_cause[index] = cause
        state.failsafe_reaction[index] = reaction
        delay_s = max(float(delay_s), 0.0)
        hold = self.policy.failsafe_mode(Behaviour.HOLD)
        if delay_s > 0 and reaction is not Reaction.HOLD:
            state.set_mode(index, hold, user=False)
            self._enter(index, Behaviour.HOLD, now_s)
            state.failsafe_react_at_s[index] = now_s + delay_s
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, f"Failsafe: {why}, {reaction.name.lower()} in {delay_s:g} s")
        else:
            state.failsafe_react_at_s[index] = now_s
            self._say(index, mavlink.MAV_SEVERITY_CRITICAL, f"Failsafe: {why}, {reaction.name.lower()}")

    def _failsafe_reactions(self, now_s: float) -> None:
        state = self.state
        due = (state.failsafe_cause != _FAILSAFECAUSE_NONE) & (now_s >= state.failsafe_react_at_s)
        for index in np.flatnonzero(due).tolist():
            state.failsafe_react_at_s[index] = np.inf
            reaction = Reaction(int(state.failsafe_reaction[index]))
            if reaction in (Reaction.TERMINATE, Reaction.DISARM):
                self._kill_motors(index, "Failsafe: motors stopped")
                continue
            behaviour = _REACTION_BEHAVIOUR[reaction]
            state.set_mode(index, self.policy.failsafe_mode(behaviour), user=False)
            self._enter(index, behaviour, now_s)

    def _guided_timeout(self, now_s: float, on_floor: np.ndarray) -> None:
        state = self.state
        stale = (
            state.armed
            & ~on_floor
            & (state.behaviour == _BEHAVIOUR_OFFBOARD)
            & (state.setpoint_kind == _SETPOINTKIND_VELOCITY)
            & (now_s - state.last_setpoint_s > state.param("GUID_TIMEOUT"))
        )
        for index in np.flatnonzero(stale).tolist():
            state.setpoint_kind[index] = SetpointKind.POSITION
            state.setpoint_enu[index] = self._position(index)
            self._world_call(self.world.hold, int(self.world_indices[index]))

    def _auto_disarm(self, now_s: float, landed: np.ndarray) -> None:
        state = self.state
        landed_for = now_s - (state.landed_since_s + LAND_DETECT_S)
        waiting_for = now_s - np.maximum(state.armed_at_s, state.landed_since_s)
        disarming = self.policy.auto_disarm(state, landed, landed_for, waiting_for)
        masks = (disarming.by_landing, disarming.by_waiting)
        reasons = (disarming.landing_reason, disarming.waiting_reason)
        for mask, reason in zip(masks, reasons, strict=True):
            for index in np.flatnonzero(mask).tolist():
                self.disarm(index, now_s, forced=False, reason=reason)
