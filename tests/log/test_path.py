"""Log path templates: {name} and {time} are filled in, anything else is refused."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone
from pathlib import Path

import pytest

from gcs.log.path import expand_log_path, template_problems

MOMENT = datetime(2024, 1, 31, 14, 25, 1, tzinfo=UTC)


def test_name_and_time_are_filled_in() -> None:
    assert expand_log_path("logs/{name}-{time}.mcap", "sim-search", MOMENT) == Path("logs/sim-search-20240131T142501Z.mcap")


def test_time_is_written_in_utc() -> None:
    local = MOMENT.astimezone(timezone(timedelta(hours=2)))
    assert expand_log_path("{time}.mcap", "m", local) == Path("20240131T142501Z.mcap")


def test_the_name_is_made_safe_for_a_file_name() -> None:
    assert expand_log_path("logs/{name}.mcap", "lab run 3/../x", MOMENT) == Path("logs/lab_run_3_.._x.mcap")
    assert expand_log_path("{name}.mcap", "///", MOMENT) == Path("mission.mcap")


def test_a_path_without_placeholders_is_kept() -> None:
    assert expand_log_path("flight.mcap", "m", MOMENT) == Path("flight.mcap")


def test_now_is_the_default() -> None:
    assert expand_log_path("{time}", "m").name.endswith("Z")


@pytest.mark.parametrize(
    ("template", "problem"),
    [
        ("logs/{date}.mcap", "unknown placeholder '{date}' (allowed: {name}, {time})"),
        ("logs/{name!r}.mcap", "placeholder {name} takes no format or conversion"),
        ("logs/{name.mcap", "is not a valid path template (expected '}' before end of string); write a literal brace as '{{' or '}}'"),
        ("   ", "must not be empty"),
    ],
)
def test_bad_templates_are_named(template: str, problem: str) -> None:
    assert template_problems(template) == [problem]
    with pytest.raises(ValueError, match="log path"):
        expand_log_path(template, "m", MOMENT)


def test_naive_time_is_refused() -> None:
    with pytest.raises(ValueError, match="timezone-aware"):
        expand_log_path("{time}", "m", datetime(2024, 1, 1))
