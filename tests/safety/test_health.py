import numpy as np

from gcs.safety import Command

from .builders import events_of, make_supervisor, snapshot


def fly(supervisor, ages=None, links=None, count=1):
    """Ticks of one or more hovering vehicles with the given pose ages / link flags per tick."""
    ticks = len(ages if ages is not None else links)
    state = supervisor.initial_state(count)
    decisions = []
    positions = [[1.0 + index, 2.0, 1.0] for index in range(count)]
    for tick in range(ticks):
        decision = supervisor.filter(
            snapshot(
                positions,
                time_s=0.1 * tick,
                pose_age_s=None if ages is None else ages[tick],
                link_ok=None if links is None else links[tick],
            ),
            np.full((count, 3), 0.2),
            state,
        )
        state = decision.state
        decisions.append(decision)
    return decisions


def test_stale_pose_holds_with_one_event_then_recovers():
    supervisor = make_supervisor(pose_timeout_s=0.5, pose_loss_land_s=2.0)
    decisions = fly(supervisor, ages=[[0.0], [0.6], [0.7], [0.1]])
    assert [decision.commands.tolist() for decision in decisions] == [[Command.FLY], [Command.HOLD], [Command.HOLD], [Command.FLY]]
    stale_events = [events_of(decision, "pose_stale") for decision in decisions]
    assert [len(found) for found in stale_events] == [0, 1, 0, 0]
    assert stale_events[1][0].action == "hold" and stale_events[1][0].age_s == 0.6
    assert len(events_of(decisions[3], "pose_recovered")) == 1
    np.testing.assert_array_equal(decisions[1].setpoints_mps, np.zeros((1, 3)))


def test_pose_lost_too_long_lands_and_the_landing_latches():
    supervisor = make_supervisor(pose_timeout_s=0.5, pose_loss_land_s=2.0)
    decisions = fly(supervisor, ages=[[0.6], [2.5], [0.0], [0.0]])
    assert [decision.commands.tolist() for decision in decisions] == [[Command.HOLD], [Command.LAND], [Command.LAND], [Command.LAND]]
    (landing,) = events_of(decisions[1], "pose_stale")
    assert landing.action == "land"
    assert events_of(decisions[2], "pose_recovered") == []


def test_link_loss_and_restore_each_give_one_event_and_the_vehicle_is_held_meanwhile():
    supervisor = make_supervisor()
    decisions = fly(supervisor, links=[[True], [False], [False], [True]])
    assert [len(events_of(decision, "link_lost")) for decision in decisions] == [0, 1, 0, 0]
    assert [len(events_of(decision, "link_restored")) for decision in decisions] == [0, 0, 0, 1]
    assert decisions[1].commands.tolist() == [Command.HOLD]
    np.testing.assert_array_equal(decisions[2].setpoints_mps, np.zeros((1, 3)))
    assert decisions[3].commands.tolist() == [Command.FLY]


def test_grounded_vehicle_with_old_pose_is_not_reported():
    supervisor = make_supervisor()
    decision = supervisor.filter(
        snapshot([[1.0, 1.0, 0.0]], pose_age_s=[5.0], airborne=[False]), np.zeros((1, 3)), supervisor.initial_state(1)
    )
    assert events_of(decision, "pose_stale") == []
    assert decision.commands.tolist() == [Command.HOLD]
