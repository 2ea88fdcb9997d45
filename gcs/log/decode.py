"""Turn one stored MCAP message into JSON values: JSON messages, and protobuf messages by the schema they carry.

A protobuf schema record holds a ``FileDescriptorSet`` (as Foxglove's
schemas are written), so its messages decode with no generated code.
(The ``protobuf`` package is optional: without it such topics are reported, not decoded.)
Messages in another encoding have no decoder here (:func:`message_decoder`
returns ``None`` and says why).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from functools import lru_cache
from typing import Any

try:  # optional: only logs with protobuf-encoded topics (Foxglove's schemas) need it
    from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory  # type: ignore[import-untyped]
except ImportError:  # pragma: no cover - protobuf is installed wherever Foxglove's schemas are
    descriptor_pb2 = None

Decoder = Callable[[bytes], Any]


class UndecodableMessage(ValueError):
    """A message whose bytes do not decode under its encoding; the message says why."""


def _json(data: bytes) -> Any:
    try:
        return json.loads(data)
    except (UnicodeDecodeError, ValueError) as error:
        raise UndecodableMessage(f"not JSON ({error})") from error


@lru_cache(maxsize=64)
def _protobuf_class(schema_name: str, schema_data: bytes) -> Any:
    files = descriptor_pb2.FileDescriptorSet.FromString(schema_data).file
    pool = descriptor_pool.DescriptorPool()
    pending = list(files)
    while pending:  # a file can be added only after the files it imports
        added = []
        for file in pending:
            try:
                pool.Add(file)
            except TypeError:
                continue
            added.append(file)
        if not added:
            raise UndecodableMessage(f"protobuf schema {schema_name}: its files import files it does not carry")
        pending = [file for file in pending if file not in added]
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _protobuf_decoder(schema_name: str, schema_data: bytes) -> Decoder:
    message_class = _protobuf_class(schema_name, schema_data)

    def decode(data: bytes) -> Any:
        try:
            message = message_class.FromString(data)
        except Exception as error:
            raise UndecodableMessage(f"not a {schema_name} protobuf message ({error})") from error
        return json_format.MessageToDict(message, preserving_proto_field_name=True)

    return decode


def message_decoder(message_encoding: str, schema_name: str, schema_encoding: str, schema_data: bytes) -> Decoder | str:
    """A decoder for messages of this channel, or the reason there is none."""
    if message_encoding == "json":
        return _json
    if message_encoding == "protobuf" and schema_encoding == "protobuf":
        if descriptor_pb2 is None:
            return "protobuf messages need the protobuf package (pip install protobuf)"
        try:
            return _protobuf_decoder(schema_name, schema_data)
        except UndecodableMessage as error:
            return str(error)
        except Exception as error:  # noqa: BLE001 - a schema that is not a FileDescriptorSet fails in protobuf's own ways
            return f"protobuf schema {schema_name} cannot be read ({type(error).__name__}: {error})"
    return f"message encoding {message_encoding or 'none'!r} is not one this reader decodes (json, protobuf)"
