"""The safety supervisor: every setpoint to every vehicle passes through it.

Pure and vectorised: a snapshot, the algorithm's desired velocities, the
previous :class:`SupervisorState` and the settings go in; filtered setpoints,
per-vehicle :class:`Command` values, typed events and the new state come out.
No I/O, no clock (time comes in the snapshot), no loops over vehicles or
pairs in the arithmetic.

Order of the rules in :meth:`Supervisor.filter`, and why:

0. Input hygiene (:mod:`gcs.safety.inputs`): malformed numbers are dropped
   first so no rule ever computes on them.
1. Per-vehicle rules and latches (:mod:`gcs.safety.vehicle_rules`, operator
   actions): decide *which* vehicles may be steered before steering any.
   Pose health (:mod:`gcs.safety.health`): a pose older than
   ``pose_brake_s`` brakes the vehicle (zero setpoint, command FLY), older
   than ``pose_timeout_s`` holds it, older than ``pose_loss_land_s`` lands
   it; no link: not steered. Battery (:mod:`gcs.safety.battery`): below
   ``low`` for ``low_for_s`` or below ``critical`` at once, the vehicle
   lands (latched) and the others fly on. Link quality
   (:mod:`gcs.safety.link`): degraded for ``degraded_for_s``, the vehicle is
   held or landed (``degraded_action``). A vehicle braked, held, landing or
   stopped, or outside the fence with ``breach_action`` HOLD / LAND, is not
   steered: its setpoint is zero, its command says what to do instead, and
   it stays an obstacle for the others at its last known position. Only
   airborne vehicles are steered.
2. Speed limit, then acceleration limit: shape the request into something a
   vehicle can track. Both are convex clips, so the acceleration step keeps
   the speed bound.
3. Separation guard (:mod:`gcs.safety.guard`, rule ``separation_guard``): no
   pair may close faster than it can still stop before ``d_min``, flying on
   for a response time ``T`` and then braking at ``A``:
   ``c <= c_max = sqrt(2 A (d - d_min - max(c, c_measured) T))``; pairs
   inside ``d_min`` are set to open the gap. It changes setpoints *after* the
   acceleration limit and may break it (safety before comfort: a vehicle that
   must brake harder than ``max_accel_mps2`` allows is braked), never the
   speed limit, and keeps every setpoint it changes inside the geofence box
   (it starts from the setpoints as the geofence clips them, so the geofence
   rule after it undoes nothing).
   Vehicles flying back into the fence are obstacles to it (their return
   velocity is what they will fly).
4. Geofence: a vehicle outside flies back at ``return_speed_mps``
   (``breach_action`` RETURN); every setpoint is clipped per axis so the
   vehicle is still inside one period later.
4b. Obstacles (:mod:`gcs.safety.obstacles`, rule ``obstacle``, only with
   obstacles in the mission): no setpoint closes the gap to an obstacle's
   exclusion zone (the obstacle grown by the vehicle's radius plus
   ``safety.obstacle_margin_m``) faster than the vehicle can still brake
   before it; a vehicle inside a zone is sent out through its nearest face
   at ``return_speed_mps`` (event ``ObstacleIntrusion``). The rule is a
   per-axis velocity box intersected with the geofence's, so the guard
   before it and the downdraft filter after it, which keep their setpoints
   inside that box, keep them out of the obstacles too.
5. Downdraft exclusion (:mod:`gcs.safety.downdraft`), which re-enforces the
   geofence box with every change it makes. The hard constraints come last
   because nothing after them may undo them; they may break the acceleration
   limit (safety before smoothness) but never the speed limit. The downdraft
   filter may change a guarded setpoint of a vehicle near a column (to escape
   or avoid one); elsewhere the guard's output is final.
6. Separation monitor: watches positions and reports; it changes nothing.

Pairwise work: once per tick the supervisor finds the *near pairs*, every pair
of known positions within the largest of the separation monitor's reach
(``separation_m`` plus hysteresis), the guard's reach (``d_min`` plus what a
pair closing at twice the speed bound covers in the response time and while
braking) and, when the downdraft rule runs, the downdraft filter's near
radius (the column's diagonal plus both vehicles' largest motion in one
period), with :func:`gcs.safety.pairs.pairs_within`. Every rule reads its
pairs from that list (the guard searches again around vehicles much faster
than the speed bound, the downdraft filter around the predictions of such
obstacles, if any). Each rule's module says why no pair it cares
about can be missing. No ``(N, N)`` array is built, so a tick costs about
``O(N log N + pairs)``.

Commands combine by severity (``FLY < HOLD < LAND < STOP``): a latched LAND
or STOP is never weakened. Vehicles on the ground get ``HOLD`` (stay put);
the mission loop sends nothing to vehicles that are not airborne.

Takeoff and landing, flown by the vehicles' own controllers, go through
:meth:`Supervisor.watch` instead: the same input hygiene, per-vehicle rules,
geofence (HOLD or LAND), a downdraft-column check (:mod:`gcs.safety.columns`:
the vehicle above another's column is held) and the separation monitor, with
commands and events but no setpoints. Which vehicles climb or descend together
is planned by :func:`gcs.safety.waves.plan_waves`.

Operator actions (:meth:`Supervisor.land_all`, :meth:`Supervisor.emergency_stop`)
act at once on the state, latch, and override everything; after one, the
state's ``latched_commands`` hold the command to send every vehicle right away.
The per-vehicle ones: :meth:`Supervisor.land_vehicle` latches one vehicle's
landing (the others fly on); :meth:`Supervisor.hold_vehicle` holds one in
place (command HOLD, zero setpoint, still an obstacle to the others) until it
is resumed; :meth:`Supervisor.pause_search` holds the whole swarm. A hold never
weakens a latched landing.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from drivers.events import Event
from gcs.config.models import ArenaConfig, BreachAction, SafetyConfig
from gcs.obstacles import ObstacleSet
from gcs.safety.columns import ColumnConflicts, column_conflicts
from gcs.safety.commands import Command, OperatorMode
from gcs.safety.downdraft import Column, DowndraftFilter
from gcs.safety.errors import SafetyInputError, SafetySetupError
from gcs.safety.events import (
    ColumnConflict,
    GeofenceBreach,
    ObstacleIntrusion,
    OperatorAction,
    PoseStale,
    SafetyIntervention,
    as_vector3,
)
from gcs.safety.geofence import Geofence
from gcs.safety.guard import SeparationGuard
from gcs.safety.inputs import clean_inputs
from gcs.safety.limits import limit_acceleration, limit_speed
from gcs.safety.obstacles import ObstacleBounds, ObstacleExclusion
from gcs.safety.pairs import Pairs, pairs_within
from gcs.safety.rules import RULES, Rule
from gcs.safety.separation import SeparationMonitor
from gcs.safety.snapshot import SwarmSnapshot, frozen_array
from gcs.safety.state import SupervisorState
from gcs.safety.vehicle_rules import VehicleRules

log = logging.getLogger(__name__)

INTERVENTION_TOLERANCE_MPS = 1e-9
"""A rule counts as having changed a setpoint only when it moved it by more than this.
A setpoint the algorithm already clipped to the speed limit can come out one
rounding step (1e-16 m/s) longer or shorter depending on the machine's maths
library; counting those would make the summary differ between machines."""

GUARD_DISTANCE_FRACTION = 0.5
"""Default guard distance ``d_min`` as a fraction of ``separation_m``."""
GUARD_DECEL_FRACTION = 1.0
"""Default relative deceleration ``A`` of the guard as a fraction of ``max_accel_mps2``."""
GUARD_VEHICLE_RESPONSE_S = 0.2
"""How long a vehicle takes to follow a new velocity setpoint (the time constant of
a small multirotor's velocity loop); the guard's default response time ``T`` is
one supervisor period (the setpoint acts only after the next tick) plus this."""

_RULE_REASONS = {
    Rule.SPEED_LIMIT: "speed clipped to max_speed_mps",
    Rule.ACCEL_LIMIT: "change clipped to max_accel_mps2",
    Rule.SEPARATION_GUARD: "closing speed limited to what the pair can still brake",
    Rule.GEOFENCE: "setpoint kept inside the geofence",
    Rule.OBSTACLE: "setpoint kept out of the obstacles",
    Rule.DOWNDRAFT: "setpoint kept out of the downdraft columns",
}


@dataclass(frozen=True)
class SetpointStages:
    """A tick's setpoints after each rule (the request, then one per rule of :attr:`Supervisor.rules`) and its near pairs."""

    setpoints_mps: tuple[np.ndarray, ...]
    near_pairs: Pairs
    obstacle_bounds: ObstacleBounds | None = None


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

    The separation guard (:mod:`gcs.safety.guard`) runs unless
    ``separation_guard=False``: ``guard_distance_m`` is the distance it keeps
    pairs from closing below (``d_min``, default ``GUARD_DISTANCE_FRACTION *
    separation_m``), ``guard_decel_mps2`` the deceleration of a pair's
    distance it plans with (``A``, default ``GUARD_DECEL_FRACTION *
    max_accel_mps2``: two steered vehicles brake at half of it each),
    ``guard_response_s`` the time a setpoint takes to act (``T``, default
    ``period_s + GUARD_VEHICLE_RESPONSE_S``), ``guard_rounds`` the effort of its
    solver before it falls back to stopping vehicles. Pairs inside ``d_min``
    open at up to ``escape_speed_mps``.

    ``obstacles`` (:mod:`gcs.obstacles`, as in the mission file) are kept out
    of by each vehicle's radius (``vehicle_radii_m``, ``(N,)``; 0 when not
    given) plus ``safety.obstacle_margin_m``, with the guard's braking model
    (``max_accel_mps2``, one period plus ``GUARD_VEHICLE_RESPONSE_S``). With
    none (or an empty set) the ``obstacle`` rule does not run.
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
        separation_guard: bool | None = None,
        guard_distance_m: float | None = None,
        guard_decel_mps2: float | None = None,
        guard_response_s: float | None = None,
        guard_rounds: int = 8,
        obstacles: ObstacleSet | None = None,
        vehicle_radii_m: Sequence[float] | np.ndarray | None = None,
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
        if int(guard_rounds) < 1:
            raise SafetySetupError(f"guard_rounds must be >= 1, got {guard_rounds!r}")
        settings = safety.guard  # the mission file's values; the keyword arguments override them
        self.guard: SeparationGuard | None = None
        if settings.enabled if separation_guard is None else separation_guard:
            self.guard = self._separation_guard(
                settings.distance_m if guard_distance_m is None else guard_distance_m,
                settings.decel_mps2 if guard_decel_mps2 is None else guard_decel_mps2,
                settings.response_s if guard_response_s is None else guard_response_s,
                int(guard_rounds),
            )
        self.obstacles: ObstacleExclusion | None = None
        if obstacles is not None and len(obstacles):
            radii_m = np.zeros(1) if vehicle_radii_m is None else np.asarray(vehicle_radii_m, dtype=float)
            self.obstacles = ObstacleExclusion(
                obstacles,
                radii_m + safety.obstacle_margin_m,
                self.period_s,
                brake_decel_mps2=safety.max_accel_mps2,
                response_s=self.period_s + GUARD_VEHICLE_RESPONSE_S,
                exit_speed_mps=self.return_speed_mps,
            )
        self.rules: tuple[Rule, ...] = tuple(
            rule
            for rule in RULES
            if (rule is not Rule.SEPARATION_GUARD or self.guard is not None) and (rule is not Rule.OBSTACLE or self.obstacles is not None)
        )
        self.vehicle_rules = VehicleRules(safety)
        if safety.pose_brake_s < self.period_s:
            log.warning(
                "safety.pose_brake_s %.3g s is shorter than the loop period %.3g s: vehicles will be braked between poses",
                safety.pose_brake_s,
                self.period_s,
            )
        self.separation = SeparationMonitor(self.separation_m, float(separation_hysteresis_m))
        self.downdraft: DowndraftFilter | None = None
        self.column: Column | None = Column(safety.downdraft.radius_m, safety.downdraft.vertical_m) if safety.downdraft.enabled else None
        if self.column is not None:
            self.downdraft = DowndraftFilter(
                column=self.column,
                period_s=self.period_s,
                escape_speed_mps=self.escape_speed_mps,
                max_speed_mps=safety.max_speed_mps,
                max_rounds=int(max_fixup_rounds),
                projection_iterations=int(projection_iterations),
            )

    def _separation_guard(
        self,
        guard_distance_m: float | None,
        guard_decel_mps2: float | None,
        guard_response_s: float | None,
        rounds: int,
    ) -> SeparationGuard:
        """The guard with the given settings, the defaults where ``None``."""
        distance_m = GUARD_DISTANCE_FRACTION * self.separation_m if guard_distance_m is None else guard_distance_m
        decel_mps2 = GUARD_DECEL_FRACTION * self.safety.max_accel_mps2 if guard_decel_mps2 is None else guard_decel_mps2
        response_s = self.period_s + GUARD_VEHICLE_RESPONSE_S if guard_response_s is None else guard_response_s
        return SeparationGuard(
            guard_distance_m=_positive_finite(distance_m, "guard_distance_m"),
            brake_decel_mps2=_positive_finite(decel_mps2, "guard_decel_mps2"),
            response_s=_positive_finite(response_s, "guard_response_s"),
            max_speed_mps=self.safety.max_speed_mps,
            opening_speed_mps=self.escape_speed_mps,
            max_rounds=rounds,
        )

    def initial_state(self, vehicle_count: int) -> SupervisorState:
        """The state before the first tick of a swarm of ``vehicle_count`` vehicles (counts for :attr:`rules`)."""
        if self.obstacles is not None and self.obstacles.clearance_m.size not in (1, vehicle_count):
            raise SafetySetupError(f"vehicle_radii_m has {self.obstacles.clearance_m.size} radii for {vehicle_count} vehicles")
        return SupervisorState.initial(vehicle_count, self.rules)

    # ------------------------------------------------------------------ tick

    def filter(
        self, snapshot: SwarmSnapshot, desired_mps: np.ndarray, state: SupervisorState, *, own_control: np.ndarray | None = None
    ) -> Decision:
        """One tick: the safe setpoints and commands for ``desired_mps`` ``(N, 3)``.

        ``own_control`` ``(N,)`` marks vehicles flown by their own controller
        this tick (a spare climbing into a search under way): every per-vehicle
        rule and latch applies to them, they are obstacles to the others with
        their measured velocity, but they are not steered and not fence-checked
        (as in :meth:`watch`, the climb starts below the floor): command FLY
        ("let the manoeuvre go on") unless a rule says otherwise, zero setpoint.
        """
        count = state.vehicle_count
        if snapshot.vehicle_count != count:
            raise SafetyInputError(f"snapshot has {snapshot.vehicle_count} vehicles but the state was made for {count}")
        desired = frozen_array(desired_mps, "desired_mps", (count, 3))
        manoeuvring = np.zeros(count, dtype=bool) if own_control is None else frozen_array(own_control, "own_control", (count,), bool)
        time_s, ids = snapshot.time_s, snapshot.vehicle_ids

        inputs = clean_inputs(snapshot, desired, state.last_positions_m, state.last_pose_time_s, state.malformed)
        events: list[Event] = list(inputs.events)
        positions = inputs.positions_m
        known = np.all(np.isfinite(positions), axis=1)
        airborne = snapshot.airborne

        verdict = self.vehicle_rules.update(snapshot, inputs.pose_age_s, state)
        events.extend(verdict.events)
        latched = verdict.latched_commands.copy()

        available = airborne & ~verdict.held & ~state.held_by_operator & known & (latched == Command.FLY)
        climbing = available & manoeuvring  # its own controller flies it: command FLY, nothing streamed
        available = available & ~manoeuvring
        braked = available & verdict.braked  # zero setpoint, command FLY
        flyable = available & ~verdict.braked
        outside = flyable & self.fence.outside(positions)
        breached = np.where(flyable, outside, state.breached)
        action = self.safety.breach_action
        events.extend(self._breach_events(outside & ~state.breached, positions, ids, time_s))
        if action is BreachAction.LAND:
            latched = np.where(outside, np.maximum(latched, Command.LAND), latched).astype(np.int8)
        steered = flyable & ~(outside & (action is not BreachAction.RETURN))
        returning = steered & outside
        commands = np.maximum(np.where(steered | braked | climbing, Command.FLY, Command.HOLD), latched).astype(np.int8)

        stages = self._setpoint_stages(inputs.desired_mps, state.setpoints_mps, positions, known, inputs.velocities_mps, steered, returning)
        setpoints = np.where(steered[:, None], stages.setpoints_mps[-1], 0.0)
        counts = dict(state.intervention_counts)
        for rule, before, after in zip(self.rules, stages.setpoints_mps[:-1], stages.setpoints_mps[1:], strict=True):
            changed = steered & np.any(np.abs(before - after) > INTERVENTION_TOLERANCE_MPS, axis=1)
            counts[rule] = counts.get(rule, 0) + int(changed.sum())
            events.extend(self._intervention_events(rule, changed, before, after, ids, time_s))

        obstacle_inside = np.zeros(count, dtype=bool)
        if stages.obstacle_bounds is not None:
            obstacle_inside = steered & stages.obstacle_bounds.inside
            events.extend(self._intrusion_events(obstacle_inside & ~state.obstacle_inside, positions, stages.obstacle_bounds, ids, time_s))

        separation = self.separation.update(positions, airborne, stages.near_pairs, state.close_pairs, state.min_separation_m, ids, time_s)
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
            last_pose_time_s=inputs.last_pose_time_s,
            last_positions_m=positions,
            intervention_counts=counts,
            malformed=inputs.malformed,
            dropped_inputs=state.dropped_inputs + dropped,
            column_held=np.zeros(count, dtype=bool),
            obstacle_inside=obstacle_inside,
            **verdict.memory,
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
    ) -> SetpointStages:
        """The setpoints after each rule, and the tick's near pairs."""
        safety = self.safety
        requested = np.where(steered[:, None], desired, 0.0)
        speed_limited = limit_speed(requested, safety.max_speed_mps)
        accel_limited = limit_acceleration(speed_limited, previous, safety.max_accel_mps2, self.period_s)
        accel_limited = np.where(steered[:, None], accel_limited, 0.0)

        filled = np.where(known[:, None], positions, self.fence.centre_m)
        fence_low, fence_high = box_low, box_high = self.fence.velocity_bounds(filled, self.period_s)
        obstacle_bounds = None
        if self.obstacles is not None:
            obstacle_bounds = self.obstacles.bounds(positions)
            box_low, box_high = np.maximum(box_low, obstacle_bounds.low_mps), np.minimum(box_high, obstacle_bounds.high_mps)
        returned = np.clip(self.fence.return_velocity(filled, self.return_speed_mps, self.period_s), box_low, box_high)
        adjustable = steered & ~returning  # the fence decides the setpoints of returning vehicles
        obstacle_v = np.where(returning[:, None], returned, velocities)

        radius_m = self.separation.reach_m
        if self.guard is not None and adjustable.any():
            radius_m = max(radius_m, self.guard.near_radius_m(accel_limited, positions, obstacle_v, velocities, adjustable))
        if self.downdraft is not None and steered.any():
            # no setpoint after the guard is faster than these (the guard and the box clip never lengthen one past the speed bound)
            radius_m = max(
                radius_m,
                self.downdraft.near_radius_m(np.where(returning[:, None], returned, accel_limited), positions, velocities, steered),
            )
        near = pairs_within(positions, radius_m)

        stages = [requested, speed_limited, accel_limited]
        if self.guard is not None:
            guard_pairs = self.guard.candidate_pairs(accel_limited, positions, obstacle_v, velocities, adjustable, near)
            stages.append(self.guard.apply(accel_limited, obstacle_v, adjustable, box_low, box_high, guard_pairs))
        fenced = np.clip(np.where(returning[:, None], returned, stages[-1]), fence_low, fence_high)
        stages.append(fenced)
        if obstacle_bounds is not None:
            fenced = np.clip(np.where(obstacle_bounds.inside[:, None], obstacle_bounds.exit_mps, fenced), box_low, box_high)
            stages.append(fenced)
        if self.downdraft is not None:
            stages.append(self.downdraft.apply(fenced, positions, velocities, steered, box_low, box_high, self.fence.centre_m[:2], near))
        else:
            stages.append(fenced)
        return SetpointStages(tuple(stages), near, obstacle_bounds)

    def _breach_events(
        self,
        starting: np.ndarray,
        positions: np.ndarray,
        ids: tuple[str, ...],
        time_s: float,
        action: BreachAction | None = None,
    ) -> list[Event]:
        action = self.safety.breach_action if action is None else action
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

    def _intrusion_events(
        self,
        starting: np.ndarray,
        positions: np.ndarray,
        bounds: ObstacleBounds,
        ids: tuple[str, ...],
        time_s: float,
        reason: str = "{depth:.2f} m inside the exclusion zone of {obstacle}: flying out",
    ) -> list[Event]:
        assert self.obstacles is not None  # only called with obstacles
        names = self.obstacles.obstacles.names
        return [
            ObstacleIntrusion(
                time_s,
                ids[index],
                reason.format(depth=depth, obstacle=names[deepest]),
                position_m=as_vector3(positions[index]),
                obstacle=names[deepest],
                depth_m=depth,
            )
            for index, deepest, depth in zip(
                np.flatnonzero(starting).tolist(),
                bounds.deepest[starting].tolist(),
                bounds.depth_m[starting].tolist(),
                strict=True,
            )
        ]

    @staticmethod
    def _intervention_events(
        rule: Rule,
        changed: np.ndarray,
        before: np.ndarray,
        after: np.ndarray,
        ids: tuple[str, ...],
        time_s: float,
    ) -> list[Event]:
        indices = np.flatnonzero(changed)
        befores, afters = before[indices].tolist(), after[indices].tolist()
        reason = _RULE_REASONS[rule]
        return [
            SafetyIntervention(
                time_s,
                ids[index],
                reason,
                rule=rule,
                setpoint_before=(setpoint_before[0], setpoint_before[1], setpoint_before[2]),
                setpoint_after=(setpoint_after[0], setpoint_after[1], setpoint_after[2]),
            )
            for index, setpoint_before, setpoint_after in zip(indices.tolist(), befores, afters, strict=True)
        ]

    # ------------------------------------------------- takeoff and landing

    def watch(self, snapshot: SwarmSnapshot, state: SupervisorState) -> Decision:
        """One tick of a phase the vehicles' own controllers fly (takeoff, landing).

        No setpoints are streamed then, so nothing is filtered: the rules
        that still apply decide each vehicle's command, ``FLY`` meaning "let
        its manoeuvre go on". In order: input hygiene; the per-vehicle rules
        (stale pose: HOLD, then LAND; lost link; battery; link quality; the
        pose brake has nothing to brake: no event, and the first
        :meth:`filter` tick brakes a pose still too old); the geofence
        without its floor, which every vehicle passes on its way up or down
        (outside the walls or above the ceiling: ``breach_action`` HOLD or
        LAND, RETURN becoming HOLD since no return setpoint can be sent);
        downdraft columns
        (:mod:`gcs.safety.columns`: the vehicle *above* another one's column
        is held, event ``ColumnConflict`` when the hold starts); obstacles
        (a vehicle that would be inside an obstacle's exclusion zone one
        period on, at its measured velocity, is held: event
        ``ObstacleIntrusion`` when the hold starts); the separation monitor
        (events only). A latched command is never
        weakened. Setpoint interventions are not counted; the returned
        setpoints are zero, and so are the state's (the next
        :meth:`filter` starts from hovering).
        """
        count = state.vehicle_count
        if snapshot.vehicle_count != count:
            raise SafetyInputError(f"snapshot has {snapshot.vehicle_count} vehicles but the state was made for {count}")
        time_s, ids = snapshot.time_s, snapshot.vehicle_ids
        zeros = np.zeros((count, 3))
        inputs = clean_inputs(snapshot, zeros, state.last_positions_m, state.last_pose_time_s, state.malformed)
        events: list[Event] = list(inputs.events)
        positions = inputs.positions_m
        known = np.all(np.isfinite(positions), axis=1)
        airborne = snapshot.airborne

        verdict = self.vehicle_rules.update(snapshot, inputs.pose_age_s, state)
        # nothing is streamed, so nothing is braked: no brake event, and a brake still due starts with the next filter tick
        events.extend(event for event in verdict.events if not (isinstance(event, PoseStale) and event.action == "brake"))
        latched = verdict.latched_commands.copy()

        watched = airborne & ~verdict.held & ~state.held_by_operator & known & (latched == Command.FLY)
        outside = watched & self.fence.outside(positions, floor=False)  # they climb from and descend to the ground
        breached = np.where(watched, outside, state.breached)
        action = BreachAction.HOLD if self.safety.breach_action is BreachAction.RETURN else self.safety.breach_action
        events.extend(self._breach_events(outside & ~state.breached, positions, ids, time_s, action))
        if action is BreachAction.LAND:
            latched = np.where(outside, np.maximum(latched, Command.LAND), latched).astype(np.int8)

        radius_m = self.separation.reach_m if self.column is None else max(self.separation.reach_m, self.column.diagonal_m)
        near = pairs_within(positions, radius_m)
        column_held = np.zeros(count, dtype=bool)
        if self.column is not None:
            conflicts = column_conflicts(positions, near, self.column, watched & ~outside, airborne & known)
            column_held = conflicts.held(count)
            events.extend(self._column_events(conflicts, column_held & ~state.column_held, ids, time_s))
        obstacle_held = np.zeros(count, dtype=bool)
        if self.obstacles is not None:
            # a climb or descent that would be inside an obstacle's zone one period on stops: the vehicle holds
            ahead = np.where(known[:, None], positions + inputs.velocities_mps * self.period_s, self.fence.centre_m)
            bounds = self.obstacles.bounds(ahead)
            obstacle_held = watched & known & bounds.inside
            reason = "would be {depth:.2f} m inside the exclusion zone of {obstacle} one period on: holding"
            events.extend(self._intrusion_events(obstacle_held & ~state.obstacle_inside, positions, bounds, ids, time_s, reason))
        go_on = watched & ~outside & ~column_held & ~obstacle_held
        commands = np.maximum(np.where(go_on, Command.FLY, Command.HOLD), latched).astype(np.int8)

        separation = self.separation.update(positions, airborne, near, state.close_pairs, state.min_separation_m, ids, time_s)
        events.extend(separation.events)
        dropped = int(inputs.malformed.sum())
        new_state = state.with_changes(
            setpoints_mps=zeros,
            latched_commands=latched,
            close_pairs=separation.close_pairs,
            min_separation_m=separation.min_separation_m,
            breached=breached,
            last_pose_time_s=inputs.last_pose_time_s,
            last_positions_m=positions,
            malformed=inputs.malformed,
            dropped_inputs=state.dropped_inputs + dropped,
            column_held=column_held,
            obstacle_inside=obstacle_held,
            **{**verdict.memory, "pose_braked": np.zeros(count, dtype=bool)},
        )
        zeros.flags.writeable = False
        commands.flags.writeable = False
        return Decision(zeros, commands, tuple(events), new_state)

    @staticmethod
    def _column_events(conflicts: ColumnConflicts, starting: np.ndarray, ids: tuple[str, ...], time_s: float) -> list[Event]:
        uppers = np.flatnonzero(starting)
        lower, horizontal_m, height_m = conflicts.nearest(uppers)
        return [
            ColumnConflict(
                time_s,
                ids[upper],
                f"{ids[other]} is in the downdraft column {height:.2f} m below, {horizontal:.2f} m off its axis: holding until it is clear",
                other_id=ids[other],
                horizontal_m=horizontal,
                height_m=height,
            )
            for upper, other, horizontal, height in zip(
                uppers.tolist(), lower.tolist(), horizontal_m.tolist(), height_m.tolist(), strict=True
            )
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

    def land_vehicle(self, state: SupervisorState, time_s: float, index: int, vehicle_id: str) -> tuple[SupervisorState, tuple[Event, ...]]:
        """Land vehicle ``index`` now (latched); the others fly on."""
        latched = state.latched_commands.copy()
        latched[index] = max(int(latched[index]), int(Command.LAND))
        event = OperatorAction(float(time_s), vehicle_id, f"operator: land {vehicle_id}", action="land", vehicle_ids=(vehicle_id,))
        return state.with_changes(latched_commands=latched), (event,)

    def hold_vehicle(
        self, state: SupervisorState, time_s: float, index: int, vehicle_id: str, *, held: bool
    ) -> tuple[SupervisorState, tuple[Event, ...]]:
        """Hold vehicle ``index`` in place (``held``) or return it to the search."""
        operator_held = state.operator_held.copy()
        operator_held[index] = held
        action = "hold" if held else "resume"
        event = OperatorAction(float(time_s), vehicle_id, f"operator: {action} {vehicle_id}", action=action, vehicle_ids=(vehicle_id,))
        return state.with_changes(operator_held=operator_held), (event,)

    def pause_search(
        self, state: SupervisorState, time_s: float, vehicle_ids: Iterable[str], *, paused: bool
    ) -> tuple[SupervisorState, tuple[Event, ...]]:
        """Hold the whole swarm (``paused``) or let the search steer it again (the vehicles held one by one stay held)."""
        action = "pause_search" if paused else "resume_search"
        reason = "operator: search paused, the swarm holds" if paused else "operator: search resumed"
        event = OperatorAction(float(time_s), None, reason, action=action, vehicle_ids=tuple(vehicle_ids))
        return state.with_changes(search_paused=paused), (event,)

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
