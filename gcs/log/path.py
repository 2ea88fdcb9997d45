"""Fill in the ``{name}`` and ``{time}`` placeholders of a flight-log path."""

from __future__ import annotations

import re
import string
from datetime import UTC, datetime
from pathlib import Path

PLACEHOLDERS: tuple[str, ...] = ("name", "time")
"""The placeholders a log path may contain."""

TIME_FORMAT = "%Y%m%dT%H%M%SZ"
"""How ``{time}`` is written: UTC, e.g. ``20240131T142501Z``."""

_UNSAFE_FILE_CHARACTERS = re.compile(r"[^A-Za-z0-9_.-]+")


def template_problems(template: str) -> list[str]:
    """What is wrong with a log path template, as short sentences (empty if fine)."""
    try:
        fields = [item[1:] for item in string.Formatter().parse(template)]
    except ValueError as error:
        return [f"is not a valid path template ({error}); write a literal brace as '{{{{' or '}}}}'"]
    problems: list[str] = []
    for field_name, format_spec, conversion in fields:
        if field_name is None:
            continue
        if field_name not in PLACEHOLDERS:
            shown = "{" + field_name + "}"
            problems.append(f"unknown placeholder {shown!r} (allowed: {{name}}, {{time}})")
        elif format_spec or conversion:
            problems.append(f"placeholder {{{field_name}}} takes no format or conversion")
    if not template.strip():
        problems.append("must not be empty")
    return problems


def safe_file_part(text: str) -> str:
    """``text`` with every run of characters unsafe in a file name replaced by ``_``."""
    cleaned = _UNSAFE_FILE_CHARACTERS.sub("_", text).strip("._")
    return cleaned or "mission"


def expand_log_path(template: str, mission_name: str, now_utc: datetime | None = None) -> Path:
    """The log file path for ``template`` (``LogConfig.path``).

    ``{name}`` becomes the mission name made safe for a file name, ``{time}``
    the UTC time ``now_utc`` (default: now) as :data:`TIME_FORMAT`. Raises
    ``ValueError`` naming the problem for a template with other placeholders.
    """
    problems = template_problems(template)
    if problems:
        raise ValueError(f"log path {template!r}: " + "; ".join(problems))
    moment = now_utc if now_utc is not None else datetime.now(UTC)
    if moment.tzinfo is None:
        raise ValueError("now_utc must be timezone-aware (UTC)")
    stamp = moment.astimezone(UTC).strftime(TIME_FORMAT)
    return Path(template.format(name=safe_file_part(mission_name), time=stamp))
