"""Checks for a vehicle's ``options`` mapping in the mission file, shared by the drivers.

A driver declares its options as a frozen dataclass and one checker per
field; :func:`parse_options` refuses unknown keys and wraps every refusal in
the driver's config error, naming the key (``cf1: options.stream_rate_hz:
must be within 4..100, got 2``). The checkers raise ``TypeError`` or
``ValueError`` with what was expected.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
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
) -> Options:
    """``options`` checked key by key into ``options_type``; the first bad key raises ``error_type``."""
    if not isinstance(options, Mapping):
        raise error_type(vehicle_id, f"options: expected a mapping, got {options!r}")
    known = tuple(item.name for item in fields(options_type))  # type: ignore[arg-type]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise error_type(vehicle_id, f"options.{unknown[0]}: unknown option; known: {', '.join(known)}")
    values = {}
    for key, value in options.items():
        try:
            values[key] = checkers[key](value)
        except (TypeError, ValueError) as error:
            raise error_type(vehicle_id, f"options.{key}: {error}") from None
    return options_type(**values)


def number(value: Any, low: float, high: float) -> float:
    """A finite number (not a boolean) within ``low..high``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise TypeError(f"expected a finite number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"must be within {low:g}..{high:g}, got {value!r}")
    return float(value)


def integer(value: Any, low: int, high: int) -> int:
    """A whole number (not a boolean) within ``low..high``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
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
