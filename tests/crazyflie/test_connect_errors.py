"""A missing Crazyradio, a bad URI, an unreachable vehicle: one typed line each, no cflib tracebacks."""

from __future__ import annotations

import logging
import socket

import pytest

from drivers.base import DriverContext, VehicleSpec
from drivers.crazyflie.driver import CrazyflieDriver
from drivers.crazyflie.errors import NoLinkDriver, RadioNotFound, VehicleUnreachable
from drivers.crazyflie.failures import connect_failure, first_line
from drivers.errors import CommandTimeout, LinkLost
from drivers.state import LinkState
from sim.kernel.clock import SimClock

RADIO_URI = "radio://0/80/2M/E7E7E7E701"
CFLIB_TRACEBACK = """Couldn't load link driver: Cannot find a Crazyradio Dongle

Traceback (most recent call last):
  File "cflib/drivers/crazyradio.py", line 124, in __init__
IndexError: list index out of range
"""


def driver_for(address: str, toc_cache_dir) -> CrazyflieDriver:
    spec = VehicleSpec("cf1", "crazyflie", address, {"toc_cache_dir": str(toc_cache_dir)})
    return CrazyflieDriver(spec, DriverContext(clock=SimClock(realtime=True)))


def no_traceback_at_the_default_level(records: list[logging.LogRecord]) -> None:
    loud = [record for record in records if record.levelno >= logging.WARNING and record.name.startswith("cflib")]
    assert not loud, [record.getMessage()[:120] for record in loud]
    assert not any(record.exc_info or "Traceback" in record.getMessage() for record in records if record.levelno >= logging.WARNING)


async def test_no_crazyradio_is_one_line_naming_the_vehicle_and_the_dongle(toc_cache_dir, caplog) -> None:
    caplog.set_level(logging.WARNING)
    driver = driver_for(RADIO_URI, toc_cache_dir)
    with pytest.raises(RadioNotFound) as raised:
        await driver.connect(timeout_s=5.0)  # there is no Crazyradio on this machine
    assert str(raised.value) == f"cf1: no Crazyradio found for {RADIO_URI} (is the dongle plugged in?)"
    assert isinstance(raised.value, LinkLost) and raised.value.__cause__ is None
    assert driver.state.link_state is LinkState.DISCONNECTED
    no_traceback_at_the_default_level(caplog.records)
    await driver.close()


async def test_no_crazyflie_on_usb_is_one_line(toc_cache_dir, caplog) -> None:
    caplog.set_level(logging.WARNING)
    driver = driver_for("usb://0", toc_cache_dir)
    with pytest.raises(VehicleUnreachable) as raised:
        await driver.connect(timeout_s=5.0)
    assert str(raised.value) == "cf1: no Crazyflie found on usb://0 (is it plugged in by USB and switched on?)"
    no_traceback_at_the_default_level(caplog.records)
    await driver.close()


async def test_a_vehicle_that_never_answers_is_one_line_and_a_timeout(toc_cache_dir, caplog) -> None:
    caplog.set_level(logging.WARNING)
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    try:
        uri = f"udp://127.0.0.1:{silent.getsockname()[1]}"
        driver = driver_for(uri, toc_cache_dir)
        with pytest.raises(VehicleUnreachable) as raised:
            await driver.connect(timeout_s=0.5)
        assert str(raised.value) == f"cf1: no answer from {uri} within 0.5 s (is its SITL or link running?)"
        assert isinstance(raised.value, CommandTimeout) and raised.value.timeout_s == 0.5
        assert "\n" not in str(raised.value)
        no_traceback_at_the_default_level(caplog.records)
        await driver.close()
    finally:
        silent.close()


@pytest.mark.parametrize(
    ("message", "kind", "text"),
    [
        (CFLIB_TRACEBACK, RadioNotFound, f"cf1: no Crazyradio found for {RADIO_URI} (is the dongle plugged in?)"),
        ("Couldn't load link driver: Cannot find Crazyradio 1234\n\nTraceback ...", RadioNotFound, "no Crazyradio found"),
        (
            "Couldn't load link driver: Access denied (insufficient permissions)\n\nTraceback",
            RadioNotFound,
            "permission denied (are the udev rules",
        ),
        (f"No driver found or malformed URI: {RADIO_URI}", NoLinkDriver, "no link driver for that URI"),
        ("Too many packets lost", VehicleUnreachable, "(is it switched on, on channel 80 with address E7E7E7E701, and in reach?)"),
        ("something else\nand more", LinkLost, f"cf1: connection to {RADIO_URI} failed: something else"),
    ],
)
def test_cflibs_reasons_become_typed_lines(message: str, kind: type, text: str) -> None:
    error = connect_failure("cf1", RADIO_URI, message)
    assert type(error) is kind and text in str(error) and "\n" not in str(error)


def test_first_line_drops_cflibs_prefix_and_traceback() -> None:
    assert first_line(CFLIB_TRACEBACK) == "Cannot find a Crazyradio Dongle"
    assert first_line("\n\n") == "no reason given"
