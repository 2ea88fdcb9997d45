"""A small client of Foxglove's WebSocket protocol (the tests' stand-in for the Foxglove app).

Speaks the protocol's JSON control messages (``serverInfo``, ``advertise``,
``subscribe``) and its binary message-data frames (opcode 0x01, subscription
id u32, log time u64, payload, little-endian), and decodes protobuf payloads
with the FileDescriptorSet the server advertised, as Foxglove does.
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
from dataclasses import dataclass, field
from typing import Any

import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.message import Message

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
"""The protocol's names: foxglove-sdk 0.30 speaks the first (the second is its earlier name)."""
MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")


def protobuf_class(schema_name: str, file_descriptor_set: bytes) -> type[Message]:
    """The message class of ``schema_name`` built from a serialized FileDescriptorSet."""
    descriptors = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for file in descriptors.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


@dataclass
class Received:
    channel: dict[str, Any]
    log_time_ns: int
    payload: bytes


@dataclass
class FoxgloveClient:
    websocket: Any
    server_info: dict[str, Any]
    channels: dict[str, dict[str, Any]] = field(default_factory=dict)  # topic -> advertised channel
    received: list[Received] = field(default_factory=list)
    malformed: int = 0
    _subscriptions: dict[int, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    async def connect(cls, url: str, *, expected_topics: int, timeout_s: float = 5.0) -> FoxgloveClient:
        websocket = await websockets.connect(url, subprotocols=list(SUBPROTOCOLS), max_size=None)
        assert websocket.subprotocol in SUBPROTOCOLS
        info = json.loads(await asyncio.wait_for(websocket.recv(), timeout_s))
        assert info["op"] == "serverInfo", info
        client = cls(websocket, info)
        while len(client.channels) < expected_topics:
            message = json.loads(await asyncio.wait_for(websocket.recv(), timeout_s))
            if message["op"] == "advertise":
                client.channels.update({channel["topic"]: channel for channel in message["channels"]})
        return client

    async def subscribe_all(self) -> None:
        subscriptions = []
        for number, channel in enumerate(self.channels.values(), start=1):
            self._subscriptions[number] = channel
            subscriptions.append({"id": number, "channelId": channel["id"]})
        await self.websocket.send(json.dumps({"op": "subscribe", "subscriptions": subscriptions}))

    async def receive_until(self, done: asyncio.Future[Any], grace_s: float = 0.3) -> None:
        """Collect message data until ``done`` is done, and ``grace_s`` after."""
        while True:
            timeout_s = grace_s if done.done() else 0.2
            try:
                frame = await asyncio.wait_for(self.websocket.recv(), timeout_s)
            except TimeoutError:
                if done.done():
                    return
                continue
            except websockets.ConnectionClosed:
                return
            if isinstance(frame, str):
                continue  # control messages (status, unadvertise)
            if len(frame) < _HEADER.size or frame[0] != MESSAGE_DATA:
                self.malformed += 1
                continue
            _, subscription, log_time_ns = _HEADER.unpack_from(frame)
            self.received.append(Received(self._subscriptions[subscription], log_time_ns, bytes(frame[_HEADER.size :])))

    def decoded(self, topic: str) -> list[tuple[int, Any]]:
        """(log time, message) of everything received on ``topic``, decoded with its advertised schema."""
        channel = self.channels[topic]
        if channel["encoding"] == "protobuf":
            message_class = protobuf_class(channel["schemaName"], base64.b64decode(channel["schema"]))
            return [(item.log_time_ns, message_class.FromString(item.payload)) for item in self.received if item.channel is channel]
        return [(item.log_time_ns, json.loads(item.payload)) for item in self.received if item.channel is channel]

    async def close(self) -> None:
        await self.websocket.close()
