"""A mission file as JSON-ready values with its secrets taken out: what leaves the GCS (flight log, remote consoles).

Every value under a key in :data:`SECRET_KEYS`, at any depth (today the
Zenoh ``password`` of ``mocap.zenoh``, ``console.zenoh`` and
``algorithm.decentralised.zenoh``), becomes
``None``: its presence stays visible (authentication was configured), its
value does not. Credentials files and TLS keys are paths, kept as paths.
"""

from __future__ import annotations

from typing import Any

from gcs.config.models import MissionConfig

SECRET_KEYS = frozenset({"password"})
"""Keys whose values never leave the GCS."""


def without_secrets(value: Any) -> Any:
    """``value`` (plain JSON-like data) with the value of every secret key, at any depth, replaced by ``None``."""
    if isinstance(value, dict):
        return {key: None if key in SECRET_KEYS and item is not None else without_secrets(item) for key, item in value.items()}
    if isinstance(value, list):
        return [without_secrets(item) for item in value]
    return value


def public_record(config: MissionConfig) -> dict[str, Any]:
    """The mission file as JSON-ready values, every secret replaced by ``None``."""
    record: dict[str, Any] = without_secrets(config.model_dump(mode="json"))
    return record


TRANSPORT_SECTIONS = (("mocap", "zenoh"), ("console", "zenoh"), ("console", "operators"), ("algorithm", "decentralised", "zenoh"))
"""The parts of a mission that open Zenoh sessions (key paths): a reader of a public record never opens them."""


def without_path(record: dict[str, Any], path: tuple[str, ...]) -> dict[str, Any]:
    """``record`` with the key at ``path`` left out (copies along the path only; absent paths change nothing)."""
    head, *rest = path
    if not rest:
        return {name: value for name, value in record.items() if name != head}
    part = record.get(head)
    return {**record, head: without_path(part, tuple(rest))} if isinstance(part, dict) else record


def config_of_public_record(record: dict[str, Any]) -> MissionConfig:
    """A :class:`MissionConfig` again from a :func:`public_record` (a flight log's, a remote GCS's).

    The Zenoh sessions' settings (:data:`TRANSPORT_SECTIONS`) go back to their
    defaults: their secrets were taken out, their credentials and certificate
    files live on the GCS's machine, and whoever reads the record (a replay, a
    remote console) never opens those sessions. Raises ``ValueError`` (pydantic's
    ``ValidationError``) when the rest is not a valid mission.
    """
    readable = record
    for path in TRANSPORT_SECTIONS:
        readable = without_path(readable, path)
    return MissionConfig.model_validate(readable)
