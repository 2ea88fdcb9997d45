"""Typed, validated mission configuration.

A mission YAML file maps one-to-one onto :class:`MissionConfig`. Unknown keys
are errors, every value is checked for type and range, and cross-field rules
(goals inside the arena, unique vehicle ids) are checked before anything
starts. :mod:`gcs.config.loader` turns validation failures into messages that
name the key path.
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from gcs.config.obstacles import ObstacleConfig
from gcs.swarm.params import PRESETS, AlgorithmName, SwarmParams
from mocap.transport import ZenohFields, ZenohSettings

PositiveFloat = Annotated[float, Field(gt=0)]
NonNegativeFloat = Annotated[float, Field(ge=0)]
Vector3 = tuple[float, float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=False, allow_inf_nan=False)


class ArenaConfig(_Strict):
    """The flight volume, an axis-aligned box in world ENU metres."""

    min_m: Vector3 = (0.0, 0.0, 0.0)
    max_m: Vector3

    @model_validator(mode="after")
    def _ordered(self) -> ArenaConfig:
        problems = [
            f"arena.max_m[{axis}]: must be greater than arena.min_m[{axis}] ({_number(low)}), got {_number(high)}"
            for axis, (low, high) in enumerate(zip(self.min_m, self.max_m, strict=True))
            if not high > low
        ]
        if problems:
            raise ValueError("\n".join(problems))
        return self

    def contains(self, point: Vector3) -> bool:
        return all(low <= value <= high for low, value, high in zip(self.min_m, point, self.max_m, strict=True))


class VehicleRole(str, enum.Enum):
    """What a vehicle does in the mission: search from the start, or wait on the ground to replace one that leaves."""

    ACTIVE = "active"
    SPARE = "spare"


class VehicleConfig(_Strict):
    """One vehicle: its name, driver kind, address, role and driver options."""

    id: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.-]+$")]
    driver: Annotated[str, Field(min_length=1)]
    address: str = ""
    radius_m: PositiveFloat = 0.05
    initial_position_m: Vector3 | None = None
    mocap_body: str | None = None
    battery_cells: Annotated[int, Field(ge=1)] | None = None  # overrides safety.battery.cells
    role: VehicleRole = VehicleRole.ACTIVE
    options: dict[str, Any] = Field(default_factory=dict)


class GoalsConfig(_Strict):
    """The goals, searched for one after another (each resets the bests)."""

    positions_m: Annotated[list[Vector3], Field(min_length=1)]
    detection_radius_m: PositiveFloat = 0.25


class AlgorithmMode(str, enum.Enum):
    """Where the velocities are computed: in the GCS for the whole swarm, or by one agent process per vehicle."""

    CENTRALISED = "centralised"
    DECENTRALISED = "decentralised"


class AgentZenohConfig(_Strict):
    """``algorithm.decentralised.zenoh``: how the GCS's and the agents' Zenoh sessions prove who they are (docs/security.md).

    The same keys as ``mocap.zenoh``'s authentication (the endpoints are the
    mission's: peers on 127.0.0.1, or ``algorithm.decentralised.router``):

    - ``tls_root_ca``: TLS on the agents' links (``tls/`` endpoints); every
      side that listens (each peer on 127.0.0.1) needs ``tls_cert`` and
      ``tls_key``; ``tls_mutual`` makes every side present its certificate.
    - ``user`` / ``password``: what each session presents when it connects;
      ``password: null`` takes ``$FLYSAFE_ZENOH_PASSWORD``.
    - ``credentials_file``: the ``user:password`` lines each listening peer
      accepts (peers on 127.0.0.1; with a router, the router checks).
    - ``access_control_file``: Zenoh's ``access_control`` section (JSON5) for every one of these sessions.
    """

    tls_root_ca: str | None = None
    tls_cert: str | None = None
    tls_key: str | None = None
    tls_mutual: bool = False
    user: Annotated[str, Field(min_length=1)] | None = None
    password: str | None = Field(default=None, min_length=1, repr=False)
    credentials_file: str | None = None
    access_control_file: str | None = None

    @property
    def tls(self) -> bool:
        return self.tls_root_ca is not None


class DecentralisedConfig(_Strict):
    """``algorithm.decentralised``: the agents' network and how the GCS watches them (docs/decentralised.md)."""

    comm_radius_m: PositiveFloat | None = None  # null: every agent hears every other
    loss: Annotated[float, Field(ge=0, le=1)] = 0.0  # probability that one message on one link is lost
    latency_ms: NonNegativeFloat = 0.0  # a message is usable this long after it was sent (mission clock)
    partitions: list[Annotated[list[str], Field(min_length=1)]] = Field(default_factory=list)  # vehicle ids that cannot hear the rest
    staleness_s: PositiveFloat = 1.0  # a neighbour's data older than this is not used
    reply_timeout_s: PositiveFloat = 2.0  # how long (wall clock) the GCS waits each tick for the agents' setpoints
    lost_after_ticks: Annotated[int, Field(ge=1)] = 3  # ticks without a setpoint before the agent counts as lost
    gcs_timeout_s: PositiveFloat = 5.0  # an agent that hears no tick for this long (wall clock) lands its vehicle
    start_timeout_s: PositiveFloat = 30.0  # how long the agent processes may take to start and answer
    router: str | None = None  # a Zenoh router endpoint (several hosts); none: peers on 127.0.0.1
    spawn: bool = True  # start the agent processes here; false: they run on the companion computers and join through the router
    zenoh: AgentZenohConfig = Field(default_factory=AgentZenohConfig)  # TLS and user/password of the agents' network

    @model_validator(mode="after")
    def _router_endpoint(self) -> DecentralisedConfig:
        if self.router is not None:
            ZenohSettings(listen=(), router=self.router)  # mocap's SettingsError (a ValueError) names the field: "router: ..."
        problems = agent_auth_problems(self.zenoh, self.router)
        if problems:
            raise ValueError("\n".join(problems))
        return self


class AlgorithmConfig(_Strict):
    """Which algorithm, from which preset, with which overrides."""

    name: AlgorithmName = AlgorithmName.FFPSO_GRAV
    mode: AlgorithmMode = AlgorithmMode.CENTRALISED
    decentralised: DecentralisedConfig = Field(default_factory=DecentralisedConfig)
    preset: Literal["simulation", "lab"] = "simulation"
    omega: float | None = None
    theta1: NonNegativeFloat | None = None
    theta2: NonNegativeFloat | None = None
    theta3: NonNegativeFloat | None = None
    safety_distance_m: PositiveFloat | None = None
    p: PositiveFloat | None = None
    contact_distance_m: NonNegativeFloat | None = None
    grav_min_gap_m: PositiveFloat | None = None
    speed_limit_mps: PositiveFloat | None = None
    avoidance_speed_mps: PositiveFloat | None = None

    def to_params(self) -> SwarmParams:
        overrides = {
            key: value for key, value in self.model_dump(exclude={"name", "preset", "mode", "decentralised"}).items() if value is not None
        }
        return PRESETS[self.preset].with_changes(**overrides)


class BreachAction(str, enum.Enum):
    """What the supervisor does with a vehicle found outside the geofence."""

    HOLD = "hold"
    RETURN = "return"
    LAND = "land"


class DowndraftConfig(_Strict):
    """The exclusion column below every vehicle (the paper's motor-thrust distance)."""

    enabled: bool = True
    vertical_m: PositiveFloat = 1.0
    radius_m: PositiveFloat = 0.3


class SeparationGuardConfig(_Strict):
    """The supervisor's separation guard: every pair's closing speed stays brakeable.

    ``null`` values take the supervisor's defaults: half the separation
    distance, the acceleration limit, and one period plus 0.2 s of response.
    """

    enabled: bool = True
    distance_m: PositiveFloat | None = None
    decel_mps2: PositiveFloat | None = None
    response_s: PositiveFloat | None = None


class BatteryConfig(_Strict):
    """Battery thresholds, in volts per cell and as a fraction of the charge.

    A vehicle is below a threshold when either of its measures says so (a
    measure set to ``null`` is not checked; a reading the vehicle does not
    give is not checked either). ``takeoff_*``: preflight refuses to arm
    below it. ``low_*``: the vehicle leaves the search and lands while the
    others go on. ``critical_*``: it lands at once, in any phase.
    """

    enabled: bool = True
    cells: Annotated[int, Field(ge=1)] = 1  # cells in series, for the per-cell volts (a vehicle may override)
    takeoff_v_per_cell: PositiveFloat | None = 3.8
    takeoff_fraction: Annotated[float, Field(ge=0, le=1)] | None = 0.5
    low_v_per_cell: PositiveFloat | None = 3.5
    low_fraction: Annotated[float, Field(ge=0, le=1)] | None = 0.2
    low_for_s: NonNegativeFloat = 2.0  # ``low`` must hold this long before it acts (voltage sags under load)
    critical_v_per_cell: PositiveFloat | None = 3.3
    critical_fraction: Annotated[float, Field(ge=0, le=1)] | None = 0.1


class LinkAction(str, enum.Enum):
    """What the supervisor does with a vehicle whose link is degraded."""

    NONE = "none"
    HOLD = "hold"
    LAND = "land"


class LinkHealthConfig(_Strict):
    """When a link counts as degraded, and what is done about it.

    A link whose ``link_quality`` (0..1) stays below ``degraded_quality`` for
    ``degraded_for_s`` is degraded: the vehicle gets ``degraded_action``
    (latched for ``land``). A lost link leaves the vehicle to its own
    failsafe (nothing reaches it) and it stays an obstacle for the others.
    """

    degraded_quality: Annotated[float, Field(ge=0, le=1)] = 0.5
    degraded_for_s: NonNegativeFloat = 1.0
    degraded_action: LinkAction = LinkAction.HOLD


class SafetyConfig(_Strict):
    """Settings of the safety supervisor (:mod:`gcs.safety`)."""

    geofence_margin_m: NonNegativeFloat = 0.2
    breach_action: BreachAction = BreachAction.RETURN
    return_speed_mps: PositiveFloat = 0.3
    max_speed_mps: PositiveFloat = 1.0
    max_accel_mps2: PositiveFloat = 4.0
    floor_m: NonNegativeFloat = 0.3
    ceiling_m: PositiveFloat | None = None
    separation_m: PositiveFloat | None = None  # defaults to the algorithm's safety distance
    downdraft: DowndraftConfig = Field(default_factory=DowndraftConfig)
    guard: SeparationGuardConfig = Field(default_factory=SeparationGuardConfig)
    pose_brake_s: PositiveFloat = 0.25  # a pose older than this: the vehicle is braked (zero setpoint)
    pose_timeout_s: PositiveFloat = 0.5
    pose_loss_land_s: PositiveFloat = 2.0
    battery: BatteryConfig = Field(default_factory=BatteryConfig)
    link: LinkHealthConfig = Field(default_factory=LinkHealthConfig)
    obstacle_margin_m: NonNegativeFloat = 0.15  # obstacles are kept out of by each vehicle's radius_m plus this

    @model_validator(mode="after")
    def _pose_ages_ordered(self) -> SafetyConfig:
        problems = []
        if not self.pose_brake_s < self.pose_timeout_s:
            problems.append(
                f"safety.pose_brake_s: must be less than safety.pose_timeout_s ({_number(self.pose_timeout_s)}), got {_number(self.pose_brake_s)}"
            )
        if not self.pose_timeout_s <= self.pose_loss_land_s:
            problems.append(
                f"safety.pose_loss_land_s: must be at least safety.pose_timeout_s ({_number(self.pose_timeout_s)}), got {_number(self.pose_loss_land_s)}"
            )
        if problems:
            raise ValueError("\n".join(problems))
        return self


class PreflightConfig(_Strict):
    """The checks before anything arms (``flysafe preflight``, the first phase of ``flysafe run``).

    Battery thresholds come from ``safety.battery.takeoff_*``, the fence and
    the downdraft columns from ``arena`` and ``safety``.
    """

    enabled: bool = True
    telemetry_timeout_s: PositiveFloat = 5.0  # wait this long for each vehicle's first full state
    min_link_quality: Annotated[float, Field(ge=0, le=1)] = 0.8
    max_mocap_disagreement_m: PositiveFloat = 0.1  # mocap pose vs the vehicle's own estimate


class LoopConfig(_Strict):
    """The centralised server loop."""

    rate_hz: PositiveFloat = 10.0
    max_steps: Annotated[int, Field(gt=0)] = 1200


class TakeoffConfig(_Strict):
    height_m: PositiveFloat = 1.0
    duration_s: PositiveFloat = 2.0


class SimConfig(_Strict):
    """The in-process simulator behind ``driver: sim`` vehicles."""

    physics_rate_hz: Annotated[float, Field(ge=100)] = 100.0
    telemetry_rate_hz: PositiveFloat = 20.0
    pose_noise_m: NonNegativeFloat = 0.0
    max_speed_mps: PositiveFloat = 2.0
    max_accel_mps2: PositiveFloat = 5.0
    battery_capacity_s: PositiveFloat = 420.0


class MocapSimConfig(_Strict):
    """A simulated motion-capture system for simulated vehicles.

    The GCS publishes the simulator's true poses; a separate process (started
    by the mission when ``spawn`` is true, or by hand with ``flysafe mocap
    sim``) degrades them as a real system would and publishes them back as
    mocap poses, so they cross Zenoh between processes.
    """

    enabled: bool = False
    spawn: bool = True
    rate_hz: PositiveFloat = 100.0
    noise_m: NonNegativeFloat = 0.0
    latency_ms: NonNegativeFloat = 0.0
    dropout: Annotated[float, Field(ge=0, lt=1)] = 0.0


class MocapConfig(_Strict):
    """Where mocap poses come from, when ``pose_source`` is ``mocap``."""

    prefix: str = "flysafe/mocap"
    # how the GCS joins the Zenoh network: a peer with multicast scouting off that, with no
    # listen, connect or router given, connects to the mocap endpoint (mocap.transport.role_endpoints)
    zenoh: ZenohFields = Field(default_factory=ZenohFields)
    forward_to_vehicles: bool = False
    max_speed_mps: PositiveFloat = 5.0
    jump_tolerance_m: NonNegativeFloat = 0.1
    first_pose_timeout_s: PositiveFloat = 10.0
    simulate: MocapSimConfig = Field(default_factory=MocapSimConfig)


class ConsoleOperatorsConfig(_Strict):
    """The identities whose remote consoles may command: Zenoh user names and/or TLS certificate common names."""

    usernames: list[Annotated[str, Field(min_length=1)]] = Field(default_factory=list)
    cert_common_names: list[Annotated[str, Field(min_length=1)]] = Field(default_factory=list)


class ConsoleConfig(_Strict):
    """The GCS's state on Zenoh for remote consoles (``flysafe ui --connect``); off by default.

    ``zenoh``: the console session's own settings; with no ``listen``,
    ``connect`` or ``router`` it listens on ``tcp/127.0.0.1:7448``. Remote
    consoles are read-only unless ``operators`` names identities, which
    needs authentication on this side: ``zenoh.credentials_file`` for user
    names, ``zenoh.tls_mutual`` for certificate names. The access control
    (only the operators may send commands) is built from ``operators``.
    """

    publish: bool = False
    prefix: str = "flysafe/console"
    publish_rate_hz: Annotated[float, Field(gt=0, le=50)] = 10.0
    event_limit: Annotated[int, Field(ge=1)] = 1000
    zenoh: ZenohFields = Field(default_factory=ZenohFields)
    operators: ConsoleOperatorsConfig = Field(default_factory=ConsoleOperatorsConfig)

    @model_validator(mode="after")
    def _operators_authenticated(self) -> ConsoleConfig:
        problems = []
        if self.operators.usernames and self.zenoh.credentials_file is None:
            problems.append("console.operators.usernames: needs console.zenoh.credentials_file (the user:password lines this GCS accepts)")
        if self.operators.cert_common_names and not self.zenoh.tls_mutual:
            problems.append("console.operators.cert_common_names: needs console.zenoh.tls_mutual (with tls_root_ca, tls_cert, tls_key)")
        if self.zenoh.access_control_file is not None:
            problems.append("console.zenoh.access_control_file: the console builds its access control from console.operators; remove it")
        if problems:
            raise ValueError("\n".join(problems))
        return self


class LogConfig(_Strict):
    """Where the flight log goes; ``{name}`` and ``{time}`` are filled in."""

    path: str = "logs/{name}-{time}.mcap"
    enabled: bool = True


class MissionConfig(_Strict):
    """A whole mission file."""

    name: Annotated[str, Field(min_length=1)] = "mission"
    seed: Annotated[int, Field(ge=0)] = 0
    arena: ArenaConfig
    vehicles: Annotated[list[VehicleConfig], Field(min_length=1)]
    goals: GoalsConfig
    algorithm: AlgorithmConfig = Field(default_factory=AlgorithmConfig)
    safety: SafetyConfig = Field(default_factory=SafetyConfig)
    loop: LoopConfig = Field(default_factory=LoopConfig)
    takeoff: TakeoffConfig = Field(default_factory=TakeoffConfig)
    preflight: PreflightConfig = Field(default_factory=PreflightConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    pose_source: Literal["telemetry", "mocap"] = "telemetry"
    mocap: MocapConfig = Field(default_factory=MocapConfig)
    log: LogConfig = Field(default_factory=LogConfig)
    console: ConsoleConfig = Field(default_factory=ConsoleConfig)
    obstacles: list[ObstacleConfig] = Field(default_factory=list)  # boxes and vertical cylinders no vehicle enters

    @model_validator(mode="after")
    def _cross_checks(self) -> MissionConfig:
        problems = rule_problems(self.arena, self.goals, list(enumerate(self.vehicles)), self.takeoff)
        if all(vehicle.role is VehicleRole.SPARE for vehicle in self.vehicles):
            problems.append(f"vehicles: at least one vehicle must have role active (every one of the {len(self.vehicles)} is a spare)")
        problems += partition_problems(self.algorithm.decentralised, [vehicle.id for vehicle in self.vehicles])
        if problems:
            raise ValueError("\n".join(problems))
        return self

    @property
    def params(self) -> SwarmParams:
        return self.algorithm.to_params()

    @property
    def separation_m(self) -> float:
        return self.safety.separation_m if self.safety.separation_m is not None else self.params.safety_distance_m

    @property
    def period_s(self) -> float:
        return 1.0 / self.loop.rate_hz


def _number(value: float) -> str:
    return f"{value:g}"


def _point(point: Vector3, separator: str = ", ") -> str:
    return "[" + separator.join(_number(value) for value in point) + "]"


def rule_problems(
    arena: ArenaConfig,
    goals: GoalsConfig | None,
    vehicles: Sequence[tuple[int, VehicleConfig]],
    takeoff: TakeoffConfig | None,
) -> list[str]:
    """The cross-field rules of a mission, each problem prefixed with its key path.

    Takes the sections separately (vehicles with their index in the file) so
    the loader can check what did validate even when other keys did not.
    """
    box = f"{_point(arena.min_m, ',')}..{_point(arena.max_m, ',')}"
    problems = [
        f"goals.positions_m[{index}]: {_point(goal)} is outside the arena {box}"
        for index, goal in enumerate(goals.positions_m if goals else [])
        if not arena.contains(goal)
    ]
    first_index: dict[str, int] = {}
    for index, vehicle in vehicles:
        if vehicle.id in first_index:
            problems.append(f"vehicles[{index}].id: {vehicle.id!r} is used twice (first by vehicles[{first_index[vehicle.id]}])")
        first_index.setdefault(vehicle.id, index)
        if vehicle.initial_position_m is not None and not arena.contains(vehicle.initial_position_m):
            problems.append(f"vehicles[{index}].initial_position_m: {_point(vehicle.initial_position_m)} is outside the arena {box}")
    arena_height_m = arena.max_m[2] - arena.min_m[2]
    if takeoff is not None and takeoff.height_m > arena_height_m:
        problems.append(
            f"takeoff.height_m: must be at most the arena height ({_number(arena_height_m)} m), got {_number(takeoff.height_m)}"
        )
    return problems


def partition_problems(decentralised: DecentralisedConfig, vehicle_ids: Sequence[str]) -> list[str]:
    """``algorithm.decentralised``: every partition id a vehicle's, none in two groups; agents elsewhere need a router."""
    problems = []
    if not decentralised.spawn and decentralised.router is None:
        problems.append("algorithm.decentralised.spawn: false needs algorithm.decentralised.router (where the agents meet the GCS)")
    seen: dict[str, int] = {}
    for number, group in enumerate(decentralised.partitions):
        for vehicle_id in group:
            key = f"algorithm.decentralised.partitions[{number}]"
            if vehicle_id not in vehicle_ids:
                problems.append(f"{key}: {vehicle_id!r} is not a vehicle id ({', '.join(vehicle_ids)})")
            elif vehicle_id in seen:
                problems.append(f"{key}: {vehicle_id!r} is already in partitions[{seen[vehicle_id]}]")
            seen.setdefault(vehicle_id, number)
    return problems


def agent_auth_problems(auth: AgentZenohConfig, router: str | None) -> list[str]:
    """The authentication settings of the agents' network that cannot work with its layout (files are checked at start).

    Without a router every session (the GCS and each agent) listens and
    connects to the others; with one, each only connects to the router,
    which checks who connects.
    """
    key = "zenoh"
    problems = []
    if (auth.tls_cert is None) != (auth.tls_key is None):
        problems.append(f"{key}.tls_cert/tls_key: give both the certificate and its private key, or neither")
    if auth.tls_cert is not None and auth.tls_root_ca is None:
        problems.append(f"{key}.tls_root_ca: needed with tls_cert (the CA that signed the other sides' certificates)")
    if auth.tls_mutual and (auth.tls_cert is None or auth.tls_root_ca is None):
        problems.append(f"{key}.tls_mutual: needs tls_root_ca, tls_cert and tls_key")
    if auth.password is not None and auth.user is None:
        problems.append(f"{key}.password: given without user")
    if router is None:
        if auth.tls and auth.tls_cert is None:
            problems.append(f"{key}.tls_cert: with TLS and no router every agent and the GCS listen, so each needs tls_cert and tls_key")
        if auth.user is not None and auth.credentials_file is None:
            problems.append(
                f"{key}.credentials_file: with user and no router every agent and the GCS listen, "
                "so each needs the user:password lines it accepts"
            )
        if auth.credentials_file is not None and auth.user is None:
            problems.append(f"{key}.user: with credentials_file and no router the agents connect to each other: give the user they present")
    else:
        if auth.credentials_file is not None:
            problems.append(
                f"{key}.credentials_file: with a router only the router checks who connects; remove it (put it in the router's configuration)"
            )
        if auth.tls != router.startswith("tls/"):
            problems.append(
                f"router: {router!r}: "
                + ("TLS (zenoh.tls_root_ca) needs a tls/ router endpoint" if auth.tls else "a tls/ router endpoint needs zenoh.tls_root_ca")
            )
    return problems
