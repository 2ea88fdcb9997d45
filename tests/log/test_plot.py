"""``gcs.log.plot`` on a log of many vehicles: the nearest-neighbour form of the distance figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gcs.config.models import MissionConfig
from gcs.log import FlightLogWriter, read_flight_log
from gcs.log.plot import MAX_PAIRS_DRAWN, plot_distances, thresholds_of
from tests.log.conftest import make_tick

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def test_a_swarm_too_big_for_a_line_per_pair_is_plotted_by_nearest_neighbour(tmp_path: Path, mission: MissionConfig) -> None:
    rng = np.random.default_rng(5)
    count = 12
    assert count * (count - 1) // 2 > MAX_PAIRS_DRAWN
    with FlightLogWriter(tmp_path / "big.mcap", mission) as writer:
        for step in range(15):
            writer.write_tick(make_tick(step, rng, count=count))
    flight_log = read_flight_log(tmp_path / "big.mcap")
    thresholds = thresholds_of(flight_log)
    written = plot_distances(flight_log, flight_log.positions_array(), flight_log.times_s(), thresholds, tmp_path / "distances.png")
    assert written.read_bytes().startswith(PNG_MAGIC)
    assert thresholds.separation_m == mission.separation_m
    assert thresholds.downdraft_radius_m == mission.safety.downdraft.radius_m
    np.testing.assert_array_equal(thresholds.goals_m, np.asarray(mission.goals.positions_m))
