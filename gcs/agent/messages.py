"""The agents' wire format: compact little-endian ``struct`` records with a version byte.

Three messages, each starting with ``(version, kind)`` bytes:

- :class:`TickMessage`, GCS -> one agent (``flysafe/agents/<id>/tick``): the
  step, the mission time, the goal epoch (which goal is searched for: it
  changes when a goal is found or the operator moves the current one), the
  vehicle's pose estimate,
  the velocity it was last sent, the fitness measured at its position, flags
  (``STOP``: the mission is over, end the agent), and the previous tick's
  step with a bit mask of the agents that answered it (whose state messages
  of that step are on their way: the agent waits for them, bounded, so that
  every agent steps on the same data whatever the arrival order).
- :class:`StateMessage`, agent -> every agent (``flysafe/agents/<id>/state``):
  position, velocity, personal best and its fitness, view of the global best
  and its fitness, at one step, for one goal epoch.
- :class:`SetpointMessage`, agent -> GCS (``flysafe/agents/<id>/setpoint``):
  the velocity for one step, or a land request, with the agent's counters.

:func:`decode` raises :class:`MessageError` (a ``ValueError``) on anything
that is not one of these: wrong length, unknown version or kind, a
non-finite number where one must be finite. Receivers count and drop those.
"""

from __future__ import annotations

import enum
import math
import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

VERSION = 1


class MessageError(ValueError):
    """A payload that is not a valid agent message."""


class MessageKind(enum.IntEnum):
    TICK = 1
    STATE = 2
    SETPOINT = 3


class AgentCommand(enum.IntEnum):
    """What an agent asks for its vehicle."""

    FLY = 0
    LAND = 2


class TickFlags(enum.IntFlag):
    NONE = 0
    STOP = 1


READY_STEP = 0xFFFFFFFF
"""The step of a setpoint message that only says the agent is up and connected."""
NO_STEP = 0xFFFFFFFF
"""A tick's ``previous_step`` when there was no tick before."""
MAX_MASK_BYTES = 32
"""A tick's answered-mask is at most this long (256 agents)."""

_HEADER = struct.Struct("<BB")
_TICK = struct.Struct("<BBIdHB3d3ddI")
_STATE = struct.Struct("<BBHIdH3d3d3dd3dd")
_SETPOINT = struct.Struct("<BBHIB3dHHfIII")


def _vector(values: Sequence[float]) -> np.ndarray:
    return np.array(values, dtype=float)


def _finite(name: str, *values: float) -> None:
    if not all(math.isfinite(value) for value in values):
        raise MessageError(f"{name}: not finite")


@dataclass(frozen=True)
class TickMessage:
    step: int
    time_s: float
    goal_epoch: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    fitness: float  # -inf: no measurement this tick
    flags: TickFlags = TickFlags.NONE
    previous_step: int = NO_STEP  # the step of the tick before (NO_STEP: none)
    answered: bytes = b""  # bit k (byte k // 8, bit k % 8): agent k answered the tick before

    def encode(self) -> bytes:
        return _TICK.pack(VERSION, MessageKind.TICK, self.step, self.time_s, self.goal_epoch, int(self.flags),
                          *self.position_m, *self.velocity_mps, self.fitness, self.previous_step) + self.answered  # fmt: skip

    def answered_indices(self) -> list[int]:
        """The agents that answered the tick before."""
        bits = np.unpackbits(np.frombuffer(self.answered, dtype=np.uint8), bitorder="little")
        return np.flatnonzero(bits).tolist()


def answered_mask(answered: np.ndarray) -> bytes:
    """A bool array ``(N,)`` as the tick's bit mask."""
    return np.packbits(np.asarray(answered, dtype=bool), bitorder="little").tobytes()


@dataclass(frozen=True)
class StateMessage:
    vehicle_index: int
    step: int
    time_s: float
    goal_epoch: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    personal_best_m: np.ndarray
    personal_fitness: float
    view_best_m: np.ndarray
    view_fitness: float

    def encode(self) -> bytes:
        return _STATE.pack(
            VERSION, MessageKind.STATE, self.vehicle_index, self.step, self.time_s, self.goal_epoch,
            *self.position_m, *self.velocity_mps, *self.personal_best_m, self.personal_fitness, *self.view_best_m, self.view_fitness,
        )  # fmt: skip

    @property
    def best_fitness(self) -> float:
        """The better of the personal best and the view (what gossip passes on)."""
        return max(self.personal_fitness, self.view_fitness)

    @property
    def best_position_m(self) -> np.ndarray:
        return self.personal_best_m if self.personal_fitness >= self.view_fitness else self.view_best_m


@dataclass(frozen=True)
class SetpointMessage:
    vehicle_index: int
    step: int
    command: AgentCommand
    velocity_mps: np.ndarray
    heard: int = 0  # neighbours whose data was used this step
    stale_dropped: int = 0  # neighbours dropped as older than the staleness bound
    max_staleness_s: float = 0.0
    received: int = 0  # state messages received so far
    injected_drops: int = 0  # of which dropped by the injected loss, range or partition
    malformed: int = 0  # payloads that were no valid message

    def encode(self) -> bytes:
        return _SETPOINT.pack(
            VERSION, MessageKind.SETPOINT, self.vehicle_index, self.step, int(self.command), *self.velocity_mps,
            min(self.heard, 0xFFFF), min(self.stale_dropped, 0xFFFF), self.max_staleness_s, self.received, self.injected_drops, self.malformed,
        )  # fmt: skip


Message = TickMessage | StateMessage | SetpointMessage

SIZES_BYTES = {MessageKind.TICK: _TICK.size, MessageKind.STATE: _STATE.size, MessageKind.SETPOINT: _SETPOINT.size}
"""The encoded size of each message (what one message puts on the wire, before Zenoh's framing); a tick adds its mask."""


def decode(payload: bytes) -> Message:
    """One message from its bytes; :class:`MessageError` when it is not one."""
    if len(payload) < _HEADER.size:
        raise MessageError(f"{len(payload)} bytes: too short for a message header")
    version, kind = _HEADER.unpack_from(payload)
    if version != VERSION:
        raise MessageError(f"version {version}, expected {VERSION}")
    try:
        message_kind = MessageKind(kind)
    except ValueError:
        raise MessageError(f"unknown message kind {kind}") from None
    size = SIZES_BYTES[message_kind]
    if message_kind is MessageKind.TICK and size <= len(payload) <= size + MAX_MASK_BYTES:
        return _decode_tick(payload)
    if len(payload) != size:
        raise MessageError(f"{message_kind.name.lower()} message of {len(payload)} bytes, expected {size}")
    if message_kind is MessageKind.STATE:
        return _decode_state(payload)
    return _decode_setpoint(payload)


def _decode_tick(payload: bytes) -> TickMessage:
    _, _, step, time_s, goal, flags, *rest = _TICK.unpack_from(payload)
    position, velocity, fitness, previous = rest[0:3], rest[3:6], rest[6], rest[7]
    _finite("tick", time_s, *position, *velocity)
    if math.isnan(fitness):
        raise MessageError("tick: fitness is NaN")
    flag = TickFlags(flags & int(TickFlags.STOP))
    return TickMessage(step, time_s, goal, _vector(position), _vector(velocity), fitness, flag, previous, bytes(payload[_TICK.size :]))


def _decode_state(payload: bytes) -> StateMessage:
    _, _, index, step, time_s, goal, *rest = _STATE.unpack(payload)
    position, velocity, personal, personal_fitness, view, view_fitness = rest[0:3], rest[3:6], rest[6:9], rest[9], rest[10:13], rest[13]
    _finite("state", time_s, *position, *velocity, *personal, *view)
    if math.isnan(personal_fitness) or math.isnan(view_fitness):
        raise MessageError("state: fitness is NaN")
    return StateMessage(index, step, time_s, goal, _vector(position), _vector(velocity), _vector(personal), personal_fitness,
                        _vector(view), view_fitness)  # fmt: skip


def _decode_setpoint(payload: bytes) -> SetpointMessage:
    _, _, index, step, command, *rest = _SETPOINT.unpack(payload)
    velocity, (heard, stale, staleness, received, drops, malformed) = rest[0:3], rest[3:]
    _finite("setpoint", *velocity)
    try:
        agent_command = AgentCommand(command)
    except ValueError:
        raise MessageError(f"setpoint: unknown command {command}") from None
    return SetpointMessage(index, step, agent_command, _vector(velocity), heard, stale, staleness, received, drops, malformed)
