"""Stopping a mocap process: a signal never deadlocks the stop, and a wedged teardown cannot hold the process."""

from __future__ import annotations

import signal
import threading

from mocap.shutdown import StopRequest, close_within, stop_on_signals


def test_a_signal_while_the_main_thread_holds_the_stops_own_lock_does_not_deadlock():
    # A handler runs between two bytecodes of the main thread, also inside Event.wait with the event's lock held:
    # there, Event.set() would wait for a lock its own thread holds. The handler takes no lock.
    request = StopRequest()
    handled = threading.Event()

    def handler_inside_wait() -> None:
        with request._event._cond:  # where Event.wait holds it
            request.on_signal(signal.SIGTERM, None)
        handled.set()

    thread = threading.Thread(target=handler_inside_wait, daemon=True)
    thread.start()
    thread.join(timeout=10)
    assert handled.is_set(), "the signal handler blocked on the stop's own lock"
    assert request.is_set() and request.signal_name == "SIGTERM"
    assert request.wait(timeout_s=10) is True


def test_a_stop_from_another_thread_ends_the_wait_and_a_timeout_ends_it_unset():
    request = StopRequest()
    assert request.wait(timeout_s=0.01) is False and not request.is_set()
    threading.Timer(0.01, request.set).start()
    assert request.wait(timeout_s=30) is True
    assert request.signal_name is None


def test_sigterm_and_sighup_reach_the_stop_while_installed_and_the_old_handlers_come_back():
    assert threading.current_thread() is threading.main_thread(), "handlers are installed on the main thread only"
    before = {number: signal.getsignal(number) for number in (signal.SIGTERM, signal.SIGHUP)}
    with stop_on_signals(StopRequest()) as request:
        signal.raise_signal(signal.SIGHUP)
        assert request.wait(timeout_s=30) and request.signal_name == "SIGHUP"
    assert {number: signal.getsignal(number) for number in before} == before
    with stop_on_signals(StopRequest()) as request:
        signal.raise_signal(signal.SIGTERM)
        assert request.wait(timeout_s=30) and request.signal_name == "SIGTERM"


def test_teardown_steps_run_in_order_and_a_failing_one_does_not_stop_the_rest():
    done: list[str] = []

    def fails() -> None:
        done.append("subscriber")
        raise RuntimeError("already undeclared")

    assert close_within([fails, lambda: done.append("publisher"), lambda: done.append("session")], timeout_s=30) is True
    assert done == ["subscriber", "publisher", "session"]


def test_a_wedged_teardown_step_is_left_behind_after_the_timeout():
    release = threading.Event()
    done: list[str] = []
    try:
        assert close_within([release.wait, lambda: done.append("session")], timeout_s=0.05, name="wedged") is False
        assert done == []  # the steps after the wedged one wait with it: the order is kept
    finally:
        release.set()
