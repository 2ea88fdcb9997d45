"""A model of the agents' radio network: range, loss, latency and partitions.

Pure and vectorised, with an explicit ``numpy.random.Generator``: the same
rules decide, for the whole batch of simulated runs at once, who hears whom
at each step (:meth:`NetworkModel.reception`), and, in one agent's process,
whether one received message is kept (:meth:`NetworkModel.keep`, with a draw
of its own per message, :func:`message_draw`, so that the arrival order of
messages changes nothing).

- ``comm_radius_m``: a message reaches only receivers within this distance of
  its sender (at the time it was sent); ``inf`` reaches every agent.
- ``loss``: each message on each link is lost independently with this
  probability.
- ``latency_s``: a message sent at time ``t`` is usable from ``t + latency_s``
  on (on the mission's clock). In the lockstep of a mission (one message per
  agent per step of ``dt_s``) that is a delay of ``ceil(latency_s / dt_s)``
  steps (:meth:`NetworkModel.delay_steps`).
- ``partitions``: groups of agents (vehicle indices) that cannot hear each
  other; agents in no group form one more group together.
- ``staleness_bound_s``: a neighbour's data older than this is dropped (not
  used for the force field), and the staleness of what is used is reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from sim.kernel.neighbours import squared_norm

LATENCY_TOLERANCE_S = 1e-9
"""A latency this close to a whole number of steps counts as that number (no extra step from rounding)."""


class NetworkSetupError(ValueError):
    """Settings of the network model that make no sense (a loss outside [0, 1], a negative latency, ...)."""


@dataclass(frozen=True)
class NetworkModel:
    """Who hears whom; see the module docstring for each setting."""

    comm_radius_m: float = math.inf
    loss: float = 0.0
    latency_s: float = 0.0
    partitions: tuple[tuple[int, ...], ...] = field(default=())
    staleness_bound_s: float = 1.0

    def __post_init__(self) -> None:
        if not self.comm_radius_m > 0.0:
            raise NetworkSetupError(f"comm_radius_m must be > 0, got {self.comm_radius_m!r}")
        if not 0.0 <= self.loss <= 1.0:
            raise NetworkSetupError(f"loss must be a probability in [0, 1], got {self.loss!r}")
        if not (math.isfinite(self.latency_s) and self.latency_s >= 0.0):
            raise NetworkSetupError(f"latency_s must be finite and >= 0, got {self.latency_s!r}")
        if not self.staleness_bound_s > 0.0:
            raise NetworkSetupError(f"staleness_bound_s must be > 0, got {self.staleness_bound_s!r}")
        members = [index for group in self.partitions for index in group]
        if len(set(members)) != len(members):
            raise NetworkSetupError(f"partitions: an agent is in more than one group: {list(self.partitions)}")
        if any(index < 0 for index in members):
            raise NetworkSetupError(f"partitions: agent indices must be >= 0, got {list(self.partitions)}")

    def delay_steps(self, dt_s: float) -> int:
        """The steps of ``dt_s`` a message waits before it is usable (0: the step it was sent)."""
        return max(0, math.ceil(self.latency_s / dt_s - LATENCY_TOLERANCE_S))

    def groups(self, agents: int) -> np.ndarray:
        """The partition of each of ``agents`` agents ``(agents,)``: its group's number, or one more for the unlisted."""
        group = np.full(agents, len(self.partitions), dtype=np.intp)
        for number, members in enumerate(self.partitions):
            inside = [index for index in members if index < agents]
            group[inside] = number
        return group

    def same_partition(self, agents: int) -> np.ndarray:
        """``(agents, agents)``: True where the two agents may hear each other at all."""
        group = self.groups(agents)
        return group[:, None] == group[None, :]

    def reception(self, rng: np.random.Generator, sender_position_m: np.ndarray, receiver_position_m: np.ndarray) -> np.ndarray:
        """Who hears whom for one round of messages: ``(..., N, N)``, ``[..., i, k]`` True when i hears k.

        ``sender_position_m`` and ``receiver_position_m`` ``(..., N, 3)``: where
        each agent was when the message was sent (for the range). No agent
        hears itself.
        """
        sender = np.asarray(sender_position_m, dtype=float)
        receiver = np.asarray(receiver_position_m, dtype=float)
        agents = sender.shape[-2]
        offset = receiver[..., :, None, :] - sender[..., None, :, :]
        heard = squared_norm(offset) <= self.comm_radius_m**2
        heard &= self.same_partition(agents) & ~np.eye(agents, dtype=bool)
        if self.loss > 0.0:
            heard &= rng.random(heard.shape) >= self.loss
        return heard

    def keep(self, draw: float, sender: int, receiver: int, distance_m: float) -> bool:
        """One received message: within range, same partition and not lost (``draw`` uniform on [0, 1): lost below ``loss``)."""
        if distance_m > self.comm_radius_m:
            return False
        group = self.groups(max(sender, receiver) + 1)
        if group[sender] != group[receiver]:
            return False
        return not (self.loss > 0.0 and draw < self.loss)


def message_draw(seed: int, receiver: int, sender: int, step: int) -> float:
    """The loss draw of one message, from its own seeded stream: the same whatever order messages arrive in."""
    return float(np.random.default_rng([seed, receiver, sender, step]).random())


@dataclass(frozen=True)
class Staleness:
    """The age of the neighbour data an agent used, and how much it dropped as too old."""

    max_s: float
    mean_s: float
    used: int
    dropped: int

    @classmethod
    def of(cls, age_s: np.ndarray, known: np.ndarray, bound_s: float) -> Staleness:
        """From ages ``age_s`` of known entries ``known`` (any shape); entries older than ``bound_s`` count as dropped."""
        used = known & (age_s <= bound_s)
        ages = np.asarray(age_s)[used]
        return cls(
            max_s=float(ages.max()) if ages.size else 0.0,
            mean_s=float(ages.mean()) if ages.size else 0.0,
            used=int(used.sum()),
            dropped=int((known & ~used).sum()),
        )


def partitions_of(groups: Sequence[Sequence[str]], vehicle_ids: Sequence[str]) -> tuple[tuple[int, ...], ...]:
    """Partitions named by vehicle id, as vehicle indices (ids must be among ``vehicle_ids``)."""
    index = {vehicle_id: number for number, vehicle_id in enumerate(vehicle_ids)}
    unknown = [vehicle_id for group in groups for vehicle_id in group if vehicle_id not in index]
    if unknown:
        raise NetworkSetupError(f"partitions: unknown vehicle ids {unknown} (vehicles: {list(vehicle_ids)})")
    return tuple(tuple(index[vehicle_id] for vehicle_id in group) for group in groups)
