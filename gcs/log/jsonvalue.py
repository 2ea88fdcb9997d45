"""Turn anything a record holds into strict JSON values.

Strict JSON has no NaN or infinity, so non-finite floats become ``null``;
numpy scalars and arrays become Python numbers and lists, enums their values.
Nothing here raises: an object of an unknown type is written as its ``str``.
"""

from __future__ import annotations

import dataclasses
import enum
import logging
import math
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def finite_or_none(array: np.ndarray) -> list[Any]:
    """``array`` as nested lists of floats, with every non-finite entry ``None``."""
    values = np.asarray(array, dtype=float)
    entries = values.astype(object)
    entries[~np.isfinite(values)] = None
    return entries.tolist()


def json_value(value: Any) -> Any:
    """``value`` made of dicts, lists, str, int, finite float, bool and None only."""
    if value is None or (isinstance(value, (bool, str, int)) and not isinstance(value, enum.Enum)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, enum.Enum):
        return json_value(value.value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            return finite_or_none(value.real if value.dtype.kind == "c" else value)
        return json_value(value.tolist())
    if isinstance(value, np.generic):
        return json_value(value.item())
    if isinstance(value, Mapping):
        return {str(key): json_value(item) for key, item in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [json_value(item) for item in value]
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {item.name: json_value(getattr(value, item.name)) for item in dataclasses.fields(value)}
    if isinstance(value, PurePath):
        return str(value)
    log.debug("writing %s value as text: %r", type(value).__name__, value)
    return str(value)
