"""Loss counting from MAVLink sequence numbers, and the radio's quality: unit tests, then real frames."""

from __future__ import annotations

import math
import socket

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drivers.mavlink.health import (
    MAX_FORWARD_GAP,
    RESYNC_AFTER_S,
    WINDOW_S,
    LinkHealth,
    RadioReading,
    SeqOutcome,
    SequenceCounter,
)
from drivers.mavlink.link import LinkSettings, MavlinkLink
from sim.kernel.clock import SimClock


def feed(counter: SequenceCounter, seqs: list[int], start_s: float = 0.0, period_s: float = 0.01) -> list[tuple[SeqOutcome, int]]:
    return [counter.observe(seq, start_s + i * period_s) for i, seq in enumerate(seqs)]


def test_in_order_frames_lose_nothing_across_the_wraparound() -> None:
    counter = SequenceCounter()
    outcomes = feed(counter, [(250 + i) % 256 for i in range(20)])
    assert outcomes[0] == (SeqOutcome.FIRST, 0)
    assert all(outcome == (SeqOutcome.IN_ORDER, 0) for outcome in outcomes[1:])
    assert counter.lost_total == 0 and counter.received == 20


def test_a_gap_across_the_wraparound_counts_the_frames_between() -> None:
    counter = SequenceCounter()
    outcomes = feed(counter, [253, 254, 2, 3])  # 255, 0, 1 never came
    assert outcomes[2] == (SeqOutcome.GAP, 3)
    assert counter.lost_total == 3 and counter.last_seq == 3


def test_duplicates_and_late_frames_are_not_losses() -> None:
    counter = SequenceCounter()
    outcomes = feed(counter, [10, 11, 11, 13, 12, 14])
    kinds = [outcome for outcome, _ in outcomes]
    assert kinds == [SeqOutcome.FIRST, SeqOutcome.IN_ORDER, SeqOutcome.DUPLICATE, SeqOutcome.GAP, SeqOutcome.LATE, SeqOutcome.IN_ORDER]
    assert counter.duplicates == 1 and counter.late == 1 and counter.lost_total == 1
    assert counter.last_seq == 14, "a late frame does not move the last sequence back"


def test_the_largest_forward_jump_is_a_loss_and_one_more_is_a_late_frame() -> None:
    counter = SequenceCounter()
    feed(counter, [0])
    assert counter.observe(MAX_FORWARD_GAP, 0.01) == (SeqOutcome.GAP, MAX_FORWARD_GAP - 1)
    other = SequenceCounter()
    feed(other, [0])
    assert other.observe(MAX_FORWARD_GAP + 1, 0.01) == (SeqOutcome.LATE, 0)


def test_a_restarted_sender_starts_the_count_afresh() -> None:
    counter = SequenceCounter()
    feed(counter, list(range(20, 100)))
    # rebooted without a pause: 0 after 99 is 157 ahead, so it reads as from behind (had the
    # sender stopped at 200, 0 would read as 55 lost: 8 bits cannot tell, the run of three can)
    outcomes = feed(counter, [0, 1, 2, 3, 4], start_s=1.0)
    assert [outcome for outcome, _ in outcomes] == [
        SeqOutcome.LATE,
        SeqOutcome.LATE,
        SeqOutcome.RESTART,
        SeqOutcome.IN_ORDER,
        SeqOutcome.IN_ORDER,
    ]
    assert counter.lost_total == 0 and counter.restarts == 1


def test_after_a_silence_the_count_resyncs_instead_of_guessing() -> None:
    counter = SequenceCounter()
    feed(counter, [5, 6, 7])
    assert counter.observe(90, 0.02 + RESYNC_AFTER_S + 0.1) == (SeqOutcome.FIRST, 0)
    assert counter.lost_total == 0


def test_packet_loss_is_over_the_window_and_per_component() -> None:
    health = LinkHealth()
    assert math.isnan(health.packet_loss(0.0)) and math.isnan(health.link_quality(0.0))
    seq = 0
    for step in range(100):  # 1 s at 100 Hz from component 1, every fifth frame lost
        seq = (seq + (2 if step % 4 == 3 else 1)) % 256
        health.observe(1, seq, step * 0.01)
    for step in range(50):  # component 191 loses nothing
        health.observe(191, step, step * 0.02)
    lost = health.lost_total
    assert lost == len(range(3, 100, 4)), "steps 3, 7, ..., 99 each skipped one frame"
    assert health.packet_loss(1.0) == pytest.approx(lost / (150 + lost))
    assert health.link_quality(1.0) == pytest.approx(1.0 - lost / (150 + lost))
    assert health.packet_loss(1.0 + WINDOW_S + 0.1) == 1.0, "nothing arrived in the window"
    for step in range(10):
        health.observe(1, (seq + 1 + step) % 256, 5.0 + step * 0.01)
    assert health.packet_loss(5.1) == 0.0 and health.lost_total == lost, "the old losses left the window"


def test_radio_quality_is_the_fade_margin_lowered_by_receive_errors() -> None:
    good = RadioReading(0.0, rssi=200, remrssi=190, rxerrors=0, fixed=0, noise=40, remnoise=45)
    assert good.signal_quality == 1.0
    weak = RadioReading(0.0, rssi=59, remrssi=200, rxerrors=0, fixed=0, noise=40, remnoise=40)
    assert weak.signal_quality == pytest.approx(19 / 38)
    assert RadioReading(0.0, rssi=127, remrssi=255, rxerrors=0, fixed=0).signal_quality == pytest.approx(0.5)
    assert math.isnan(RadioReading(0.0, rssi=255, remrssi=255, rxerrors=0, fixed=0).signal_quality)

    health = LinkHealth()
    for step in range(90):
        health.observe(1, step, 0.01 * step)
    health.observe_radio(RadioReading(0.5, 200, 200, rxerrors=100, fixed=0, noise=40, remnoise=40))
    health.observe_radio(RadioReading(0.9, 200, 200, rxerrors=110, fixed=0, noise=40, remnoise=40))
    assert health.radio_quality(0.9) == pytest.approx(1.0 - 10 / 100), "10 radio errors among 90 frames"
    assert health.link_quality(0.9) == pytest.approx(0.9), "the worse of the sequence and the radio"
    health.observe_radio(RadioReading(1.0, 59, 200, rxerrors=110, fixed=0, noise=40, remnoise=40))
    assert health.link_quality(1.0) == pytest.approx(19 / 38 * 0.9)
    assert math.isnan(health.radio_quality(20.0)), "a stale RADIO_STATUS is ignored"


def frame(encoder: mavlink.MAVLink, seq: int) -> bytes:
    encoder.seq = seq
    return bytes(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(encoder))


async def test_synthetic_frames_through_a_real_link() -> None:
    clock = SimClock()
    link = MavlinkLink(LinkSettings("udpin:127.0.0.1:0"), clock)
    assert link.local_port is None
    await link.open()
    port = link.local_port
    assert port is not None and port > 0
    sender = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        vehicle = mavlink.MAVLink(None, srcSystem=7, srcComponent=1)
        # 250..255, 0..9 with 254, 3 and 4 lost, 6 twice, and an unknown message id taking seq 8
        seqs = [250, 251, 252, 253, 255, 0, 1, 2, 5, 6, 6, 7]
        datagrams = [frame(vehicle, seq) for seq in seqs]
        unknown = bytearray(frame(vehicle, 8))
        unknown[7:10] = (60000).to_bytes(3, "little")  # a message id the dialect does not know (CRC unchecked)
        datagrams += [bytes(unknown), frame(vehicle, 9)]
        for data in datagrams:
            sender.sendto(data, ("127.0.0.1", port))
            await clock.sleep(0.01)
        await clock.sleep(0.05)
        health = link.health(7)
        assert health.lost_total == 3
        assert link.stats.unknown_message == 1 and link.stats.lost == 3
        assert health.packet_loss(clock.now_s()) == pytest.approx(3 / (len(datagrams) + 3))
    finally:
        sender.close()
        await link.close()
