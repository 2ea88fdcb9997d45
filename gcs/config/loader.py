"""Load a mission file: YAML text -> :class:`MissionConfig`, or precise errors.

Every problem is one line that starts with the key path, e.g.::

    vehicles[1].driver: missing (required)
    algorithm.omga: unknown key (did you mean 'omega'?)
    goals.positions_m[0]: [3, 5, 9] is outside the arena [0,0,0]..[10,10,5]

All problems of a file are reported at once (as far as one pass can find
them) in a :class:`MissionFileError`; nothing is started from a bad file.
"""

from __future__ import annotations

import dataclasses
import difflib
import enum
import inspect
import types
import typing
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, TypeAdapter, ValidationError
from pydantic_core import ErrorDetails

from gcs.config.models import ArenaConfig, GoalsConfig, MissionConfig, TakeoffConfig, Vector3, VehicleConfig, rule_problems
from gcs.log.path import template_problems

Loc = tuple[str | int, ...]

_MAX_SHOWN_CHARS = 60
_MERGE_TAG = "tag:yaml.org,2002:merge"
_TOP_LEVEL = "(top level)"
_KNOWN_PATTERNS = {
    r"^[A-Za-z0-9_.-]+$": "may contain only letters, digits, '_', '.' and '-'",
}
_TYPE_ERRORS = {
    "model_type",
    "model_attributes_type",
    "dataclass_type",
    "dict_type",
    "list_type",
    "tuple_type",
    "string_type",
    "int_type",
    "int_parsing",
    "int_from_float",
    "float_type",
    "float_parsing",
    "bool_type",
    "bool_parsing",
    "enum",
    "literal_error",
    "none_required",
    "is_instance_of",
    "set_type",
}
_BOUNDS = {"greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="), "less_than": ("lt", "<"), "less_than_equal": ("le", "<=")}

_VECTOR = TypeAdapter(Vector3)


class MissionFileError(Exception):
    """A mission file that cannot be flown.

    ``problems`` has one line per problem, each starting with the key path;
    ``str(error)`` is the one-line heading (file and problem count) and
    :meth:`report` the heading followed by every problem. ``raw`` is the
    file's top-level mapping when it was read as YAML (``None`` otherwise),
    so further checks can look at the sections that are valid.
    """

    def __init__(self, problems: Iterable[str], source: str = "<string>", raw: dict[str, Any] | None = None) -> None:
        self.problems: list[str] = list(problems)
        self.source = source
        self.raw = raw
        super().__init__(self.heading)

    @property
    def heading(self) -> str:
        count = len(self.problems)
        return f"{self.source}: {count} problem{'s' if count != 1 else ''} in the mission file"

    def __str__(self) -> str:
        return self.heading

    def report(self) -> str:
        """The heading and every problem, one per indented line."""
        return "\n  ".join([self.heading + ":", *self.problems])


# --------------------------------------------------------------------------- YAML


class _DuplicateKeyError(Exception):
    def __init__(self, problem: str) -> None:
        super().__init__(problem)
        self.problem = problem


class UniqueKeyLoader(yaml.SafeLoader):
    """A SafeLoader that rejects a mapping with the same key twice, naming its path and lines."""

    _root: yaml.Node | None = None

    def construct_document(self, node: yaml.Node) -> Any:
        self._root = node
        return super().construct_document(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        first_seen: dict[Any, yaml.Node] = {}
        for key_node, _value_node in node.value:
            if key_node.tag == _MERGE_TAG:
                continue
            key = self.construct_object(key_node, deep=True)
            try:
                earlier = first_seen.get(key)
            except TypeError:  # unhashable key: the base class reports it
                continue
            if earlier is not None:
                raise _DuplicateKeyError(self._duplicate_problem(node, key, key_node, earlier))
            first_seen[key] = key_node
        return super().construct_mapping(node, deep=deep)

    def _duplicate_problem(self, mapping: yaml.Node, key: Any, again: yaml.Node, first: yaml.Node) -> str:
        parts = _node_path(self._root, mapping) if self._root is not None else None
        where = _format_path([*(parts or []), str(key)])
        return (
            f"{where}: duplicate key (line {again.start_mark.line + 1}, column {again.start_mark.column + 1}; "
            f"first set on line {first.start_mark.line + 1})"
        )


def _node_path(root: yaml.Node, target: yaml.Node) -> list[str | int] | None:
    """The key path from ``root`` to ``target`` in a composed YAML tree."""
    stack: list[tuple[yaml.Node, list[str | int]]] = [(root, [])]
    visited: set[int] = set()
    while stack:
        node, parts = stack.pop()
        if node is target:
            return parts
        if id(node) in visited:
            continue
        visited.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for key_node, value_node in node.value:
                label = key_node.value if isinstance(key_node, yaml.ScalarNode) else "?"
                stack.append((value_node, [*parts, str(label)]))
        elif isinstance(node, yaml.SequenceNode):
            stack.extend((item, [*parts, index]) for index, item in enumerate(node.value))
    return None


def _yaml_problem(error: yaml.YAMLError) -> str:
    if not isinstance(error, yaml.MarkedYAMLError):
        return f"invalid YAML: {error}"
    problem, context = error.problem, error.context
    if problem and context and context.startswith("while") and error.context_mark is not None:
        text = f"{problem} ({context} started on line {error.context_mark.line + 1})"
    elif problem and context:
        text = f"{context}, {problem}"
    else:
        text = problem or context or "the text is not valid YAML"
    mark = error.problem_mark or error.context_mark
    if mark is None:
        return f"invalid YAML: {text}"
    return f"line {mark.line + 1}, column {mark.column + 1}: invalid YAML: {text}"


def _read_yaml(text: str, source: str) -> dict[str, Any]:
    try:
        data = yaml.load(text, Loader=UniqueKeyLoader)
    except _DuplicateKeyError as error:
        raise MissionFileError([error.problem], source) from None
    except yaml.YAMLError as error:
        raise MissionFileError([_yaml_problem(error)], source) from None
    if data is None:
        raise MissionFileError(["the file is empty; expected a mapping with at least arena, vehicles and goals"], source)
    if not isinstance(data, dict):
        raise MissionFileError(
            [f"{_TOP_LEVEL}: expected a mapping of mission keys (arena, vehicles, goals, ...), got {_kind(data)}"], source
        )
    return data


# --------------------------------------------------------------------------- paths and values


def _format_path(parts: Iterable[str | int]) -> str:
    text = ""
    for part in parts:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += f".{part}" if text else str(part)
    return text or _TOP_LEVEL


def _num(value: float) -> str:
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return repr(value) if isinstance(value, float) else str(value)


def _kind(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    return _show(value)


def _show(value: Any) -> str:
    """``value`` the way the user wrote it in YAML, shortened."""
    if value is None:
        text = "null"
    elif isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, (int, float)):
        text = _num(value)
    elif isinstance(value, str):
        text = repr(value)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(_show(item) for item in value) + "]"
    elif isinstance(value, dict):
        text = "a mapping"
    else:
        text = str(value)
    return text if len(text) <= _MAX_SHOWN_CHARS else text[: _MAX_SHOWN_CHARS - 3] + "..."


def _point(point: Iterable[float]) -> str:
    return "[" + ", ".join(_num(value) for value in point) + "]"


def _box(low: Iterable[float], high: Iterable[float]) -> str:
    return "[" + ",".join(_num(v) for v in low) + "]..[" + ",".join(_num(v) for v in high) + "]"


# --------------------------------------------------------------------------- the model's shape


def _unwrap(annotation: Any) -> Any:
    """``annotation`` without ``Annotated`` and without an optional ``None``."""
    while True:
        origin = typing.get_origin(annotation)
        if origin is typing.Annotated:
            annotation = typing.get_args(annotation)[0]
        elif origin in (typing.Union, types.UnionType):
            members = [arg for arg in typing.get_args(annotation) if arg is not type(None)]
            if len(members) != 1:
                return annotation
            annotation = members[0]
        else:
            return annotation


def _is_model(annotation: Any) -> bool:
    """A mapping section: a pydantic model or a dataclass pydantic validates (``mocap.zenoh``)."""
    return inspect.isclass(annotation) and (issubclass(annotation, BaseModel) or dataclasses.is_dataclass(annotation))


def _model_fields(model: type) -> dict[str, Any]:
    """Field name -> annotation of a model or dataclass (``_is_model``)."""
    if issubclass(model, BaseModel):
        return {name: field.annotation for name, field in model.model_fields.items()}
    if not dataclasses.is_dataclass(model):
        return {}
    hints = typing.get_type_hints(model, include_extras=True)
    return {field.name: hints[field.name] for field in dataclasses.fields(model)}


def _annotation_at(loc: Loc) -> Any:
    """The type the model expects at ``loc``, or ``None`` when unknown."""
    annotation: Any = MissionConfig
    for part in loc:
        annotation = _unwrap(annotation)
        origin = typing.get_origin(annotation)
        args = typing.get_args(annotation)
        if isinstance(part, str) and _is_model(annotation):
            fields = _model_fields(annotation)
            if part not in fields:
                return None
            annotation = fields[part]
        elif isinstance(part, int) and origin is list:
            annotation = args[0]
        elif isinstance(part, int) and origin is tuple and args:
            annotation = args[0] if args[-1] is Ellipsis else (args[part] if part < len(args) else None)
        elif origin is dict and len(args) == 2:
            annotation = args[1]
        else:
            return None
    return _unwrap(annotation)


def _choices(annotation: Any) -> list[str] | None:
    if inspect.isclass(annotation) and issubclass(annotation, enum.Enum):
        return [str(member.value) for member in annotation]
    if typing.get_origin(annotation) is Literal:
        return [str(arg) for arg in typing.get_args(annotation)]
    return None


def _vector_length(annotation: Any) -> int | None:
    args = typing.get_args(annotation)
    if typing.get_origin(annotation) is tuple and args and Ellipsis not in args:
        return len(args)
    return None


def _expected(annotation: Any) -> str | None:
    """What the model wants at a place, in words."""
    length = _vector_length(annotation)
    if length is not None:
        return f"a list of {length} numbers"
    choices = _choices(annotation)
    if choices is not None:
        return "one of " + ", ".join(repr(choice) for choice in choices)
    origin = typing.get_origin(annotation)
    if origin is list:
        item = _unwrap(typing.get_args(annotation)[0])
        item_length = _vector_length(item)
        if item_length is not None:
            return "a list of [x, y, z] points" if item_length == 3 else f"a list of {item_length}-number lists"
        return "a list of mappings" if _is_model(item) else "a list"
    if origin is tuple and typing.get_args(annotation)[-1:] == (Ellipsis,):  # a list of any length, kept as a tuple
        return "a list"
    if origin is dict or _is_model(annotation):
        return "a mapping"
    simple = {bool: "true or false", int: "a whole number", float: "a number", str: "text"}
    return simple.get(annotation) if not origin else None


_FALLBACK_EXPECTED = {
    "int_type": "a whole number",
    "int_parsing": "a whole number",
    "int_from_float": "a whole number",
    "float_type": "a number",
    "float_parsing": "a number",
    "bool_type": "true or false",
    "bool_parsing": "true or false",
    "string_type": "text",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
    "dataclass_type": "a mapping",
}


def _field_names(loc: Loc) -> list[str]:
    annotation = _annotation_at(loc)
    return list(_model_fields(annotation)) if _is_model(annotation) else []


def _section_homes() -> dict[str, list[str]]:
    """Field name -> the mapping sections (not list entries) that have a field of that name."""
    homes: dict[str, list[str]] = {}
    pending: list[tuple[type, str]] = [(MissionConfig, "")]
    while pending:
        model, prefix = pending.pop()
        for name, field_annotation in _model_fields(model).items():
            homes.setdefault(name, []).append(prefix)
            annotation = _unwrap(field_annotation)
            if _is_model(annotation):
                pending.append((annotation, f"{prefix}.{name}" if prefix else name))
    return homes


_HOMES = _section_homes()


def _unknown_key(loc: Loc) -> str:
    key = str(loc[-1])
    allowed = _field_names(loc[:-1])
    match = difflib.get_close_matches(key, allowed, n=1, cutoff=0.6)
    if match:
        return f"unknown key (did you mean {match[0]!r}?)"
    in_list_entry = any(isinstance(part, int) for part in loc[:-1])  # an entry's own keys (a vehicle's, an obstacle's): no section is meant
    homes = [] if in_list_entry and allowed else sorted(home for home in _HOMES.get(key, []) if home != _format_path(loc[:-1]))
    if homes:
        places = " or ".join(repr(home) if home else "the top level" for home in homes)
        return f"unknown key here (it belongs under {places})" if homes[0] else f"unknown key here (it belongs at {places})"
    if allowed:
        return f"unknown key (allowed: {', '.join(allowed)})"
    return "unknown key"


def _with_suggestion(text: str, value: Any, choices: list[str] | None) -> str:
    if isinstance(value, str) and choices:
        lowered = {choice.lower(): choice for choice in choices}
        match = difflib.get_close_matches(value.lower(), list(lowered), n=1, cutoff=0.6)
        if match:
            return f"{text} (did you mean {lowered[match[0]]!r}?)"
    return text


# --------------------------------------------------------------------------- pydantic errors


def _describe(error: ErrorDetails) -> str | None:
    """One problem line for one pydantic error; ``None`` for a rule error the checks below cover."""
    loc: Loc = tuple(error["loc"])
    kind: str = error["type"]
    value = error.get("input")
    ctx: dict[str, Any] = error.get("ctx") or {}
    path = _format_path(loc)

    if kind == "missing" and loc and isinstance(loc[-1], int):
        length = _vector_length(_annotation_at(loc[:-1]))
        if length is not None:
            return f"{_format_path(loc[:-1])}: expected a list of {length} numbers, got {_kind(value)}"
    if kind == "missing":
        return f"{path}: missing (required)"
    if kind in ("extra_forbidden", "unexpected_keyword_argument"):  # a model's unknown key, a dataclass's
        return f"{path}: {_unknown_key(loc)}"
    if kind == "invalid_key":
        return f"{_format_path(loc[:-1])}: key {_show(loc[-1])} must be text"
    if kind in _TYPE_ERRORS:
        annotation = _annotation_at(loc)
        expected = _expected(annotation) or _FALLBACK_EXPECTED.get(kind) or error["msg"].removeprefix("Input should be ")
        return _with_suggestion(f"{path}: expected {expected}, got {_kind(value)}", value, _choices(annotation))
    if kind in _BOUNDS:
        key, symbol = _BOUNDS[kind]
        return f"{path}: must be {symbol} {_show(ctx.get(key))}, got {_show(value)}"
    if kind in ("too_short", "too_long"):
        length = _vector_length(_annotation_at(loc))
        if length is not None:
            return f"{path}: expected a list of {length} numbers, got {_kind(value)}"
        limit = ctx.get("min_length" if kind == "too_short" else "max_length")
        actual = ctx.get("actual_length")
        got = "an empty list" if actual == 0 else f"{actual}"
        word = "least" if kind == "too_short" else "most"
        return f"{path}: must have at {word} {limit} item{'s' if limit != 1 else ''}, got {got}"
    if kind == "string_too_short":
        limit = ctx.get("min_length", 1)
        return f"{path}: must not be empty" if limit == 1 else f"{path}: must be at least {limit} characters, got {_show(value)}"
    if kind == "string_too_long":
        return f"{path}: must be at most {ctx.get('max_length')} characters, got {_show(value)}"
    if kind == "string_pattern_mismatch":
        pattern = str(ctx.get("pattern", ""))
        rule = _KNOWN_PATTERNS.get(pattern, f"must match the pattern {pattern}")
        return f"{path}: {rule}, got {_show(value)}"
    if kind == "finite_number":
        return f"{path}: must be a finite number, got {_show(value)}"
    if kind == "value_error":
        return None
    message = str(error["msg"])
    return f"{path}: {message[:1].lower()}{message[1:]}, got {_show(value)}"


def _rule_lines(error: ErrorDetails) -> list[str]:
    """A model's cross-field rule failure: one problem per line, each naming its key path.

    A model's rule names the whole path itself; a section's own check (a
    dataclass's ``__post_init__``, which names only its field) gets the
    section's path put in front.
    """
    lines = str(error["msg"]).removeprefix("Value error, ").splitlines()
    section = _format_path(error["loc"]) if error["loc"] else ""
    if not section:
        return lines
    return [line if line.startswith((f"{section}.", f"{section}:")) else f"{section}.{line}" for line in lines]


# --------------------------------------------------------------------------- cross-field rules


def _valid_or_none(model: type[BaseModel], value: Any) -> Any:
    try:
        return model.model_validate(value)
    except ValidationError:
        return None


def _section_rule_problems(raw: dict[str, Any]) -> list[str]:
    """The mission's cross-field rules on whichever sections validate on their own."""
    arena = _valid_or_none(ArenaConfig, raw.get("arena"))
    if arena is None:
        return []
    vehicles_raw = raw.get("vehicles")
    vehicles = [
        (index, _valid_or_none(VehicleConfig, item)) for index, item in enumerate(vehicles_raw if isinstance(vehicles_raw, list) else [])
    ]
    return rule_problems(
        arena,
        _valid_or_none(GoalsConfig, raw.get("goals")),
        [(index, vehicle) for index, vehicle in vehicles if vehicle is not None],
        _valid_or_none(TakeoffConfig, raw.get("takeoff", {})),
    )


def _template_problems(raw: dict[str, Any]) -> list[str]:
    """``log.path`` placeholders, checked before validation so they join the other problems."""
    log_section = raw.get("log")
    log_path = log_section.get("path") if isinstance(log_section, dict) else None
    return [f"log.path: {problem}" for problem in template_problems(log_path)] if isinstance(log_path, str) else []


# --------------------------------------------------------------------------- public API


def _unique(lines: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(lines))


def parse_mission(text: str, source: str = "<string>") -> MissionConfig:
    """Validate mission YAML ``text``; ``source`` names it in errors.

    Raises :class:`MissionFileError` listing every problem found.
    """
    raw = _read_yaml(text, source)
    template_problems_found = _template_problems(raw)
    try:
        mission = MissionConfig.model_validate(raw)
    except ValidationError as error:
        errors = error.errors(include_url=False)
        problems = [line for line in map(_describe, errors) if line is not None]
        for item in errors:
            if item["type"] == "value_error":
                problems += _rule_lines(item)
        problems += _section_rule_problems(raw)
        raise MissionFileError(_unique(problems + template_problems_found), source, raw) from None
    if template_problems_found:
        raise MissionFileError(template_problems_found, source, raw)
    return mission


def load_mission(path: str | Path) -> MissionConfig:
    """Read and validate the mission file at ``path``.

    Raises :class:`MissionFileError` for a missing or unreadable file, bad
    YAML, or a mission that does not validate.
    """
    file_path = Path(path)
    source = str(file_path)
    try:
        raw_bytes = file_path.read_bytes()
    except FileNotFoundError:
        raise MissionFileError(["file not found"], source) from None
    except IsADirectoryError:
        raise MissionFileError(["is a directory, expected a mission YAML file"], source) from None
    except PermissionError:
        raise MissionFileError(["cannot read the file: permission denied"], source) from None
    except OSError as error:
        raise MissionFileError([f"cannot read the file: {error.strerror or error}"], source) from None
    try:
        text = raw_bytes.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise MissionFileError([f"not a UTF-8 text file (undecodable byte at offset {error.start})"], source) from None
    return parse_mission(text, source)


__all__ = ["MissionFileError", "UniqueKeyLoader", "load_mission", "parse_mission"]
