"""The link-degraded rule: poor link quality for degraded_for_s holds or lands the vehicle."""

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gcs.config.models import LinkAction, LinkHealthConfig
from gcs.safety import Command, LinkDegraded
from gcs.safety.link import LINK_RECOVERY_MARGIN, LinkMonitor

from .builders import events_of, make_supervisor, snapshot

PERIOD_S = 0.1
POSITIONS = [[1.0, 1.0, 1.0], [3.0, 3.0, 1.0]]


def fly(supervisor, qualities, links=None):
    state = supervisor.initial_state(2)
    decisions = []
    for tick, quality in enumerate(qualities):
        decision = supervisor.filter(
            snapshot(POSITIONS, time_s=PERIOD_S * tick, link_quality=quality, link_ok=None if links is None else links[tick]),
            np.full((2, 3), 0.2),
            state,
        )
        state = decision.state
        decisions.append(decision)
    return decisions


def test_degraded_for_long_enough_holds_until_quality_is_back_above_the_hysteresis():
    supervisor = make_supervisor(link={"degraded_quality": 0.5, "degraded_for_s": 0.2, "degraded_action": "hold"})
    qualities = [0.3, 0.3, 0.3, 0.52, 0.3, 0.56, 0.9]
    decisions = fly(supervisor, [[quality, 0.95] for quality in qualities])
    assert [decision.commands.tolist()[0] for decision in decisions] == [Command.FLY] * 2 + [Command.HOLD] * 3 + [Command.FLY] * 2
    assert all(decision.commands[1] == Command.FLY for decision in decisions)
    degraded = [event for decision in decisions for event in events_of(decision, "link_degraded")]
    recovered = [event for decision in decisions for event in events_of(decision, "link_recovered")]
    assert [(event.time_s, event.vehicle_id, event.quality, event.action) for event in degraded] == [(0.2, "v0", 0.3, LinkAction.HOLD)]
    assert [(event.vehicle_id, event.quality, event.threshold) for event in recovered] == [("v0", 0.56, 0.5 + LINK_RECOVERY_MARGIN)]
    assert recovered[0].time_s == PERIOD_S * 5
    np.testing.assert_array_equal(decisions[3].setpoints_mps[0], np.zeros(3))


def test_land_action_latches_and_none_only_reports():
    landing = fly(make_supervisor(link={"degraded_for_s": 0.0, "degraded_action": "land"}), [[0.1, 0.9], [0.9, 0.9], [0.9, 0.9]])
    assert [decision.commands.tolist()[0] for decision in landing] == [Command.LAND] * 3
    reporting = fly(make_supervisor(link={"degraded_for_s": 0.0, "degraded_action": "none"}), [[0.1, 0.9], [0.1, 0.9], [0.9, 0.9]])
    assert [decision.commands.tolist()[0] for decision in reporting] == [Command.FLY] * 3
    assert [len(events_of(decision, "link_degraded")) for decision in reporting] == [1, 0, 0]
    assert [len(events_of(decision, "link_recovered")) for decision in reporting] == [0, 0, 1]


def test_unknown_quality_is_not_checked_and_a_lost_link_keeps_todays_behaviour():
    unknown = fly(make_supervisor(link={"degraded_for_s": 0.0}), [[np.nan, np.nan]] * 3)
    assert all(decision.commands.tolist() == [Command.FLY, Command.FLY] and not decision.events for decision in unknown)
    lost = fly(make_supervisor(link={"degraded_for_s": 0.0}), [[0.0, 0.9]] * 2, links=[[False, True]] * 2)
    assert [decision.commands.tolist() for decision in lost] == [[Command.HOLD, Command.FLY]] * 2
    assert events_of(lost[0], "link_lost") and not events_of(lost[0], "link_degraded")


# ------------------------------------------------------------------ properties


def reference(qualities, airborne, threshold, for_s, period_s):
    """The rule written plainly for one vehicle: degraded per tick."""
    degraded, since, result = False, None, []
    recovery = min(threshold + LINK_RECOVERY_MARGIN, 1.0)
    for tick, (quality, up) in enumerate(zip(qualities, airborne, strict=True)):
        time_s = tick * period_s
        below = up and quality < threshold  # NaN compares False
        since = (time_s if since is None else since) if below else None
        if not up or (degraded and quality >= recovery):
            degraded = False
        elif below and time_s - since >= for_s:
            degraded = True
        result.append(degraded)
    return result


qualities = st.lists(st.tuples(st.one_of(st.just(float("nan")), st.floats(0.0, 1.0)), st.booleans()), min_size=1, max_size=40)


@settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(
    ticks=qualities,
    threshold=st.floats(0.0, 1.0),
    for_s=st.floats(0.0, 1.0),
    period_s=st.sampled_from([0.05, 0.1, 0.25]),
    action=st.sampled_from(list(LinkAction)),
)
def test_link_rule_matches_its_plain_statement_and_never_weakens_a_latch(ticks, threshold, for_s, period_s, action):
    monitor = LinkMonitor(LinkHealthConfig(degraded_quality=threshold, degraded_for_s=for_s, degraded_action=action))
    expected = reference([quality for quality, _ in ticks], [up for _, up in ticks], threshold, for_s, period_s)
    since, degraded, latched = np.full(1, np.nan), np.zeros(1, dtype=bool), np.zeros(1, dtype=np.int8)
    was_degraded = False
    for tick, ((quality, up), want) in enumerate(zip(ticks, expected, strict=True)):
        result = monitor.update(
            np.array([quality]), np.array([up]), np.ones(1, dtype=bool), since, degraded, latched, ("v0",), tick * period_s
        )
        assert bool(result.degraded[0]) == want
        assert bool(result.hold[0]) == (want and action is LinkAction.HOLD)
        assert result.latched_commands[0] >= latched[0]
        if action is LinkAction.LAND and want:
            assert result.latched_commands[0] == Command.LAND
        onsets = [event for event in result.events if isinstance(event, LinkDegraded)]
        assert len(onsets) == int(want and not was_degraded)
        since, degraded, latched = result.low_since_s, result.degraded, result.latched_commands
        was_degraded = want
