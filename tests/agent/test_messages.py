"""The agents' wire format: round trips, and every malformed payload refused with a reason."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from gcs.agent.messages import (
    NO_STEP,
    SIZES_BYTES,
    AgentCommand,
    MessageError,
    MessageKind,
    SetpointMessage,
    StateMessage,
    TickFlags,
    TickMessage,
    answered_mask,
    decode,
)


def _state() -> StateMessage:
    return StateMessage(2, 17, 1.7, 1, np.array([1.0, 2, 3]), np.array([0.1, 0, 0]), np.array([1.5, 2, 3]), -0.5,
                        np.array([2.0, 2, 2]), -0.25)  # fmt: skip


def test_a_state_message_round_trips_and_passes_on_its_better_best() -> None:
    message = decode(_state().encode())
    assert isinstance(message, StateMessage)
    assert (message.vehicle_index, message.step, message.goal_epoch) == (2, 17, 1)
    np.testing.assert_array_equal(message.personal_best_m, [1.5, 2, 3])
    assert message.best_fitness == -0.25 and list(message.best_position_m) == [2.0, 2, 2]
    assert len(_state().encode()) == SIZES_BYTES[MessageKind.STATE]


def test_a_tick_carries_who_answered_the_tick_before() -> None:
    answered = np.zeros(11, dtype=bool)
    answered[[0, 3, 10]] = True
    tick = TickMessage(5, 0.5, 0, np.zeros(3), np.ones(3), -np.inf, TickFlags.NONE, 4, answered_mask(answered))
    message = decode(tick.encode())
    assert isinstance(message, TickMessage)
    assert message.answered_indices() == [0, 3, 10] and message.previous_step == 4
    assert message.fitness == -np.inf
    stop = decode(TickMessage(0, 0.0, 0, np.zeros(3), np.zeros(3), -np.inf, TickFlags.STOP).encode())
    assert isinstance(stop, TickMessage) and stop.flags & TickFlags.STOP and stop.previous_step == NO_STEP


def test_a_setpoint_round_trips() -> None:
    setpoint = SetpointMessage(1, 9, AgentCommand.LAND, np.array([0.2, -0.1, 0.0]), 3, 1, 0.3, 40, 8, 2)
    message = decode(setpoint.encode())
    assert isinstance(message, SetpointMessage)
    assert message.command is AgentCommand.LAND and message.injected_drops == 8 and message.malformed == 2
    assert message.max_staleness_s == pytest.approx(0.3)


def _with_byte(payload: bytes, offset: int, value: int) -> bytes:
    changed = bytearray(payload)
    changed[offset] = value
    return bytes(changed)


COMMAND_OFFSET = 8  # version, kind, vehicle index (2), step (4), then the command byte


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"", "too short"),
        (b"\x02\x02" + bytes(120), "version 2"),
        (b"\x01\x09" + bytes(10), "unknown message kind 9"),
        (_state().encode()[:-1], "expected"),
        (_state().encode().replace(struct.pack("<d", 1.7), struct.pack("<d", float("nan"))), "not finite"),
        (_with_byte(SetpointMessage(1, 9, AgentCommand.FLY, np.zeros(3)).encode(), COMMAND_OFFSET, 7), "unknown command 7"),
    ],
    ids=["empty", "version", "kind", "length", "nan", "command"],
)
def test_malformed_payloads_are_refused(payload: bytes, reason: str) -> None:
    with pytest.raises(MessageError, match=reason):
        decode(payload)
