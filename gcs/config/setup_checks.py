"""What setting a mission up would refuse, found without setting it up.

The mission (:class:`gcs.mission.Mission`) picks a clock, builds the
simulated world, places the vehicles the file does not place, builds the
supervisor and, with ``pose_source: mocap``, the Zenoh settings (in
decentralised mode also the agents'). Each of
these refuses some files; the checks here find the same refusals from the
configuration alone, opening nothing, one line per problem starting with
its key path.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gcs.agent.link import link_scheme, peer_settings
from gcs.config.cross_checks import fence_of, sim_battery_problems
from gcs.config.models import AlgorithmMode, TakeoffConfig
from gcs.config.sections import MissionSections
from gcs.config.seeds import mission_generators
from gcs.config.start_keep_out import start_keep_out
from gcs.safety.errors import SafetySetupError
from gcs.safety.supervisor import Supervisor
from mocap.errors import PoseEncodeError, SettingsError
from mocap.meeting import check_spawnable, simulated_mocap_meeting_point
from mocap.schema import validate_body_name, validate_prefix
from mocap.transport import Role, settings_for
from sim.battery import BatteryParams, voltage_v
from sim.placement import NO_FOOTPRINTS, FloorFootprints, PlacementError, random_floor_positions

SIM_DRIVER_KIND = "sim"
"""The driver kind of the in-process simulator."""
PLACEMENT_EDGE_M = 0.2
"""Random starts keep this much beyond ``safety.geofence_margin_m`` from the arena's side."""
PLACEMENT_SPACING = 1.5
"""Random starts are this many times the larger of the separation and the downdraft radius apart."""


def clock_problems(sections: MissionSections, fast: bool) -> list[str]:
    """``--fast`` only with simulated vehicles and telemetry poses.

    Without ``--fast`` any mix of kinds flies: simulated vehicles step their
    world on whichever clock the mission runs on.
    """
    problems = []
    real = [(index, vehicle) for index, vehicle in sections.vehicles if vehicle.driver != SIM_DRIVER_KIND]
    if fast:
        problems += [
            f"vehicles[{index}].driver: --fast flies simulated vehicles only (driver: sim), got {vehicle.driver!r}"
            for index, vehicle in real
        ]
        if sections.pose_source == "mocap":
            problems.append("pose_source: mocap poses arrive over Zenoh in real time: fly pose_source mocap without --fast")
    return problems


def placement_problems(sections: MissionSections) -> list[str]:
    """Simulated vehicles without ``initial_position_m`` fit on the floor, spaced as the mission spaces them."""
    arena, safety, separation_m = sections.arena, sections.safety, sections.separation_m
    if arena is None or safety is None or separation_m is None or sections.seed is None:
        return []
    unplaced = [index for index, vehicle in sections.vehicles if vehicle.driver == SIM_DRIVER_KIND and vehicle.initial_position_m is None]
    if not unplaced:
        return []
    spacing_m = max(separation_m, safety.downdraft.radius_m) * PLACEMENT_SPACING
    try:
        random_floor_positions(
            len(unplaced),
            np.array(arena.min_m),
            np.array(arena.max_m),
            spacing_m,
            safety.geofence_margin_m + PLACEMENT_EDGE_M,
            mission_generators(sections.seed)[0],  # the mission's own placement stream, as the flight draws it
            _keep_out(sections),
        )
    except PlacementError as error:
        return [f"vehicles: {len(unplaced)} simulated vehicles without initial_position_m must be placed at random: {error}"]
    return []


def _keep_out(sections: MissionSections) -> FloorFootprints:
    """The floor footprints the mission's random placement keeps out of (none while a section they need did not validate)."""
    if not sections.obstacles or sections.safety is None or sections.arena is None:
        return NO_FOOTPRINTS
    takeoff_height_m = sections.takeoff.height_m if sections.takeoff is not None else TakeoffConfig().height_m
    radii_m = (vehicle.radius_m for _, vehicle in sections.vehicles)
    return start_keep_out(sections.obstacles, radii_m, sections.safety.obstacle_margin_m, sections.arena.min_m[2], takeoff_height_m)


def supervisor_problems(sections: MissionSections) -> list[str]:
    """Whatever else the safety supervisor refuses (when the fence itself is sound)."""
    arena, safety, loop, separation_m = sections.arena, sections.safety, sections.loop, sections.separation_m
    if arena is None or safety is None or loop is None or separation_m is None or fence_of(arena, safety).empty:
        return []
    try:
        Supervisor(safety, arena, 1.0 / loop.rate_hz, separation_m)
    except (SafetySetupError, ValueError) as error:
        return [f"safety: {error}"]
    return []


def mocap_problems(sections: MissionSections) -> list[str]:
    """With ``pose_source: mocap``: a prefix and body names the hub takes, Zenoh settings the transport
    takes, and a simulated mocap system it can run."""
    mocap = sections.mocap
    if sections.pose_source != "mocap" or mocap is None:
        return []
    problems = []
    try:
        validate_prefix(mocap.prefix)
    except SettingsError as error:
        problems.append(f"mocap.{error}")
    for index, vehicle in sections.vehicles:
        try:
            validate_body_name(vehicle.mocap_body or vehicle.id)
        except PoseEncodeError as error:
            key = "mocap_body" if vehicle.mocap_body else "id"
            problems.append(f"vehicles[{index}].{key}: {error} (the mocap hub's rule for the vehicle's rigid body)")
    gcs_settings = None
    try:
        gcs_settings = settings_for(Role.SUBSCRIBER, dataclasses.asdict(mocap.zenoh))  # as the mission's mocap link builds them
    except SettingsError as error:
        problems.append(f"mocap.zenoh.{error}")
    simulate = mocap.simulate
    if simulate.enabled:
        if sections.all_vehicles and not any(vehicle.driver == SIM_DRIVER_KIND for _, vehicle in sections.vehicles):
            problems.append(
                "mocap.simulate.enabled: a simulated mocap system sees simulated vehicles only (driver: sim), and there are none"
            )
        if simulate.spawn and gcs_settings is not None:
            try:
                check_spawnable(gcs_settings)
                simulated_mocap_meeting_point(gcs_settings, port_known=True)
            except SettingsError as error:
                problems.append(f"mocap.zenoh.{error}")
    return problems


def agent_network_problems(sections: MissionSections) -> list[str]:
    """In decentralised mode: the agents' Zenoh settings as the GCS's session takes them (files readable, credentials
    lines well formed, a password for the user here or in ``$FLYSAFE_ZENOH_PASSWORD``)."""
    algorithm = sections.algorithm
    if algorithm is None or algorithm.mode is not AlgorithmMode.DECENTRALISED:
        return []
    decentralised = algorithm.decentralised
    auth = decentralised.zenoh
    try:
        peer_settings(f"{link_scheme(auth)}/127.0.0.1:0", (), decentralised.router, auth)
    except SettingsError as error:
        return [str(error)]
    return []


def battery_setup_problems(sections: MissionSections) -> list[str]:
    """Simulated vehicles counted with the simulator's cells."""
    params = BatteryParams()
    full_cell_v = float(voltage_v(np.array(1.0), np.array(0.0), params)) / params.cell_count
    return sim_battery_problems(sections, SIM_DRIVER_KIND, params.cell_count, full_cell_v)


def setup_problems(sections: MissionSections, *, fast: bool = False) -> list[str]:
    """Everything setting the mission up would refuse, one line each, starting with its key path."""
    return [
        *clock_problems(sections, fast),
        *placement_problems(sections),
        *supervisor_problems(sections),
        *mocap_problems(sections),
        *agent_network_problems(sections),
        *battery_setup_problems(sections),
    ]
