"""Closed loop: ``flysafe run examples/sim-obstacles.yaml --fast`` finds both goals and no vehicle ever enters an obstacle."""

from pathlib import Path

import numpy as np

from gcs.config.dry_run import load_checked_mission
from gcs.config.loader import load_mission
from gcs.config.obstacles import field_obstacles, obstacle_set
from gcs.console.commands import OperatorCommand
from gcs.mission import Mission, Outcome
from gcs.mission.operator import CommandContext, refusal
from gcs.mission.outcome import Phase
from gcs.safety import OperatorMode, Rule
from gcs.safety.geofence import Geofence

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sim-obstacles.yaml"


async def test_the_obstacle_example_finds_both_goals_and_never_enters_an_obstacle():
    config = load_checked_mission(EXAMPLE, fast=True)
    mission = Mission(config, fast=True, log_path=False)
    truth: list[np.ndarray] = []  # the simulator's true positions at every tick, every phase

    def record_truth(record):
        if record.phase != "connect":  # the simulator has every vehicle from the first tick after connecting
            truth.append(np.array(mission.world.positions_m))

    mission.subscribe_ticks(record_truth)
    summary = await mission.run()
    assert summary.outcome is Outcome.SUCCESS and summary.goals_found == 2
    assert summary.crashes == 0
    assert summary.interventions_by_rule[Rule.OBSTACLE] > 0, "the rule had work to do"
    assert summary.events_by_kind.get("obstacle_intrusion", 0) == 0
    positions_m = np.stack(truth)  # (ticks, N, 3)
    radii_m = np.array([vehicle.radius_m for vehicle in config.vehicles])
    body_gap_m = obstacle_set(config.obstacles).signed_distance_m(positions_m) - radii_m[:, None]
    assert len(truth) > summary.steps and body_gap_m.min() > 0.0, "no vehicle's body ever touched an obstacle"
    zone_gap_m = body_gap_m - config.safety.obstacle_margin_m
    assert zone_gap_m.min() > -0.02, "and none flew more than 2 cm into the margin"


def test_an_operator_goal_inside_an_obstacle_is_refused():
    config = load_mission(EXAMPLE)  # pillar-centre: radius 0.5 m at (5, 5), grown by 0.05 + 0.15 m
    zones = field_obstacles(config.obstacles, [vehicle.radius_m for vehicle in config.vehicles], config.safety.obstacle_margin_m)
    context = CommandContext(
        phase=Phase.SEARCH,
        vehicle_ids=tuple(vehicle.id for vehicle in config.vehicles),
        airborne=np.ones(5, dtype=bool),
        latched_commands=np.zeros(5, dtype=np.int8),
        operator_held=np.zeros(5, dtype=bool),
        search_paused=False,
        operator_mode=OperatorMode.NONE,
        goal_count=2,
        goal_index=0,
        fence=Geofence.from_config(config.arena, config.safety),
        obstacles=zones,
    )
    assert refusal(OperatorCommand.set_goal(1, (5.0, 5.6, 2.0)), context) == (
        "inside the obstacle pillar-centre (grown by the vehicles' radius and safety.obstacle_margin_m)"
    )
    assert refusal(OperatorCommand.set_goal(1, (5.0, 5.8, 2.0)), context) == ""
