"""Suite-wide set-up: Ctrl-C reaches the processes the tests start, and the files that wait start early.

A file marked ``pytestmark = pytest.mark.wall_clock`` spends most of its time
waiting on real time (cflib's threads, other processes, SITL vehicles paced
to the wall clock) rather than computing. Under ``pytest -n`` (``make test``,
``--dist worksteal``) each worker starts on its share of the collection
order and an idle worker takes tests from a busy one's queue, so the waiting
files are spread evenly through the first two thirds of the order, starting
with one: while some workers wait, the others compute, and no long wait
trails at the end of the run.
"""

from __future__ import annotations

import signal

import pytest


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line("markers", "wall_clock: the file's tests run in real time (they wait more than they compute)")
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # Started in the background (`make test &`, nohup), the suite would pass SIGINT ignored on to every
        # process it starts, and the tests that stop a child with Ctrl-C's signal would wait for nothing.
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    files: dict[str, list[pytest.Item]] = {}
    for item in items:
        files.setdefault(item.nodeid.split("::")[0], []).append(item)
    waiting = [tests for tests in files.values() if tests[0].get_closest_marker("wall_clock") is not None]
    computing = [tests for tests in files.values() if tests[0].get_closest_marker("wall_clock") is None]
    # The k-th of the waiting files goes before the (k * reach // len(waiting))-th computing one: spread over the
    # first two thirds of the run, so that the last third computes on every worker and no long wait trails.
    reach = 2 * len(computing) // 3
    slots: dict[int, list[list[pytest.Item]]] = {}
    for number, tests in enumerate(waiting):
        slots.setdefault(number * reach // len(waiting), []).append(tests)
    ordered: list[list[pytest.Item]] = []
    for index, tests in enumerate(computing):
        ordered.extend(slots.pop(index, []))
        ordered.append(tests)
    for remaining in slots.values():
        ordered.extend(remaining)
    items[:] = [item for tests in ordered for item in tests]
