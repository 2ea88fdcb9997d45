import numpy as np
import pytest

from gcs.safety.limits import clip_norm, limit_acceleration, limit_speed
from gcs.safety.rules import Rule

from .builders import events_of, make_supervisor, snapshot


def test_speed_limit_clips_the_norm_and_keeps_the_direction():
    v = np.array([[3.0, 4.0, 0.0], [0.3, 0.0, 0.4]])
    limited = limit_speed(v, 1.0)
    np.testing.assert_allclose(limited[0], [0.6, 0.8, 0.0])
    np.testing.assert_allclose(limited[1], v[1])


def test_clip_norm_leaves_zero_vectors_alone():
    np.testing.assert_array_equal(clip_norm(np.zeros((2, 3)), 1.0), np.zeros((2, 3)))


def test_acceleration_limit_moves_at_most_accel_times_period_from_the_previous_setpoint():
    previous = np.array([[1.0, 0.0, 0.0]])
    requested = np.array([[-1.0, 0.0, 0.0]])
    limited = limit_acceleration(requested, previous, max_accel_mps2=4.0, period_s=0.1)
    np.testing.assert_allclose(limited, [[0.6, 0.0, 0.0]])


def test_supervisor_applies_speed_then_accel_and_reports_both():
    supervisor = make_supervisor(max_speed_mps=1.0, max_accel_mps2=4.0, downdraft={"enabled": False})
    state = supervisor.initial_state(1)
    decision = supervisor.filter(snapshot([[2.0, 2.0, 1.0]]), np.array([[3.0, 0.0, 0.0]]), state)
    np.testing.assert_allclose(decision.setpoints_mps, [[0.4, 0.0, 0.0]])
    speed, accel = events_of(decision, "safety_intervention")
    assert (speed.rule, speed.setpoint_before, speed.setpoint_after) == (Rule.SPEED_LIMIT, (3.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert (accel.rule, accel.setpoint_after) == (Rule.ACCEL_LIMIT, pytest.approx((0.4, 0.0, 0.0)))
    assert decision.state.intervention_counts[Rule.SPEED_LIMIT] == 1
    assert decision.state.intervention_counts[Rule.ACCEL_LIMIT] == 1


def test_accel_limit_ramps_up_over_ticks_from_the_stored_setpoint():
    supervisor = make_supervisor(max_speed_mps=1.0, max_accel_mps2=4.0, downdraft={"enabled": False})
    state = supervisor.initial_state(1)
    speeds = []
    for tick in range(4):
        decision = supervisor.filter(snapshot([[2.0, 2.0, 1.0]], time_s=tick * 0.1), np.array([[1.0, 0.0, 0.0]]), state)
        state = decision.state
        speeds.append(decision.setpoints_mps[0, 0])
    np.testing.assert_allclose(speeds, [0.4, 0.8, 1.0, 1.0])
    assert state.intervention_counts[Rule.ACCEL_LIMIT] == 2


def test_no_intervention_event_when_nothing_changes():
    supervisor = make_supervisor(downdraft={"enabled": False})
    state = supervisor.initial_state(1).with_changes(setpoints_mps=np.array([[0.2, 0.0, 0.0]]))
    decision = supervisor.filter(snapshot([[2.0, 2.0, 1.0]]), np.array([[0.2, 0.1, 0.0]]), state)
    assert events_of(decision, "safety_intervention") == []
    np.testing.assert_allclose(decision.setpoints_mps, [[0.2, 0.1, 0.0]])
