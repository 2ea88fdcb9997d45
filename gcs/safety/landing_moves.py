"""Supervised sideways moves to a landing spot, while the swarm's landing is latched.

Once the landing has begun every vehicle's command is latched at ``LAND``
(:meth:`Supervisor.land_all`), so :meth:`Supervisor.filter` would steer
none of them. A vehicle whose landing spot is not below it
(:mod:`gcs.safety.landing_spots`) first flies there at its height, and
those setpoints must pass the same rules as any other: :func:`filter_moves`
runs :meth:`Supervisor.filter` with the landing latch lifted for the moving
vehicles alone, so the per-vehicle rules, limits, separation guard,
geofence, obstacle and downdraft rules and the separation monitor all apply;
every other vehicle keeps its latch (not steered, an obstacle to the movers).

Afterwards the latch is back on every vehicle: the returned state's
``latched_commands`` are never lower than the ones given, the operator's
mode and holds are the ones given. A mover that a rule does not let fly this
tick (a stale pose, a battery alarm, a lost link, an emergency stop) gets
that rule's command instead of ``FLY``; the mission then lands it where it is.
A latched ``STOP`` is never lifted.
"""

from __future__ import annotations

import numpy as np

from gcs.safety.commands import Command
from gcs.safety.snapshot import SwarmSnapshot, frozen_array
from gcs.safety.state import SupervisorState
from gcs.safety.supervisor import Decision, Supervisor


def filter_moves(
    supervisor: Supervisor, snapshot: SwarmSnapshot, desired_mps: np.ndarray, state: SupervisorState, moving: np.ndarray
) -> Decision:
    """One tick of the moves: ``desired_mps`` ``(N, 3)`` of the ``moving`` ``(N,)`` vehicles, filtered.

    Commands: ``FLY`` for a mover the rules let fly (send its setpoint), the
    rules' command for a mover they stop, the latched one for the others.
    """
    count = state.vehicle_count
    movers = frozen_array(moving, "moving", (count,), bool) & (state.latched_commands <= Command.LAND)
    desired = np.where(movers[:, None], frozen_array(desired_mps, "desired_mps", (count, 3)), 0.0)
    held = state.held_by_operator & ~movers
    lifted = state.with_changes(
        latched_commands=np.where(movers, Command.FLY, state.latched_commands).astype(np.int8),
        operator_held=held,
        search_paused=False,
    )
    decision = supervisor.filter(snapshot, desired, lifted)
    latched = np.maximum(decision.state.latched_commands, state.latched_commands).astype(np.int8)
    commands = np.where(movers, decision.commands, np.maximum(decision.commands, latched)).astype(np.int8)
    commands.flags.writeable = False
    restored = decision.state.with_changes(
        latched_commands=latched,
        operator_held=state.operator_held,
        search_paused=state.search_paused,
        operator_mode=state.operator_mode,
    )
    return Decision(decision.setpoints_mps, commands, decision.events, restored)
