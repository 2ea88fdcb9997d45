"""One vehicle's agent: what it has heard, its bests, and its setpoint for each tick (no I/O).

The agent process (:mod:`gcs.agent.process`) hands every received state
message to :meth:`AgentNode.receive` and every tick to :meth:`AgentNode.tick`,
which returns the state message to publish and the setpoint to send. The
arithmetic is :mod:`gcs.swarm.decentral` with one row (this agent) and one
column per other vehicle; the network injection (range, loss, partition, on
receipt; latency, on the mission clock) is :class:`gcs.swarm.network.NetworkModel`.

Local safety: the agent runs its own :class:`gcs.safety.Supervisor` over
what it knows of the swarm (itself at its pose estimate, every neighbour at
its last heard position and velocity), so the fence, the downdraft columns
and the separation guard hold even without the GCS. It takes its own row of
the decision; a LAND from those rules becomes a land request.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from gcs.agent.keys import state_key
from gcs.agent.messages import NO_STEP, AgentCommand, MessageError, SetpointMessage, StateMessage, decode
from gcs.config.models import MissionConfig
from gcs.safety import Command, Supervisor, SwarmSnapshot
from gcs.swarm.decentral import BestView, agent_velocities, gossip, heard_pairs
from gcs.swarm.network import NetworkModel, Staleness, message_draw, partitions_of

log = logging.getLogger(__name__)

LATENCY_TOLERANCE_S = 1e-9


def network_of(config: MissionConfig) -> NetworkModel:
    """The mission's network model (``algorithm.decentralised``)."""
    settings = config.algorithm.decentralised
    return NetworkModel(
        comm_radius_m=math.inf if settings.comm_radius_m is None else settings.comm_radius_m,
        loss=settings.loss,
        latency_s=settings.latency_ms / 1000.0,
        partitions=partitions_of(settings.partitions, [vehicle.id for vehicle in config.vehicles]),
        staleness_bound_s=settings.staleness_s,
    )


@dataclass
class ReceiveCounters:
    received: int = 0
    injected_drops: int = 0
    malformed: int = 0


class AgentNode:
    """Vehicle ``vehicle_id``'s agent for ``config``; ``seed`` seeds its losses and its algorithm draws."""

    def __init__(self, config: MissionConfig, vehicle_id: str, seed: int | None = None) -> None:
        self.config = config
        self.vehicle_ids = tuple(vehicle.id for vehicle in config.vehicles)
        if vehicle_id not in self.vehicle_ids:
            raise ValueError(f"vehicle {vehicle_id!r} is not in the mission ({', '.join(self.vehicle_ids)})")
        self.index = self.vehicle_ids.index(vehicle_id)
        self.vehicle_id = vehicle_id
        count = len(self.vehicle_ids)
        self.network = network_of(config)
        self.params = config.params
        self.seed = config.seed if seed is None else seed
        self.rng = np.random.default_rng([self.seed, self.index])
        self.supervisor = Supervisor(config.safety, config.arena, config.period_s, config.separation_m)
        self._supervisor_state = self.supervisor.initial_state(count)
        self.counters = ReceiveCounters()
        self._pending: list[StateMessage] = []
        self._known_position = np.full((count, 3), np.nan)
        self._known_velocity = np.zeros((count, 3))
        self._heard_time = np.full(count, -np.inf)
        self.latest_step = np.full(count, -1, dtype=np.int64)  # the newest step received from each agent (kept or not)
        self._goal_epoch = -1
        self._position = np.zeros(3)
        self.personal_fitness = -np.inf
        self.personal_best_m = np.zeros(3)
        self.view = BestView(np.array([-np.inf]), np.zeros((1, 3)))
        self.last_staleness = Staleness(0.0, 0.0, 0, 0)

    # -- receiving ---------------------------------------------------------------

    def receive(self, payload: bytes, key: str | None = None) -> None:
        """One payload from a neighbour's state key: kept for its delivery time, or counted and dropped.

        ``key``: the key it came on; a state that claims another vehicle's index than its key's is malformed.
        """
        try:
            message = decode(payload)
        except MessageError as error:
            self.counters.malformed += 1
            log.debug("%s: malformed state message dropped: %s", self.vehicle_id, error)
            return
        if not isinstance(message, StateMessage) or not 0 <= message.vehicle_index < len(self.vehicle_ids):
            self.counters.malformed += 1
            return
        if key is not None and key != state_key(self.vehicle_ids[message.vehicle_index]):
            self.counters.malformed += 1
            return
        if message.vehicle_index == self.index:
            return
        self.counters.received += 1
        sender = message.vehicle_index
        self.latest_step[sender] = max(int(self.latest_step[sender]), message.step)
        distance_m = float(np.linalg.norm(message.position_m - self._position))
        draw = message_draw(self.seed, self.index, sender, message.step)
        if not self.network.keep(draw, sender, self.index, distance_m):
            self.counters.injected_drops += 1
            return
        self._pending.append(message)

    def has_states_of(self, step: int, senders: list[int]) -> bool:
        """Whether the state messages of ``step`` from every agent of ``senders`` (but this one) have arrived."""
        if step == NO_STEP:
            return True
        others = [sender for sender in senders if sender != self.index and 0 <= sender < len(self.vehicle_ids)]
        return bool(np.all(self.latest_step[others] >= step))

    def _deliver(self, step: int, now_s: float) -> list[StateMessage]:
        """The pending messages of steps before ``step`` whose latency has passed at ``now_s`` (the rest wait).

        A neighbour's message of this same step waits for the next: whether it
        is here yet depends on who stepped first, and the agents must not.
        """
        due_s = now_s + LATENCY_TOLERANCE_S - self.network.latency_s
        is_due = [message.time_s <= due_s and message.step < step for message in self._pending]
        due = [message for message, ok in zip(self._pending, is_due, strict=True) if ok]
        self._pending = [message for message, ok in zip(self._pending, is_due, strict=True) if not ok]
        return due

    # -- one tick ------------------------------------------------------------------

    def tick(
        self, step: int, time_s: float, goal_epoch: int, position_m: np.ndarray, velocity_mps: np.ndarray, fitness: float
    ) -> tuple[StateMessage, SetpointMessage]:
        """Step ``step``: update the bests, take in what is due, gossip, steer, apply the local rules."""
        position = np.asarray(position_m, dtype=float)
        self._position = position
        if goal_epoch != self._goal_epoch:  # a new goal, or the current one moved: the old bests mean nothing
            self._goal_epoch = goal_epoch
            self.personal_fitness, self.personal_best_m = -np.inf, position.copy()
            self.view = BestView(np.array([-np.inf]), position[None].copy())
        if math.isfinite(fitness) and fitness > self.personal_fitness:
            self.personal_fitness, self.personal_best_m = float(fitness), position.copy()
        due = self._deliver(step, time_s)
        for message in due:  # the few messages of one tick; the arithmetic below is vectorised
            k = message.vehicle_index
            if message.time_s >= self._heard_time[k]:
                self._known_position[k], self._known_velocity[k], self._heard_time[k] = (
                    message.position_m,
                    message.velocity_mps,
                    message.time_s,
                )
        same_goal = [message for message in due if message.goal_epoch == goal_epoch]
        self.view = gossip(
            self.view,
            np.array([self.personal_fitness]),
            self.personal_best_m[None],
            np.array([[message.best_fitness for message in same_goal]]).reshape(1, -1),
            np.array([message.best_position_m for message in same_goal]).reshape(1, -1, 3),
            np.ones((1, len(same_goal)), dtype=bool),
        )
        others = np.flatnonzero(np.arange(len(self.vehicle_ids)) != self.index)
        age_s = time_s - self._heard_time[others]
        known = np.isfinite(self._heard_time[others])
        self.last_staleness = Staleness.of(age_s, known, self.network.staleness_bound_s)
        usable = known & (age_s <= self.network.staleness_bound_s)
        pairs = heard_pairs(
            position[None], self._known_position[others][None], usable[None], np.array([self.index]), others,
            self.params.safety_distance_m,
        )  # fmt: skip
        desired = agent_velocities(
            self.config.algorithm.name, np.asarray(velocity_mps, dtype=float)[None], position[None], self.personal_best_m[None],
            self.view, pairs, self.params, self.rng,
        )[0]  # fmt: skip
        setpoint, command = self._local_rules(time_s, position, np.asarray(velocity_mps, dtype=float), desired)
        state = StateMessage(
            self.index, step, time_s, goal_epoch, position, setpoint, self.personal_best_m, self.personal_fitness,
            self.view.position_m[0], float(self.view.fitness[0]),
        )  # fmt: skip
        reply = SetpointMessage(
            self.index, step, command, setpoint, int(usable.sum()), self.last_staleness.dropped, self.last_staleness.max_s,
            self.counters.received, self.counters.injected_drops, self.counters.malformed,
        )  # fmt: skip
        return state, reply

    def _local_rules(
        self, time_s: float, position: np.ndarray, velocity: np.ndarray, desired: np.ndarray
    ) -> tuple[np.ndarray, AgentCommand]:
        """The supervisor's fence, downdraft and separation rules over what this agent knows; its own row.

        Every neighbour ever heard is in the snapshot at its last heard position, with the age of that message:
        the supervisor's own pose rules then hold an old one in place, and it stays an obstacle.
        """
        count = len(self.vehicle_ids)
        positions = self._known_position.copy()  # NaN for a neighbour never heard: no obstacle
        positions[self.index] = position
        velocities = self._known_velocity.copy()
        velocities[self.index] = velocity
        heard = np.isfinite(self._heard_time)
        heard[self.index] = True
        age = np.where(heard, np.maximum(time_s - self._heard_time, 0.0), np.inf)
        age[self.index] = 0.0
        desired_all = velocities.copy()
        desired_all[self.index] = desired
        snapshot = SwarmSnapshot(
            time_s=time_s,
            vehicle_ids=self.vehicle_ids,
            positions_m=positions,
            velocities_mps=velocities,
            pose_age_s=age,
            link_ok=np.ones(count, dtype=bool),
            airborne=heard,
        )
        decision = self.supervisor.filter(snapshot, desired_all, self._supervisor_state)
        self._supervisor_state = decision.state
        command = AgentCommand.LAND if decision.commands[self.index] >= Command.LAND else AgentCommand.FLY
        return np.array(decision.setpoints_mps[self.index]), command
