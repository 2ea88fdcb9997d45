"""The MAVLink parameter protocol, for the parameters a mission file sets.

PARAM_REQUEST_READ / PARAM_SET are answered with PARAM_VALUE; a request
without an answer is repeated like a command. Integer parameters travel
bytewise on PX4 (the int32 bits in the float) and cast on ArduPilot; the
vehicle's AUTOPILOT_VERSION capabilities say which, when it sent them.
"""

from __future__ import annotations

import asyncio
import math
import struct
from collections.abc import Callable

from drivers.errors import CommandTimeout
from drivers.mavlink.commands import CommandTarget
from drivers.mavlink.dialect import mavlink
from drivers.mavlink.errors import ParameterRejected
from sim.kernel.clock import Clock, ClockTimeout, wait_for

_INTEGER_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8,
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_UINT32,
    mavlink.MAV_PARAM_TYPE_INT32,
}


def decode_value(raw: float, param_type: int, bytewise: bool) -> float:
    if bytewise and param_type in _INTEGER_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", raw))[0])
    return float(raw)


def encode_value(value: float, param_type: int, bytewise: bool) -> float:
    if bytewise and param_type in _INTEGER_TYPES:
        return struct.unpack("<f", struct.pack("<i", round(value)))[0]
    return float(value)


def _name(raw: object) -> str:
    if isinstance(raw, bytes):
        return raw.split(b"\0", 1)[0].decode("ascii", "replace")
    return str(raw).split("\0", 1)[0]


class ParamClient:
    """Reads and writes one vehicle's parameters."""

    def __init__(
        self,
        vehicle_id: str,
        target: CommandTarget,
        clock: Clock,
        send: Callable[[object], None],
        bytewise: Callable[[], bool],
        timeout_s: float,
        retries: int,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.target = target
        self.clock = clock
        self._send = send
        self._bytewise = bytewise
        self.timeout_s = timeout_s
        self.retries = retries
        self.values: dict[str, float] = {}
        self.types: dict[str, int] = {}
        self._waiting: dict[str, asyncio.Future] = {}

    def on_param_value(self, message) -> None:
        name = _name(message.param_id)
        value = decode_value(message.param_value, message.param_type, self._bytewise())
        self.values[name] = value
        self.types[name] = message.param_type
        future = self._waiting.get(name)
        if future is not None and not future.done():
            future.set_result(value)

    async def get(self, name: str) -> float:
        """The parameter's value as the vehicle reports it."""
        request = mavlink.MAVLink_param_request_read_message(self.target.system_id, self.target.component_id, name.encode("ascii"), -1)
        return await self._exchange(name, request, f"read parameter {name}")

    async def set(self, name: str, value: float) -> float:
        """Set a parameter; returns the value the vehicle confirms, raises if it kept another."""
        if name not in self.types:
            await self.get(name)
        param_type = self.types[name]
        raw = encode_value(value, param_type, self._bytewise())
        request = mavlink.MAVLink_param_set_message(self.target.system_id, self.target.component_id, name.encode("ascii"), raw, param_type)
        confirmed = await self._exchange(name, request, f"set parameter {name}")
        if not math.isclose(confirmed, value, rel_tol=1e-6, abs_tol=1e-6):
            raise ParameterRejected(self.vehicle_id, name, value, confirmed)
        return confirmed

    async def _exchange(self, name: str, request, what: str) -> float:
        loop = asyncio.get_running_loop()
        for _ in range(self.retries + 1):
            future = loop.create_future()
            self._waiting[name] = future
            self._send(request)
            try:
                return await wait_for(self.clock, future, self.timeout_s)
            except ClockTimeout:
                continue
            finally:
                self._waiting.pop(name, None)
        raise CommandTimeout(self.vehicle_id, what, self.timeout_s * (self.retries + 1))
