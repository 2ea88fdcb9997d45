"""Preflight: every vehicle checked, connected and on the ground, before anything arms.

``flysafe preflight MISSION`` runs it alone (nothing flies); ``flysafe run``
runs it as the phase after connect and refuses to arm on any failure.

Per vehicle, in the order of :class:`~drivers.preflight.CheckName`:

- connected: the link is up;
- firmware, estimate: what the driver checks of its own vehicle
  (:meth:`drivers.base.Driver.preflight`: a known, supported firmware or
  autopilot; a position estimate the vehicle trusts);
- battery: at or above ``safety.battery.takeoff_v_per_cell`` and
  ``takeoff_fraction`` (a vehicle that gives neither reading fails);
- mocap (``pose_source: mocap`` only): the mocap pose is fresh and the
  vehicle's own estimate agrees with it within
  ``preflight.max_mocap_disagreement_m``;
- fence: inside the geofence's footprint, with room to climb to the takeoff
  height under its top;
- downdraft: no other vehicle within ``safety.downdraft.radius_m``
  horizontally (one would take off into the other's column);
- link: ``link_quality`` at least ``preflight.min_link_quality`` (a driver
  that does not measure it passes, saying so).

Checks are repeated until all pass or ``preflight.telemetry_timeout_s`` has
gone by (telemetry arrives, an estimator converges on forwarded mocap poses),
and the last results are reported.
"""

from __future__ import annotations

import math
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

import numpy as np

from drivers.base import Driver
from drivers.preflight import CheckName, CheckResult
from drivers.state import LinkState, VehicleState
from gcs.config.models import MissionConfig
from gcs.safety.geofence import Geofence
from gcs.safety.pairs import pairs_within
from sim.kernel.clock import Clock

POLL_PERIOD_S = 0.1

MocapSnapshot = Callable[[Sequence[str]], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class VehicleReport:
    """Every check of one vehicle."""

    vehicle_id: str
    results: tuple[CheckResult, ...]

    @property
    def passed(self) -> bool:
        return all(result.passed for result in self.results)

    @property
    def failures(self) -> tuple[CheckResult, ...]:
        return tuple(result for result in self.results if not result.passed)

    def result_of(self, check: CheckName) -> CheckResult | None:
        return next((result for result in self.results if result.check is check), None)


@dataclass(frozen=True)
class PreflightReport:
    """The checks of every vehicle; :meth:`format` is the table ``flysafe preflight`` prints."""

    vehicles: tuple[VehicleReport, ...]

    @property
    def passed(self) -> bool:
        return all(vehicle.passed for vehicle in self.vehicles)

    @property
    def failed_ids(self) -> tuple[str, ...]:
        return tuple(vehicle.vehicle_id for vehicle in self.vehicles if not vehicle.passed)

    def reasons(self) -> list[str]:
        """One line per failed check: ``cf2 battery: 3.62 V/cell, below ...``."""
        return [f"{vehicle.vehicle_id} {result.check.value}: {result.detail}" for vehicle in self.vehicles for result in vehicle.failures]

    def format(self) -> str:
        checks = [check for check in CheckName if any(vehicle.result_of(check) for vehicle in self.vehicles)]
        id_width = max([len("vehicle"), *(len(vehicle.vehicle_id) for vehicle in self.vehicles)])
        widths = [max(len(check.value), 4) for check in checks]
        header = "  ".join(
            [f"{'vehicle':<{id_width}}", *(f"{check.value:<{width}}" for check, width in zip(checks, widths, strict=True)), "result"]
        )
        lines = [header]
        for vehicle in self.vehicles:
            cells = []
            for check, width in zip(checks, widths, strict=True):
                result = vehicle.result_of(check)
                cell = "-" if result is None else ("ok" if result.passed else "FAIL")
                cells.append(f"{cell:<{width}}")
            lines.append("  ".join([f"{vehicle.vehicle_id:<{id_width}}", *cells, "PASS" if vehicle.passed else "FAIL"]))
        failed = len(self.failed_ids)
        verdict = "preflight passed" if not failed else f"preflight FAILED: {failed} of {len(self.vehicles)} vehicles"
        lines.append(verdict)
        lines.extend(f"  {reason}" for reason in self.reasons())
        return "\n".join(lines)

    def to_record(self) -> dict[str, object]:
        return {
            "passed": self.passed,
            "vehicles": {
                vehicle.vehicle_id: {result.check.value: {"passed": result.passed, "detail": result.detail} for result in vehicle.results}
                for vehicle in self.vehicles
            },
        }


class Preflight:
    """The shared checks of a mission's vehicles (see the module docstring)."""

    def __init__(self, config: MissionConfig) -> None:
        self.config = config
        self.fence = Geofence.from_config(config.arena, config.safety)
        self.cells = np.array([vehicle.battery_cells or config.safety.battery.cells for vehicle in config.vehicles], dtype=float)

    def shared_checks(self, states: Sequence[VehicleState], mocap: MocapSnapshot | None) -> list[list[CheckResult]]:
        """The checks every vehicle shares, from its latest state (and the mocap poses)."""
        ids = [state.vehicle_id for state in states]
        positions = np.array([state.position_m for state in states], dtype=float).reshape(len(states), 3)
        columns = self._downdraft(positions)
        fence = self._fence(positions)
        mocap_results: Sequence[CheckResult | None] = self._mocap(ids, positions, mocap) if mocap is not None else [None] * len(states)
        rows = []
        for index, state in enumerate(states):
            row = [self._connected(state), self._battery(state, self.cells[index])]
            mocap_result = mocap_results[index]
            if mocap_result is not None:
                row.append(mocap_result)
            row.extend([fence[index], columns[index], self._link(state)])
            rows.append(row)
        return rows

    @staticmethod
    def _connected(state: VehicleState) -> CheckResult:
        ok = state.link_state is LinkState.CONNECTED
        return CheckResult(CheckName.CONNECTED, ok, "link up" if ok else f"link {state.link_state.value}")

    def _battery(self, state: VehicleState, cells: float) -> CheckResult:
        battery = self.config.safety.battery
        if not battery.enabled:
            return CheckResult(CheckName.BATTERY, True, "not checked (safety.battery.enabled is false)")
        per_cell_v = state.battery_v / cells
        readings, problems = [], []
        if math.isfinite(per_cell_v):
            readings.append(f"{per_cell_v:.2f} V/cell")
            if battery.takeoff_v_per_cell is not None and per_cell_v < battery.takeoff_v_per_cell:
                problems.append(f"{per_cell_v:.2f} V/cell is below takeoff_v_per_cell {battery.takeoff_v_per_cell:g}")
        if math.isfinite(state.battery_fraction):
            readings.append(f"{state.battery_fraction:.0%}")
            if battery.takeoff_fraction is not None and state.battery_fraction < battery.takeoff_fraction:
                problems.append(f"{state.battery_fraction:.0%} is below takeoff_fraction {battery.takeoff_fraction:.0%}")
        if not readings:
            return CheckResult(CheckName.BATTERY, False, "no battery reading from the vehicle")
        return CheckResult(CheckName.BATTERY, not problems, "; ".join(problems) if problems else ", ".join(readings))

    def _mocap(self, ids: Sequence[str], estimates_m: np.ndarray, mocap: MocapSnapshot) -> list[CheckResult]:
        poses_m, ages_s = mocap(ids)
        limit_m = self.config.preflight.max_mocap_disagreement_m
        timeout_s = self.config.safety.pose_timeout_s
        gaps_m = np.linalg.norm(poses_m - estimates_m, axis=-1)
        results = []
        for index in range(len(ids)):
            if not np.all(np.isfinite(poses_m[index])) or not ages_s[index] <= timeout_s:
                results.append(CheckResult(CheckName.MOCAP, False, "no fresh mocap pose (is the body tracked and the bridge running?)"))
            elif not np.isfinite(gaps_m[index]):
                results.append(CheckResult(CheckName.MOCAP, False, "the vehicle has no position estimate to compare with the mocap pose"))
            else:
                ok = bool(gaps_m[index] <= limit_m)
                detail = f"estimate {gaps_m[index]:.3f} m from the mocap pose" + (
                    "" if ok else f", over max_mocap_disagreement_m {limit_m:g}"
                )
                results.append(CheckResult(CheckName.MOCAP, ok, detail))
        return results

    def _fence(self, positions_m: np.ndarray) -> list[CheckResult]:
        low, high = self.fence.low_m, self.fence.high_m
        takeoff_top_m = self.config.arena.min_m[2] + self.config.takeoff.height_m
        known = np.all(np.isfinite(positions_m), axis=-1)
        inside_xy = np.all((positions_m[:, :2] >= low[:2]) & (positions_m[:, :2] <= high[:2]), axis=-1)
        room = takeoff_top_m <= high[2]
        below_top = positions_m[:, 2] < high[2]
        results = []
        for index in range(len(positions_m)):
            where = np.round(positions_m[index], 2).tolist()
            if not known[index]:
                results.append(CheckResult(CheckName.FENCE, False, "position unknown"))
            elif not inside_xy[index]:
                results.append(
                    CheckResult(CheckName.FENCE, False, f"at {where}, outside the geofence {low[:2].tolist()}..{high[:2].tolist()} (x, y)")
                )
            elif not (room and below_top[index]):
                results.append(
                    CheckResult(CheckName.FENCE, False, f"no room to climb to {takeoff_top_m:g} m under the fence top {high[2]:g} m")
                )
            else:
                results.append(CheckResult(CheckName.FENCE, True, f"at {where}"))
        return results

    def _downdraft(self, positions_m: np.ndarray) -> list[CheckResult]:
        downdraft = self.config.safety.downdraft
        count = len(positions_m)
        if not downdraft.enabled:
            return [CheckResult(CheckName.DOWNDRAFT, True, "not checked (safety.downdraft.enabled is false)")] * count
        ground = positions_m.copy()
        ground[:, 2] = 0.0  # columns are vertical: only the horizontal distance counts
        pairs = pairs_within(ground, downdraft.radius_m)
        first, second = pairs.first, pairs.second
        neighbours: list[list[int]] = [[] for _ in range(count)]
        for a, b in zip(first.tolist(), second.tolist(), strict=True):
            neighbours[a].append(b)
            neighbours[b].append(a)
        ids = [vehicle.id for vehicle in self.config.vehicles]
        return [
            CheckResult(
                CheckName.DOWNDRAFT,
                not neighbours[index],
                "clear"
                if not neighbours[index]
                else f"within {downdraft.radius_m:g} m of {', '.join(ids[other] for other in neighbours[index])} (downdraft column)",
            )
            for index in range(count)
        ]

    def _link(self, state: VehicleState) -> CheckResult:
        quality = state.link_quality
        threshold = self.config.preflight.min_link_quality
        if not math.isfinite(quality):
            return CheckResult(CheckName.LINK, True, "link quality not measured by this driver")
        ok = quality >= threshold
        return CheckResult(CheckName.LINK, ok, f"quality {quality:.0%}" + ("" if ok else f", below min_link_quality {threshold:.0%}"))


async def run_preflight(
    config: MissionConfig,
    drivers: Sequence[Driver],
    clock: Clock,
    mocap: MocapSnapshot | None = None,
    keep_going: Callable[[], bool] = lambda: True,
    on_poll: Callable[[], Awaitable[None]] | None = None,
) -> PreflightReport:
    """Check every (connected) vehicle until all pass or the telemetry timeout; the last results.

    ``keep_going`` is asked before each round (the operator may abort);
    ``on_poll`` runs before each round (the mission logs a tick there).
    """
    checks = Preflight(config)
    deadline_s = clock.now_s() + config.preflight.telemetry_timeout_s
    while True:
        if on_poll is not None:
            await on_poll()
        report = await _one_round(checks, drivers, mocap)
        if report.passed or clock.now_s() >= deadline_s or not keep_going():
            return report
        await clock.sleep(POLL_PERIOD_S)


async def _one_round(checks: Preflight, drivers: Sequence[Driver], mocap: MocapSnapshot | None) -> PreflightReport:
    states = [driver.state for driver in drivers]
    shared = checks.shared_checks(states, mocap)
    own = [await driver.preflight() if driver.state.link_state is LinkState.CONNECTED else [] for driver in drivers]
    order = list(CheckName)
    vehicles = []
    for driver, common, specific in zip(drivers, shared, own, strict=True):
        results = sorted([*common, *specific], key=lambda result: order.index(result.check))
        vehicles.append(VehicleReport(driver.vehicle_id, tuple(results)))
    return PreflightReport(tuple(vehicles))
