"""The tick schedule after a stall, and the second press that confirms an emergency stop."""

import pytest

from gcs.mission.confirm import ConfirmWindow, Press
from gcs.mission.schedule import TickSchedule


def test_ticks_on_time_skip_nothing():
    schedule = TickSchedule(start_s=10.0, period_s=0.1)
    for tick in range(1, 50):
        assert schedule.advance(10.0 + tick * 0.1 - 0.05) == 0
        assert schedule.due_s == pytest.approx(10.0 + tick * 0.1)
    assert schedule.skipped == 0


def test_after_a_stall_the_latest_due_tick_runs_at_once_and_the_rest_are_skipped():
    schedule = TickSchedule(start_s=0.0, period_s=0.1)
    schedule.advance(0.05)  # tick 0 ran; tick 1 is due at 0.1 s
    skipped = schedule.advance(3.15)  # tick 1 ran only at 3.15 s (a 3 s stall)
    assert skipped == 29  # ticks 2..30 were overtaken
    assert schedule.due_s == pytest.approx(3.1)  # tick 31, due already: it runs at once, one tick, no burst
    assert schedule.lag_s(3.15) == pytest.approx(0.05)
    assert schedule.advance(3.16) == 0
    assert schedule.due_s == pytest.approx(3.2)


def test_a_tick_that_ends_exactly_on_the_next_due_time_skips_nothing():
    schedule = TickSchedule(start_s=0.0, period_s=0.1)
    assert schedule.advance(0.1) == 0
    assert schedule.advance(0.2) == 0
    assert schedule.index == 2


def test_lag_is_measured_against_the_due_time():
    schedule = TickSchedule(start_s=0.0, period_s=0.25)
    assert schedule.lag_s(0.0) == 0.0
    assert schedule.lag_s(0.7) == pytest.approx(0.7)
    with pytest.raises(ValueError, match="period_s"):
        TickSchedule(0.0, 0.0)


def test_a_second_press_within_the_window_confirms():
    window = ConfirmWindow(window_s=3.0, min_gap_s=0.3)
    assert window.press(100.0) is Press.FIRST
    assert window.press(101.0) is Press.CONFIRMED


def test_a_repeating_key_never_confirms():
    window = ConfirmWindow(window_s=3.0, min_gap_s=0.3)
    assert window.press(0.0) is Press.FIRST
    for repeat in range(1, 10):  # auto-repeat at 30 Hz for 0.3 s
        assert window.press(repeat / 33.0) is Press.REPEAT


def test_a_lone_second_press_later_is_a_first_press_again():
    window = ConfirmWindow(window_s=3.0, min_gap_s=0.3)
    assert window.press(0.0) is Press.FIRST
    assert window.press(3.5) is Press.FIRST  # another land-all, and a new warning
    assert window.press(4.0) is Press.CONFIRMED
    assert window.press(4.5) is Press.FIRST  # a confirmation is not a warning
