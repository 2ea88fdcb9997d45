"""The shared kernel (sim/kernel): numpy and the standard library only, and its listener fan-out."""

from __future__ import annotations

import ast
import logging
import sys
from pathlib import Path

import numpy as np
import pytest

from sim.kernel.fanout import Fanout
from sim.kernel.validation import non_negative, positive

KERNEL = Path(__file__).resolve().parents[2] / "sim" / "kernel"


def imported_roots(path: Path) -> set[str]:
    roots = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            roots.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.add(node.module)
    return roots


@pytest.mark.parametrize("path", sorted(KERNEL.glob("*.py")), ids=lambda path: path.name)
def test_the_kernel_imports_only_numpy_the_standard_library_and_itself(path: Path) -> None:
    for name in imported_roots(path):
        top = name.split(".")[0]
        assert top in sys.stdlib_module_names or top == "numpy" or name.startswith("sim.kernel"), f"{path.name} imports {name}"


def test_every_listener_hears_in_order_and_a_broken_one_is_counted(caplog: pytest.LogCaptureFixture) -> None:
    fanout: Fanout[int] = Fanout("number")
    heard: list[tuple[str, int]] = []

    def broken(item: int) -> None:
        raise RuntimeError("listener bug")

    fanout.add(lambda item: heard.append(("first", item)))
    fanout.add(broken)
    fanout.add(lambda item: heard.append(("last", item)))
    with caplog.at_level(logging.ERROR, logger="sim.kernel.fanout"):
        fanout.emit(1)
        fanout.emit(2)
    assert heard == [("first", 1), ("last", 1), ("first", 2), ("last", 2)]
    assert fanout.errors == 2 and len(fanout) == 3
    assert sum("number listener" in record.getMessage() for record in caplog.records) == 2


def test_listeners_may_leave_while_called_and_removing_a_stranger_is_ignored() -> None:
    fanout: Fanout[str] = Fanout("word")
    heard: list[str] = []

    def once(item: str) -> None:
        heard.append(item)
        fanout.remove(once)

    fanout.add(once)
    fanout.add(heard.append)
    fanout.emit("a")
    fanout.emit("b")
    fanout.remove(print)  # never added
    assert heard == ["a", "a", "b"] and len(fanout) == 1 and fanout.errors == 0
    assert not Fanout("empty")


def test_subscribe_returns_an_unsubscribe_that_is_safe_to_call_twice() -> None:
    fanout: Fanout[int] = Fanout("number")
    heard: list[int] = []
    unsubscribe = fanout.subscribe(heard.append)
    fanout.emit(1)
    unsubscribe()
    unsubscribe()
    fanout.emit(2)
    assert heard == [1] and len(fanout) == 0 and fanout.errors == 0


@pytest.mark.parametrize("value", [1, 2.5, np.float32(0.5), np.int64(3), np.float64(1e-9)])
def test_positive_takes_python_and_numpy_numbers(value: float) -> None:
    assert positive(value, "rate_hz") == float(value)
    assert non_negative(value, "noise_m") == float(value)


@pytest.mark.parametrize("value", [0, -1.0, float("nan"), float("inf"), True, "1", None, np.array([1.0])])
def test_positive_refuses_naming_the_value(value: object) -> None:
    with pytest.raises(KeyError, match="rate_hz must be a finite number > 0"):
        positive(value, "rate_hz", KeyError)


def test_non_negative_takes_zero_but_not_less() -> None:
    assert non_negative(0, "noise_m") == 0.0
    with pytest.raises(ValueError, match=r"noise_m must be a finite number >= 0, got -0\.1"):
        non_negative(-0.1, "noise_m")
    with pytest.raises(ValueError, match="noise_m must be a finite number >= 0, got False"):
        non_negative(False, "noise_m")
