"""Firmware versions and the estimator check, from the fields the autopilots send."""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from drivers.mavlink.flavours import ARDUPILOT, PX4
from drivers.mavlink.readiness import (
    MIN_VERSIONS,
    EstimatorView,
    Firmware,
    estimate_check,
    firmware_check,
)
from drivers.preflight import CheckName


def version(major: int, minor: int, patch: int, kind: int = 255) -> int:
    return major << 24 | minor << 16 | patch << 8 | kind


@pytest.mark.parametrize(
    ("flavour", "raw", "text", "supported"),
    [
        (PX4, version(1, 14, 3), "px4 1.14.3", True),
        (PX4, version(1, 15, 0, 0), "px4 1.15.0-dev", True),
        (PX4, version(1, 13, 0, 192), "px4 1.13.0-rc", True),
        (PX4, version(1, 12, 3), "px4 1.12.3", False),
        (ARDUPILOT, version(4, 5, 1), "ardupilot 4.5.1", True),
        (ARDUPILOT, version(4, 2, 3, 128), "ardupilot 4.2.3-beta", False),
    ],
)
def test_autopilot_version_reads_as_flavour_and_version(flavour, raw: int, text: str, supported: bool) -> None:
    firmware = Firmware.of(flavour, raw)
    assert str(firmware) == text
    result = firmware_check(firmware, flavour)
    assert result.check is CheckName.FIRMWARE and result.passed is supported
    if not supported:
        oldest = ".".join(str(part) for part in MIN_VERSIONS[firmware.flavour])
        assert result.detail == f"{text}: older than {oldest}, the oldest supported"


def test_unknown_or_versionless_firmware_fails() -> None:
    missing = firmware_check(None, PX4)
    assert not missing.passed and missing.detail == "PX4: no AUTOPILOT_VERSION, the version is unknown"
    assert firmware_check(Firmware.of(PX4, 0), PX4).detail == "px4 reports no version"


GOOD = (
    mavlink.ESTIMATOR_ATTITUDE
    | mavlink.ESTIMATOR_VELOCITY_HORIZ
    | mavlink.ESTIMATOR_VELOCITY_VERT
    | mavlink.ESTIMATOR_POS_HORIZ_REL
    | mavlink.ESTIMATOR_POS_VERT_ABS
)


def test_estimate_needs_positions_arriving_and_good_flags() -> None:
    now_s = 10.0
    assert estimate_check(EstimatorView(position_time_s=9.9), now_s).passed
    ok = estimate_check(EstimatorView(position_time_s=9.9, estimator_flags=GOOD, estimator_time_s=9.0), now_s)
    assert ok.passed and ok.detail == f"position estimate valid (estimator flags 0x{GOOD:x})"
    stale = estimate_check(EstimatorView(position_time_s=7.5), now_s)
    assert not stale.passed and stale.detail == "no LOCAL_POSITION_NED for 2.5 s"
    assert estimate_check(EstimatorView(), now_s).detail == "no LOCAL_POSITION_NED"
    lacking = GOOD & ~mavlink.ESTIMATOR_POS_HORIZ_REL & ~mavlink.ESTIMATOR_VELOCITY_HORIZ | mavlink.ESTIMATOR_CONST_POS_MODE
    bad = estimate_check(EstimatorView(position_time_s=9.9, estimator_flags=lacking, estimator_time_s=9.5), now_s)
    assert bad.detail == "estimator lacks horizontal velocity, horizontal position; estimator reports constant position mode"
    old_report = EstimatorView(position_time_s=9.9, estimator_flags=lacking, estimator_time_s=1.0)
    assert estimate_check(old_report, now_s).passed, "a stale estimator report is not the estimator's word"


def test_the_high_flag_bits_mean_what_each_autopilot_says() -> None:
    now_s = 1.0
    px4 = EstimatorView(position_time_s=1.0, estimator_flags=GOOD | 1024, estimator_time_s=1.0)
    ardupilot = EstimatorView(position_time_s=1.0, estimator_flags=GOOD | 1024, estimator_time_s=1.0, ardupilot_flags=True)
    assert estimate_check(px4, now_s).detail == "estimator reports GPS glitch"
    assert estimate_check(ardupilot, now_s).detail == "estimator reports uninitialised state"


def test_an_unhealthy_ahrs_fails_the_estimate() -> None:
    ahrs = mavlink.MAV_SYS_STATUS_AHRS
    view = EstimatorView(position_time_s=0.0, sensors_present=ahrs, sensors_enabled=ahrs, sensors_health=0)
    result = estimate_check(view, 0.0)
    assert not result.passed and result.detail == "AHRS unhealthy (SYS_STATUS)"
    assert estimate_check(EstimatorView(position_time_s=0.0, sensors_present=ahrs, sensors_enabled=0), 0.0).passed
