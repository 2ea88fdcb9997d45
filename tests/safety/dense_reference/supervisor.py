"""Dense reference: ``gcs/safety/supervisor.py`` as it was with ``(N, N)`` pair arrays (commit 95c885d), frozen,
but for the per-vehicle rules (pose brake, battery, link quality), which it takes from
:mod:`gcs.safety.vehicle_rules` like the supervisor, so the two still decide alike.

The safety supervisor: every setpoint to every vehicle passes through it.

Pure and vectorised: a snapshot, the algorithm's desired velocities, the
previous :class:`SupervisorState` and the settings go in; filtered setpoints,
per-vehicle :class:`Command` values, typed events and the new state come out.
No I/O, no clock (time comes in the snapshot), no loops over vehicles or
pairs in the arithmetic.

Order of the rules in :meth:`Supervisor.filter`, and why:

0. Input hygiene (:mod:`gcs.safety.inputs`): malformed numbers are dropped
   first so no rule ever computes on them.
1. Health and latches (:mod:`gcs.safety.health`, operator actions): decide
   *which* vehicles may be steered before steering any. A vehicle with a
   stale pose, no link, a latched landing or stop, or outside the fence with
   ``breach_action`` HOLD / LAND is not steered: its setpoint is zero, its
   command says what to do instead, and it stays an obstacle for the others
   at its last known position. Only airborne vehicles are steered.
2. Speed limit, then acceleration limit: shape the request into something a
   vehicle can track. Both are convex clips, so the acceleration step keeps
   the speed bound.
3. Geofence: a vehicle outside flies back at ``return_speed_mps``
   (``breach_action`` RETURN); every setpoint is clipped per axis so the
   vehicle is still inside one period later.
4. Downdraft exclusion (:mod:`gcs.safety.downdraft`), which re-enforces the
   geofence box with every change it makes. The hard constraints come last
   because nothing after them may undo them; they may break the acceleration
   limit (safety before smoothness) but never the speed limit.
5. Separation monitor: watches positions and reports; it changes nothing.

Commands combine by severity (``FLY < HOLD < LAND < STOP``): a latched LAND
or STOP is never weakened. Vehicles on the ground get ``HOLD`` (stay put);
the mission loop sends nothing to vehicles that are not airborne.

Operator actions (:meth:`Supervisor.land_all`, :meth:`Supervisor.emergency_stop`)
act at once on the state, latch, and override everything; after one, the
state's ``latched_commands`` hold the command to send every vehicle right away.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from drivers.events import Event
from gcs.config.models import ArenaConfig, BreachAction, SafetyConfig
from gcs.safety.commands import Command, OperatorMode
from gcs.safety.errors import SafetyInputError, SafetySetupError
from gcs.safety.events import (
    GeofenceBreach,
    OperatorAction,
    SafetyIntervention,
    as_vector3,
)
from gcs.safety.geofence import Geofence
from gcs.safety.inputs import clean_inputs
from gcs.safety.limits import limit_acceleration, limit_speed
from gcs.safety.snapshot import SwarmSnapshot, frozen_array
from gcs.safety.supervisor import INTERVENTION_TOLERANCE_MPS
from gcs.safety.vehicle_rules import VehicleRules

from .downdraft import Column, DowndraftFilter
from .separation import SeparationMonitor
from .state import RULES, SupervisorState

log = logging.getLogger(__name__)

_RULE_REASONS = {
    "speed_limit": "speed clipped to max_speed_mps",
    "accel_limit": "change clipped to max_accel_mps2",
    "geofence": "setpoint kept inside the geofence",
    "downdraft": "setpoint kept out of the downdraft columns",
}


@dataclass(frozen=True)
class Decision:
    """One tick's result. ``commands`` holds :class:`Command` values, ``(N,)`` int8."""

    setpoints_mps: np.ndarray  # (N, 3); zero for every vehicle not commanded FLY
    commands: np.ndarray  # (N,)
    events: tuple[Event, ...]
    state: SupervisorState

    def command_of(self, index: int) -> Command:
        return Command(int(self.commands[index]))


def _positive_finite(value: float, name: str) -> float:
    number = float(value)
    if not (np.isfinite(number) and number > 0.0):
        raise SafetySetupError(f"{name} must be a positive finite number, got {value!r}")
    return number


class Supervisor:
    """Filters the swarm's desired velocities into safe setpoints and commands.

    ``period_s`` is the mission loop's period (the prediction horizon and the
    time base of the acceleration limit); ``separation_m`` the separation
    distance of the monitor (``MissionConfig.separation_m``). Keyword
    arguments tune behaviour the settings do not cover: ``escape_speed_mps``
    (sideways speed out of a downdraft column, default
    ``return_speed_mps``), ``separation_hysteresis_m`` (how much farther than
    ``separation_m`` a close pair must get before it can warn again),
    ``max_fixup_rounds`` and ``projection_iterations`` (effort of the
    downdraft constraint solver before it falls back to stopping vehicles).
    """

    def __init__(
        self,
        safety: SafetyConfig,
        arena: ArenaConfig,
        period_s: float,
        separation_m: float,
        *,
        escape_speed_mps: float | None = None,
        separation_hysteresis_m: float = 0.02,
        max_fixup_rounds: int = 8,
        projection_iterations: int = 4,
    ) -> None:
        self.safety = safety
        self.arena = arena
        self.period_s = _positive_finite(period_s, "period_s")
        self.separation_m = _positive_finite(separation_m, "separation_m")
        if not separation_hysteresis_m >= 0.0:
            raise SafetySetupError(f"separation_hysteresis_m must be >= 0, got {separation_hysteresis_m!r}")
        if int(max_fixup_rounds) < 1 or int(projection_iterations) < 0:
            raise SafetySetupError("max_fixup_rounds must be >= 1 and projection_iterations >= 0")
        self.fence = Geofence.from_config(arena, safety)
        self.return_speed_mps = min(safety.return_speed_mps, safety.max_speed_mps)
        escape = safety.return_speed_mps if escape_speed_mps is None else _positive_finite(escape_speed_mps, "escape_speed_mps")
        self.escape_speed_mps = min(escape, safety.max_speed_mps)
        self.vehicle_rules = VehicleRules(safety)
        self.separation = SeparationMonitor(self.separation_m, float(separation_hysteresis_m))
        self.downdraft: DowndraftFilter | None = None
        if safety.downdraft.enabled:
            self.downdraft = DowndraftFilter(
                column=Column(safety.downdraft.radius_m, safety.downdraft.vertical_m),
                period_s=self.period_s,
                escape_speed_mps=self.escape_speed_mps,
                max_speed_mps=safety.max_speed_mps,
                max_rounds=int(max_fixup_rounds),
                projection_iterations=int(projection_iterations),
            )

    def initial_state(self, vehicle_count: int) -> SupervisorState:
        """The state before the first tick of a swarm of ``vehicle_count`` vehicles."""
        return SupervisorState.initial(vehicle_count)

    # ------------------------------------------------------------------ tick

    def filter(self, snapshot: SwarmSnapshot, desired_mps: np.ndarray, state: SupervisorState) -> Decision:
        """One tick: the safe setpoints and commands for ``desired_mps`` ``(N, 3)``."""
        count = state.vehicle_count
        if snapshot.vehicle_count != count:
            raise SafetyInputError(f"snapshot has {snapshot.vehicle_count} vehicles but the state was made for {count}")
        desired = frozen_array(desired_mps, "desired_mps", (count, 3))
        time_s, ids = snapshot.time_s, snapshot.vehicle_ids

        inputs = clean_inputs(snapshot, desired, state.last_positions_m, state.last_pose_time_s, state.malformed)
        events: list[Event] = list(inputs.events)
        positions = inputs.positions_m
        known = np.all(np.isfinite(positions), axis=1)
        airborne = snapshot.airborne

        # per-vehicle rules (pose brake / hold / land, lost link, battery, link quality): shared with gcs.safety
        verdict = self.vehicle_rules.update(snapshot, inputs.pose_age_s, state)
        events.extend(verdict.events)
        latched = verdict.latched_commands.copy()

        available = airborne & ~verdict.held & known & (latched == Command.FLY)
        braked = available & verdict.braked
        flyable = available & ~verdict.braked
        outside = flyable & self.fence.outside(positions)
        breached = np.where(flyable, outside, state.breached)
        action = self.safety.breach_action
        events.extend(self._breach_events(outside & ~state.breached, positions, ids, time_s))
        if action is BreachAction.LAND:
            latched = np.where(outside, np.maximum(latched, Command.LAND), latched).astype(np.int8)
        steered = flyable & ~(outside & (action is not BreachAction.RETURN))
        returning = steered & outside
        commands = np.maximum(np.where(steered | braked, Command.FLY, Command.HOLD), latched).astype(np.int8)

        stages = self._setpoint_stages(inputs.desired_mps, state.setpoints_mps, positions, known, inputs.velocities_mps, steered, returning)
        setpoints = np.where(steered[:, None], stages[-1], 0.0)
        counts = dict(state.intervention_counts)
        for rule, before, after in zip(RULES, stages[:-1], stages[1:], strict=True):
            changed = steered & np.any(np.abs(before - after) > INTERVENTION_TOLERANCE_MPS, axis=1)
            counts[rule] = counts.get(rule, 0) + int(changed.sum())
            events.extend(self._intervention_events(rule, changed, before, after, ids, time_s))

        separation = self.separation.update(positions, airborne, state.close_pairs, state.min_separation_m, ids, time_s)
        events.extend(separation.events)

        dropped = int(inputs.malformed.sum())
        if dropped:
            log.debug("dropped malformed input rows of %d vehicles at t=%.3f s", dropped, time_s)
        new_state = state.with_changes(
            setpoints_mps=setpoints,
            latched_commands=latched,
            close_pairs=separation.close_pairs,
            min_separation_m=separation.min_separation_m,
            breached=breached,
            **verdict.memory,
            last_pose_time_s=inputs.last_pose_time_s,
            last_positions_m=positions,
            intervention_counts=counts,
            malformed=inputs.malformed,
            dropped_inputs=state.dropped_inputs + dropped,
        )
        setpoints.flags.writeable = False
        commands.flags.writeable = False
        return Decision(setpoints, commands, tuple(events), new_state)

    def _setpoint_stages(
        self,
        desired: np.ndarray,
        previous: np.ndarray,
        positions: np.ndarray,
        known: np.ndarray,
        velocities: np.ndarray,
        steered: np.ndarray,
        returning: np.ndarray,
    ) -> list[np.ndarray]:
        """The setpoints after each rule: [request, speed, accel, geofence, downdraft]."""
        safety = self.safety
        requested = np.where(steered[:, None], desired, 0.0)
        speed_limited = limit_speed(requested, safety.max_speed_mps)
        accel_limited = limit_acceleration(speed_limited, previous, safety.max_accel_mps2, self.period_s)
        accel_limited = np.where(steered[:, None], accel_limited, 0.0)

        filled = np.where(known[:, None], positions, self.fence.centre_m)
        box_low, box_high = self.fence.velocity_bounds(filled, self.period_s)
        returned = self.fence.return_velocity(filled, self.return_speed_mps, self.period_s)
        fenced = np.clip(np.where(returning[:, None], returned, accel_limited), box_low, box_high)

        if self.downdraft is None:
            cleared = fenced
        else:
            cleared = self.downdraft.apply(fenced, positions, velocities, steered, box_low, box_high, self.fence.centre_m[:2])
        return [requested, speed_limited, accel_limited, fenced, cleared]

    def _breach_events(self, starting: np.ndarray, positions: np.ndarray, ids: tuple[str, ...], time_s: float) -> list[Event]:
        action = self.safety.breach_action
        return [
            GeofenceBreach(
                time_s,
                ids[index],
                f"outside the geofence {self.fence.low_m.tolist()}..{self.fence.high_m.tolist()} m: {action.value}",
                position_m=as_vector3(positions[index]),
                action=action,
            )
            for index in np.flatnonzero(starting).tolist()
        ]

    @staticmethod
    def _intervention_events(
        rule: str,
        changed: np.ndarray,
        before: np.ndarray,
        after: np.ndarray,
        ids: tuple[str, ...],
        time_s: float,
    ) -> list[Event]:
        return [
            SafetyIntervention(
                time_s,
                ids[index],
                _RULE_REASONS[rule],
                rule=rule,
                setpoint_before=as_vector3(before[index]),
                setpoint_after=as_vector3(after[index]),
            )
            for index in np.flatnonzero(changed).tolist()
        ]

    # ------------------------------------------------------- operator actions

    def land_all(self, state: SupervisorState, time_s: float, vehicle_ids: Iterable[str]) -> tuple[SupervisorState, tuple[Event, ...]]:
        """Land every vehicle now; latched until the end of the mission."""
        return self._operator(state, time_s, vehicle_ids, OperatorMode.LAND_ALL, "land_all", "operator: land all")

    def emergency_stop(
        self, state: SupervisorState, time_s: float, vehicle_ids: Iterable[str]
    ) -> tuple[SupervisorState, tuple[Event, ...]]:
        """Stop every vehicle's motors now; latched, overrides a landing."""
        return self._operator(state, time_s, vehicle_ids, OperatorMode.EMERGENCY_STOP, "emergency_stop", "operator: emergency stop")

    @staticmethod
    def _operator(
        state: SupervisorState,
        time_s: float,
        vehicle_ids: Iterable[str],
        mode: OperatorMode,
        action: str,
        reason: str,
    ) -> tuple[SupervisorState, tuple[Event, ...]]:
        ids = tuple(str(vehicle_id) for vehicle_id in vehicle_ids)
        if len(ids) != state.vehicle_count:
            raise SafetyInputError(f"{action}: got {len(ids)} vehicle ids for a state of {state.vehicle_count} vehicles")
        new_mode = OperatorMode(max(state.operator_mode, mode))
        if new_mode is not mode:
            reason = f"{reason} (emergency stop already latched)"
        latched = np.maximum(state.latched_commands, new_mode.command).astype(np.int8)
        new_state = state.with_changes(
            latched_commands=latched,
            operator_mode=new_mode,
            setpoints_mps=np.zeros_like(state.setpoints_mps),
        )
        event = OperatorAction(float(time_s), None, reason, action=action, vehicle_ids=ids)
        return new_state, (event,)

    # --------------------------------------------------------------- summary

    @staticmethod
    def summary(state: SupervisorState) -> Mapping[str, object]:
        """Run-summary figures of a state: interventions by rule, closest approach, drops."""
        return {
            "intervention_counts": dict(state.intervention_counts),
            "min_separation_m": state.min_separation_m if np.isfinite(state.min_separation_m) else None,
            "dropped_inputs": state.dropped_inputs,
            "operator_mode": state.operator_mode.name.lower(),
            "latched": {
                Command(value).name.lower(): int(np.sum(state.latched_commands == value)) for value in (Command.LAND, Command.STOP)
            },
        }
