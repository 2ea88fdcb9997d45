"""Checks for a vehicle's ``options`` mapping in the mission file, shared by the drivers.

A driver declares its options as a frozen dataclass and one checker per
field; :func:`parse_options` checks every key and raises the driver's config
error listing every problem, one line each, each naming its key
(``cf1: options.stream_rate_hz: must be within 4..100, got 2``); an unknown
key gets a suggestion (``options.stream_rate: unknown option (did you mean
'stream_rate_hz'?)``). The checkers raise ``TypeError`` or ``ValueError``
with what was expected.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import fields
from typing import Any, TypeVar

Options = TypeVar("Options")
Checker = Callable[[Any], Any]


def parse_options(
    vehicle_id: str,
    options: Any,
    options_type: type[Options],
    checkers: Mapping[str, Checker],
    error_type: Callable[[str, str], Exception],
    earlier_problems: Sequence[str] = (),
) -> Options:
    """``options`` checked key by key into ``options_type``.

    Any problem raises ``error_type(vehicle_id, lines)``: ``earlier_problems``
    (the address, say) and then one line per bad key, joined by newlines.
    """
    problems = list(earlier_problems)
    values: dict[str, Any] = {}
    if not isinstance(options, Mapping):
        problems.append(f"options: expected a mapping, got {options!r}")
    else:
        values, option_lines = checked_values(options, options_type, checkers)
        problems += option_lines
    if problems:
        raise error_type(vehicle_id, "\n".join(problems))
    return options_type(**values)


def checked_values(options: Mapping[Any, Any], options_type: type, checkers: Mapping[str, Checker]) -> tuple[dict[str, Any], list[str]]:
    """The checked values of ``options`` and one problem line per unknown or bad key."""
    known = tuple(item.name for item in fields(options_type))
    values: dict[str, Any] = {}
    problems: list[str] = []
    for key, value in options.items():
        if key not in known:
            problems.append(f"options.{key}: {unknown_option(key, known)}")
            continue
        try:
            values[key] = checkers[key](value)
        except (TypeError, ValueError) as error:
            problems.append(f"options.{key}: {error}")
    return values, problems


def unknown_option(key: Any, known: Sequence[str]) -> str:
    """What is wrong with an unknown option ``key``: a close known name, or the known names."""
    match = difflib.get_close_matches(str(key), list(known), n=1, cutoff=0.6)
    if match:
        return f"unknown option (did you mean {match[0]!r}?)"
    return f"unknown option; known: {', '.join(known)}"


def number(value: Any, low: float, high: float) -> float:
    """A finite number (not a boolean) within ``low..high``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise TypeError(f"expected a finite number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"must be within {low:g}..{high:g}, got {value!r}")
    return float(value)


def integer(value: Any, low: int, high: int) -> int:
    """A whole number (not a boolean) within ``low..high``."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"expected an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"must be within {low}..{high}, got {value!r}")
    return int(value)


def boolean(value: Any) -> bool:
    if not isinstance(value, bool):
        raise TypeError(f"expected true or false, got {value!r}")
    return value


def choice(value: Any, choices: tuple[str, ...]) -> str:
    if value not in choices:
        raise TypeError(f"expected one of {', '.join(choices)}, got {value!r}")
    return value


def vector3(value: Any) -> tuple[float, float, float]:
    """Three numbers (world ENU metres)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise TypeError(f"expected 3 numbers (world ENU metres), got {value!r}")
    return tuple(number(item, -1e6, 1e6) for item in value)  # type: ignore[return-value]


def parameter_values(value: Any, name_ok: Callable[[str], bool], names_are: str) -> dict[str, float]:
    """A mapping of firmware parameter names (each passing ``name_ok``; ``names_are`` says what
    they must look like) to numbers."""
    if not isinstance(value, Mapping):
        raise TypeError(f"expected a mapping of parameter names to numbers, got {value!r}")
    checked = {}
    for name, raw in value.items():
        if not isinstance(name, str) or not name_ok(name):
            raise TypeError(f"parameter names are {names_are}, got {name!r}")
        try:
            checked[name] = number(raw, -1e9, 1e9)
        except (TypeError, ValueError) as error:
            raise TypeError(f"{name}: {error}") from None
    return checked
