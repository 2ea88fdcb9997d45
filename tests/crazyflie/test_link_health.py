"""Link health of the Crazyflie driver: loss from log-block gaps, quality, counters; honest pose ages."""

from __future__ import annotations

import math
import struct

import pytest

from drivers.crazyflie.driver import CrazyflieDriver
from drivers.crazyflie.link_health import MAX_GAP_SAMPLES, TIMESTAMP_WRAP_MS, WINDOW_SAMPLES, LinkHealth
from drivers.events import CommandEvent
from drivers.state import LinkCounter, LinkState
from sim.sitl.crazyflie.crtp import Packet, Port
from sim.sitl.crazyflie.log_blocks import DATA_CHANNEL
from tests.crazyflie.harness import crazyflie_rig
from tests.drivers.conformance import wait_until

pytestmark = pytest.mark.wall_clock  # real time: tests/conftest.py starts these files first


def test_gaps_in_the_timestamps_are_lost_samples() -> None:
    health = LinkHealth()
    assert math.isnan(health.packet_loss) and math.isnan(health.link_quality)
    health.add_block("state", 50)
    for timestamp_ms in (1000, 1050, 1200, 1250):  # 1100 and 1150 never came
        health.sample("state", timestamp_ms)
    assert health.counters[LinkCounter.LOST] == 2
    assert health.packet_loss == pytest.approx(2 / 6)
    assert health.link_quality == pytest.approx(4 / 6)
    health.radio(90.0)
    assert health.link_quality == pytest.approx(0.9), "the radio's own quality, when cflib reports one"


def test_the_timestamp_wraps_and_a_long_silence_starts_over() -> None:
    health = LinkHealth()
    health.add_block("status", 100)
    health.sample("status", TIMESTAMP_WRAP_MS - 100)
    health.sample("status", 0)  # wrapped: one period later
    assert health.counters[LinkCounter.LOST] == 0
    health.sample("status", 100 * (MAX_GAP_SAMPLES + 5))  # the link was down: not counted as loss
    assert health.counters[LinkCounter.LOST] == 0 and health.packet_loss == 0.0
    for step in range(2 * WINDOW_SAMPLES):
        health.sample("status", 100 * (MAX_GAP_SAMPLES + 6 + step))
    assert health.packet_loss == 0.0
    with pytest.raises(ValueError, match="period_ms must be > 0"):
        health.add_block("bad", 0)


async def test_sitl_packet_loss_shows_in_the_state(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir, downlink_loss=0.3, seed=2) as rig:
        driver = rig.driver(0, telemetry_rate_hz=50)
        await driver.connect(timeout_s=20.0)
        await rig.clock.sleep(3.0)
        state = driver.state
        lost_by_sitl = int(rig.fleet.log_packets_lost[0])
        assert lost_by_sitl > 20
        assert 0.15 <= state.packet_loss <= 0.45, f"packet loss {state.packet_loss:.2f} with 30 % of the log packets dropped"
        assert state.link_quality == pytest.approx(1.0 - state.packet_loss)
        assert state.link_counters[LinkCounter.LOST] <= lost_by_sitl + 5  # stalls of the real-time clock look like loss too
        assert state.link_counters[LinkCounter.LOST] >= 0.8 * lost_by_sitl - 5


async def test_a_clean_link_has_good_quality_and_unknown_truncated_malformed_packets_are_counted(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver = rig.driver(0)
        await driver.connect()
        await rig.clock.sleep(1.0)
        assert driver.state.link_quality >= 0.9 and driver.state.packet_loss <= 0.1
        fleet = rig.fleet
        fleet.inject(0, Packet(0xA, 0, b"\x01"))  # a port cflib does not serve
        fleet.inject(0, Packet(Port.LOG, DATA_CHANNEL, b"\x01\x02"))  # log data without its timestamp
        state_block = fleet.log_block_ids(0)[0]  # the driver's first block: position and velocity
        fleet.inject(0, Packet(Port.LOG, DATA_CHANNEL, bytes((state_block, 0, 0, 0)) + struct.pack("<6f", math.nan, 0, 0, 0, 0, 0)))
        await wait_until(
            rig.clock,
            lambda: all(
                driver.state.link_counters[counter] == 1 for counter in (LinkCounter.UNKNOWN, LinkCounter.TRUNCATED, LinkCounter.MALFORMED)
            ),
            2.0,
            "the three counters",
        )
        assert driver.state.has_position, "the non-finite sample was dropped"


async def test_pose_ages_grow_from_the_last_real_pose_after_the_link_goes_silent(toc_cache_dir) -> None:
    async with crazyflie_rig(cache_dir=toc_cache_dir) as rig:
        driver: CrazyflieDriver = rig.driver(0, link_timeout_s=0.5, reconnect=False)
        await driver.connect()
        await rig.clock.sleep(0.5)
        rig.fleet.pause_link(0, uplink=False)  # the vehicle's packets stop coming
        paused_s = rig.clock.now_s()
        await wait_until(rig.clock, lambda: driver.state.link_state is LinkState.LOST, 3.0, "the lost link")
        last_pose_s = driver.state.time_s
        assert paused_s - 0.2 <= last_pose_s <= paused_s + 0.05, "the time of the last position sample, not of the link change"
        published = len(rig.recorder.states)
        for _ in range(5):
            await rig.clock.sleep(0.2)
            now_s = rig.clock.now_s()
            assert driver.state.age_s(now_s) == pytest.approx(now_s - last_pose_s)
        await driver.land()  # a command's result is published too: still the last pose's time
        assert any(event.command == "land" for event in rig.recorder.events_of(CommandEvent))
        assert len(rig.recorder.states) > published and rig.recorder.states[-1].time_s == last_pose_s
        lost = [state for state in rig.recorder.states if state.link_state is LinkState.LOST]
        assert lost and all(state.time_s == last_pose_s for state in lost)
        assert lost[0].age_s(rig.clock.now_s()) > 1.0
        rig.fleet.resume_link(0)
        await wait_until(
            rig.clock, lambda: driver.state.link_state is LinkState.CONNECTED and driver.state.time_s > last_pose_s, 3.0, "fresh poses"
        )
        assert driver.state.age_s(rig.clock.now_s()) < 0.3
