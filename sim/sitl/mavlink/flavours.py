"""What differs between the imitated autopilots, one policy object per flavour.

:class:`~sim.sitl.mavlink.autopilot.FleetAutopilot` runs the same state
machine for every vehicle; where PX4 and ArduCopter behave differently it
asks the fleet's :class:`AutopilotPolicy`:

- PX4 answers a refusal with MAV_RESULT_TEMPORARILY_REJECTED, takes any mode
  while disarmed, enters Offboard only on a setpoint stream (its *offboard
  signal*), lifts off from a climbing setpoint, takes off in its Takeoff mode,
  and has an offboard-loss failsafe.
- ArduCopter answers a refusal with MAV_RESULT_FAILED, checks a mode's needs
  even while disarmed, takes off with MAV_CMD_NAV_TAKEOFF in GUIDED, forgets a
  stale velocity setpoint after ``GUID_TIMEOUT`` and arms without checks on
  param2 = 2989.

The STATUSTEXT wording and the parameters each reads live here as well.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sim.sitl.mavlink.modes import FAILSAFE_MODE, MODES, Autopilot, Behaviour, ModeSpec, mode_for_custom, px4_mode
from sim.sitl.mavlink.params import SYSTEM_ID_PARAM
from sim.sitl.mavlink.state import FleetState, Reaction

ARDUPILOT_FORCE_ARM_MAGIC = 2989
"""param2 with which ArduPilot arms without its pre-arm checks."""

_PX4_NAMES = {
    "MANUAL": "Manual", "ALTCTL": "Altitude", "POSCTL": "Position", "TAKEOFF": "Takeoff", "HOLD": "Hold",
    "MISSION": "Mission", "RTL": "Return", "LAND": "Land", "ACRO": "Acro", "OFFBOARD": "Offboard", "STABILIZED": "Stabilized",
}  # fmt: skip
_PX4_OFFBOARD_LOSS = {
    0: Reaction.RETURN,
    1: Reaction.RETURN,
    2: Reaction.RETURN,
    3: Reaction.RETURN,
    4: Reaction.LAND,
    5: Reaction.HOLD,
    6: Reaction.TERMINATE,
    7: Reaction.DISARM,
}
_PX4_DATALINK_LOSS = {1: Reaction.HOLD, 2: Reaction.RETURN, 3: Reaction.LAND, 5: Reaction.TERMINATE, 6: Reaction.DISARM}
_ARDUPILOT_GCS_LOSS = {
    1: Reaction.RETURN,
    2: Reaction.RETURN,
    3: Reaction.RETURN,
    4: Reaction.RETURN,
    5: Reaction.LAND,
    6: Reaction.RETURN,
    7: Reaction.HOLD,
}


@dataclass(frozen=True)
class DatalinkLoss:
    """How a flavour reacts to a silent GCS, per vehicle: the action parameter, its timeout, the delay before reacting."""

    actions: np.ndarray
    timeouts_s: np.ndarray
    reactions: dict[int, Reaction]
    delays_s: np.ndarray


@dataclass(frozen=True)
class AutoDisarm:
    """Which vehicles disarm by themselves now, and the reason each mask gives."""

    by_landing: np.ndarray
    by_waiting: np.ndarray
    landing_reason: str
    waiting_reason: str


class AutopilotPolicy(abc.ABC):
    """The conventions and choices of one imitated autopilot."""

    autopilot: ClassVar[Autopilot]
    refused: ClassVar[int]
    """MAV_RESULT of a command the autopilot refuses for now."""
    checks_modes_disarmed: ClassVar[bool]
    """Whether a mode change is checked for what the mode needs while disarmed."""
    offboard_needs_signal: ClassVar[bool]
    """Whether Offboard runs only on a setpoint stream (PX4's offboard signal)."""
    lifts_off_from_setpoint: ClassVar[bool]
    """Whether a climbing setpoint lifts an armed vehicle off the ground."""
    holds_after_disarm_in_auto: ClassVar[bool]
    """Whether disarming in Land, Takeoff or Return falls back to Hold."""
    has_offboard_loss_failsafe: ClassVar[bool]
    forgets_stale_velocity: ClassVar[bool]
    """Whether a velocity setpoint older than ``GUID_TIMEOUT`` stops the vehicle (GUIDED)."""
    no_estimate_text: ClassVar[str]
    armed_text: ClassVar[str]
    disarm_denied_text: ClassVar[str]
    land_text: ClassVar[str | None]
    """STATUSTEXT on an accepted MAV_CMD_NAV_LAND, if the autopilot sends one."""
    takeoff_by_mode: ClassVar[bool]
    """Whether MAV_CMD_NAV_TAKEOFF switches to a Takeoff mode (PX4) rather than climbing in GUIDED."""

    def mode(self, name: str) -> ModeSpec:
        """The mode called ``name``."""
        return MODES[self.autopilot][name]

    def mode_for_custom(self, custom_mode: int) -> ModeSpec | None:
        """The mode a HEARTBEAT / SET_MODE ``custom_mode`` means, or ``None``."""
        return mode_for_custom(self.autopilot, custom_mode)

    def failsafe_mode(self, behaviour: Behaviour) -> ModeSpec:
        """The mode a failsafe switches to for ``behaviour``."""
        return self.mode(FAILSAFE_MODE[self.autopilot][behaviour])

    @property
    def system_id_param(self) -> str:
        """The parameter that holds the vehicle's MAVLink system id."""
        return SYSTEM_ID_PARAM[self.autopilot]

    @abc.abstractmethod
    def mode_name(self, mode: ModeSpec) -> str:
        """The mode's name as the autopilot's messages spell it."""

    @abc.abstractmethod
    def estimate_valid(self, state: FleetState, vision_fresh: np.ndarray) -> np.ndarray:
        """Which vehicles have a position estimate, given which have fresh vision poses."""

    @abc.abstractmethod
    def offboard_timeouts_s(self, state: FleetState) -> np.ndarray:
        """Per vehicle, how old the last setpoint may be for the offboard signal to hold."""

    @abc.abstractmethod
    def signal_timeout_s(self, state: FleetState, index: int) -> float:
        """After this long without a setpoint, a new one starts a new stream."""

    @abc.abstractmethod
    def reject_mode_text(self, mode: ModeSpec, why: str) -> str:
        """STATUSTEXT refusing a mode change."""

    @abc.abstractmethod
    def arming_refusal_texts(self, why: str) -> tuple[str, ...]:
        """STATUSTEXTs refusing to arm."""

    @abc.abstractmethod
    def disarmed_text(self, reason: str) -> str:
        """STATUSTEXT after disarming for ``reason``."""

    def skips_arming_checks(self, forced: bool) -> bool:
        """Whether a forced arm skips the pre-arm checks."""
        return False

    def is_forced_arm(self, p1: float, p2: float) -> bool:
        """Whether MAV_CMD_COMPONENT_ARM_DISARM with (p1, p2) forces (besides param2 = 21196)."""
        return False

    def mode_not_armable(self, mode: ModeSpec) -> bool:
        """Whether the autopilot refuses to arm in ``mode`` whatever else holds."""
        return False

    @abc.abstractmethod
    def mode_from_command(self, custom_main: int, custom_sub: int) -> ModeSpec | None:
        """The mode MAV_CMD_DO_SET_MODE asks for with custom mode (main, sub)."""

    def offboard_loss_reaction(self, action: int) -> Reaction:
        """What the offboard-loss failsafe does for the action parameter ``action``."""
        return Reaction.NONE

    @abc.abstractmethod
    def datalink_loss(self, state: FleetState) -> DatalinkLoss:
        """The GCS-loss failsafe's parameters, per vehicle."""

    @abc.abstractmethod
    def auto_disarm(self, state: FleetState, landed: np.ndarray, landed_for_s: np.ndarray, waiting_for_s: np.ndarray) -> AutoDisarm:
        """Who disarms by themselves now, from how long each has been landed or waiting armed."""


class Px4Policy(AutopilotPolicy):
    autopilot = Autopilot.PX4
    refused = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    checks_modes_disarmed = False
    offboard_needs_signal = True
    lifts_off_from_setpoint = True
    holds_after_disarm_in_auto = True
    has_offboard_loss_failsafe = True
    forgets_stale_velocity = False
    no_estimate_text = "no valid position estimate"
    armed_text = "Armed by external command"
    disarm_denied_text = "Disarming denied: not landed"
    land_text = "Landing at current position"
    takeoff_by_mode = True

    def mode_name(self, mode: ModeSpec) -> str:
        return _PX4_NAMES.get(mode.name, mode.name.title())

    def estimate_valid(self, state: FleetState, vision_fresh: np.ndarray) -> np.ndarray:
        return (state.param("EKF2_GPS_CTRL") > 0) | ((state.param("EKF2_EV_CTRL") > 0) & vision_fresh)

    def offboard_timeouts_s(self, state: FleetState) -> np.ndarray:
        return state.param("COM_OF_LOSS_T")

    def signal_timeout_s(self, state: FleetState, index: int) -> float:
        return max(float(state.params[index, state.param_column["COM_OF_LOSS_T"]]), 0.0)

    def reject_mode_text(self, mode: ModeSpec, why: str) -> str:
        return f"Switching to {self.mode_name(mode)} is currently not available"

    def arming_refusal_texts(self, why: str) -> tuple[str, ...]:
        return (f"Preflight Fail: {why}", "Arming denied: Resolve system health failures first")

    def disarmed_text(self, reason: str) -> str:
        return f"Disarmed by {reason}"

    def mode_from_command(self, custom_main: int, custom_sub: int) -> ModeSpec | None:
        return px4_mode(custom_main, custom_sub)

    def offboard_loss_reaction(self, action: int) -> Reaction:
        return _PX4_OFFBOARD_LOSS.get(action, Reaction.RETURN)

    def datalink_loss(self, state: FleetState) -> DatalinkLoss:
        return DatalinkLoss(state.param("NAV_DLL_ACT"), state.param("COM_DL_LOSS_T"), _PX4_DATALINK_LOSS, state.param("COM_FAIL_ACT_T"))

    def auto_disarm(self, state: FleetState, landed: np.ndarray, landed_for_s: np.ndarray, waiting_for_s: np.ndarray) -> AutoDisarm:
        after_landing = state.param("COM_DISARM_LAND")
        preflight = state.param("COM_DISARM_PRFLT")
        by_landing = state.armed & landed & state.taken_off & (after_landing > 0) & (landed_for_s >= after_landing)
        by_preflight = state.armed & landed & ~state.taken_off & (preflight > 0) & (waiting_for_s >= preflight)
        return AutoDisarm(by_landing, by_preflight, "landing", "auto preflight disarming")


class ArduPilotPolicy(AutopilotPolicy):
    autopilot = Autopilot.ARDUPILOT
    refused = mavlink.MAV_RESULT_FAILED
    checks_modes_disarmed = True
    offboard_needs_signal = False
    lifts_off_from_setpoint = False
    holds_after_disarm_in_auto = False
    has_offboard_loss_failsafe = False
    forgets_stale_velocity = True
    no_estimate_text = "Need Position Estimate"
    armed_text = "Arming motors"
    disarm_denied_text = "Disarm: not landed"
    land_text = None
    takeoff_by_mode = False

    land_disarm_s: ClassVar[float] = 1.0
    """ArduCopter disarms this long after landing in LAND."""
    signal_timeout: ClassVar[float] = 1.0
    """A setpoint after this long starts a new stream (GUIDED has no offboard signal)."""

    def mode_name(self, mode: ModeSpec) -> str:
        return mode.name

    def estimate_valid(self, state: FleetState, vision_fresh: np.ndarray) -> np.ndarray:
        source = state.param("EK3_SRC1_POSXY")
        return (source == 3) | ((source == 6) & vision_fresh)

    def offboard_timeouts_s(self, state: FleetState) -> np.ndarray:
        return np.full(state.count, np.inf)

    def signal_timeout_s(self, state: FleetState, index: int) -> float:
        return self.signal_timeout

    def reject_mode_text(self, mode: ModeSpec, why: str) -> str:
        return f"Mode change to {mode.name} failed: {why}"

    def arming_refusal_texts(self, why: str) -> tuple[str, ...]:
        return (f"PreArm: {why}",)

    def disarmed_text(self, reason: str) -> str:
        return "Disarming motors"

    def skips_arming_checks(self, forced: bool) -> bool:
        return forced

    def is_forced_arm(self, p1: float, p2: float) -> bool:
        return round(p1) == 1 and round(p2) == ARDUPILOT_FORCE_ARM_MAGIC

    def mode_not_armable(self, mode: ModeSpec) -> bool:
        return mode.behaviour in (Behaviour.LAND, Behaviour.RETURN)

    def mode_from_command(self, custom_main: int, custom_sub: int) -> ModeSpec | None:
        return mode_for_custom(self.autopilot, custom_main)

    def datalink_loss(self, state: FleetState) -> DatalinkLoss:
        return DatalinkLoss(state.param("FS_GCS_ENABLE"), state.param("FS_GCS_TIMEOUT"), _ARDUPILOT_GCS_LOSS, np.zeros(state.count))

    def auto_disarm(self, state: FleetState, landed: np.ndarray, landed_for_s: np.ndarray, waiting_for_s: np.ndarray) -> AutoDisarm:
        delay = state.param("DISARM_DELAY")
        in_land = state.behaviour == Behaviour.LAND
        by_landing = state.armed & landed & in_land & (landed_for_s >= self.land_disarm_s)
        by_delay = state.armed & landed & ~in_land & (delay > 0) & (waiting_for_s >= delay)
        return AutoDisarm(by_landing, by_delay, "landing", "disarm delay")


POLICIES: dict[Autopilot, AutopilotPolicy] = {Autopilot.PX4: Px4Policy(), Autopilot.ARDUPILOT: ArduPilotPolicy()}
"""The policy of each flavour (the objects hold no state, so fleets share them)."""


def policy_for(autopilot: Autopilot) -> AutopilotPolicy:
    """The policy of ``autopilot``."""
    return POLICIES[Autopilot(autopilot)]
