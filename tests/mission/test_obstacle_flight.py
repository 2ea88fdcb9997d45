"""Closed loop: ``flysafe run examples/sim-obstacles.yaml --fast`` finds both goals and no vehicle ever enters an obstacle."""

from pathlib import Path

import numpy as np

from gcs.config.dry_run import load_checked_mission
from gcs.config.obstacles import obstacle_set
from gcs.mission import Mission, Outcome
from gcs.safety import Rule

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
