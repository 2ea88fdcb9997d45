"""TickRecord: shapes are checked, JSON is strict, NaN survives the round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gcs.log.records import TickRecord, TickRecordFormatError
from gcs.log.schemas import TICK_SCHEMA
from tests.log.conftest import assert_same_tick, make_tick


def matches_schema(value: object, schema: dict, where: str = "$") -> list[str]:
    """The few JSON Schema keywords the log's schemas use: type, required, properties, items."""
    names = {"object": dict, "array": list, "string": str, "integer": int, "number": (int, float), "null": type(None), "boolean": bool}
    wanted = schema.get("type")
    types = [wanted] if isinstance(wanted, str) else (wanted or [])
    if types and not any(isinstance(value, names[name]) and not (name != "boolean" and isinstance(value, bool)) for name in types):
        return [f"{where}: {value!r} is not {types}"]
    problems: list[str] = []
    if isinstance(value, dict):
        problems += [f"{where}.{key}: missing" for key in schema.get("required", []) if key not in value]
        for key, sub in schema.get("properties", {}).items():
            if key in value:
                problems += matches_schema(value[key], sub, f"{where}.{key}")
    if isinstance(value, list) and "items" in schema:
        for index, item in enumerate(value):
            problems += matches_schema(item, schema["items"], f"{where}[{index}]")
    return problems


def test_json_round_trip_keeps_every_field_and_nan() -> None:
    rng = np.random.default_rng(1)
    for step in range(8):
        tick = make_tick(step, rng)
        text = json.dumps(tick.to_json_dict(), allow_nan=False)
        assert_same_tick(TickRecord.from_json_dict(json.loads(text)), tick)


def test_non_finite_values_are_written_as_null() -> None:
    tick = make_tick(0, np.random.default_rng(2))
    data = tick.to_json_dict()
    assert data["vehicles"][0]["position_m"]["y"] is None
    assert data["vehicles"][-1]["fitness"] is None
    assert data["global_best_position_m"] == {"x": None, "y": None, "z": None}
    assert data["global_best_fitness"] is None
    read = TickRecord.from_json_dict(data)
    assert np.isnan(read.positions_m[0, 1]) and np.isnan(read.fitness[-1]) and np.isnan(read.global_best_fitness)


def test_json_layout_is_one_object_per_vehicle() -> None:
    tick = make_tick(5, np.random.default_rng(3))
    data = tick.to_json_dict()
    assert [vehicle["id"] for vehicle in data["vehicles"]] == ["sim1", "sim2", "sim3"]
    second = data["vehicles"][1]
    assert second["position_m"] == dict(zip("xyz", tick.positions_m[1].tolist(), strict=True))
    assert second["setpoint_filtered_mps"] == dict(zip("xyz", tick.setpoints_filtered_mps[1].tolist(), strict=True))
    assert second["command"] == int(tick.commands[1])
    assert type(second["command"]) is int


def test_json_matches_the_published_schema() -> None:
    rng = np.random.default_rng(4)
    for step in (0, 1):
        assert matches_schema(make_tick(step, rng).to_json_dict(), TICK_SCHEMA) == []


def test_arrays_are_read_only_copies() -> None:
    positions = np.zeros((3, 3))
    tick = make_tick(1, np.random.default_rng(5))
    tick = TickRecord(**{**tick.__dict__, "positions_m": positions})
    positions[0, 0] = 9.0
    assert tick.positions_m[0, 0] == 0.0
    with pytest.raises(ValueError):
        tick.positions_m[0, 0] = 1.0


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("positions_m", np.zeros((2, 3)), "positions_m: expected shape (3, 3), got (2, 3)"),
        ("fitness", np.zeros(4), "fitness: expected shape (3,), got (4,)"),
        ("global_best_position_m", np.zeros(2), "global_best_position_m: expected shape (3,), got (2,)"),
        ("commands", np.zeros((3, 1)), "commands: expected shape (3,), got (3, 1)"),
    ],
)
def test_wrong_shapes_are_named(field: str, value: np.ndarray, message: str) -> None:
    tick = make_tick(1, np.random.default_rng(6))
    with pytest.raises(ValueError) as caught:
        TickRecord(**{**tick.__dict__, field: value})
    assert str(caught.value) == message


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda data: data.pop("step"), "missing field 'step'"),
        (lambda data: data["vehicles"][0].pop("position_m"), "missing field 'position_m'"),
        (lambda data: data.update(vehicles="none"), "vehicles: expected a list, got str"),
        (lambda data: data["vehicles"][1]["velocity_mps"].update(x="fast"), "bad value"),
    ],
)
def test_malformed_json_raises_a_format_error(damage, message: str) -> None:
    data = make_tick(1, np.random.default_rng(7)).to_json_dict()
    damage(data)
    with pytest.raises(TickRecordFormatError) as caught:
        TickRecord.from_json_dict(data)
    assert str(caught.value).startswith(message)
