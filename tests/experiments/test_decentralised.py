"""`flysafe experiment decentralised`: the same runs centralised and decentralised, tiny sizes."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from gcs.cli import main
from gcs.experiments.batch import run_batch
from gcs.experiments.decentralised import CENTRALISED, DECENTRALISED, CentralOverNetwork, Condition, StudySettings, run_study, verdicts
from gcs.experiments.protocol import StudyProtocol
from gcs.swarm.network import NetworkModel
from gcs.swarm.params import AlgorithmName
from gcs.swarm.search import SwarmSearch
from gcs.swarm.streams import RunStreams

TINY = StudyProtocol(max_steps=300)


def test_without_loss_or_latency_both_modes_are_the_centralised_runs() -> None:
    settings = StudySettings(runs=6, swarm_size=4)
    plain = run_batch(TINY, settings.algorithm, settings.swarm_size, settings.runs, settings.seed)
    rows = run_study(TINY, settings, [Condition(0.0, 0.0), Condition(0.5, 200.0)])
    central, same, lossy_central, lossy = rows
    assert [row.mode for row in rows] == [CENTRALISED, DECENTRALISED] * 2
    expected = (float(np.mean(plain.found_all)), float(np.mean(plain.crashes)), float(np.min(plain.min_separation_m)))
    for row in (central, same):
        assert (row.success_rate, row.crashes_per_run, row.min_separation_m) == pytest.approx(expected)
        assert row.search_time_s == pytest.approx(float(np.mean(plain.steps_to_all(TINY.max_steps))) / TINY.rate_hz)
    assert central.sent_per_vehicle_s == pytest.approx(20.0) and central.received_per_vehicle_s == pytest.approx(20.0)
    assert same.sent_per_vehicle_s == pytest.approx(10.0) and same.received_per_vehicle_s == pytest.approx(30.0)
    assert lossy.received_per_vehicle_s < 0.7 * same.received_per_vehicle_s
    assert lossy_central.received_per_vehicle_s < 0.7 * central.received_per_vehicle_s
    assert lossy.max_staleness_s >= 0.2 and lossy_central.mean_staleness_s >= 0.2
    assert same.wire_bytes_per_vehicle_s > central.wire_bytes_per_vehicle_s
    assert verdicts(rows)[0].startswith("- loss 0%, latency 0 ms: as centralised")
    assert len(verdicts(rows)) == 2


def test_a_short_range_splits_the_swarm_and_costs_success() -> None:
    settings = StudySettings(runs=8, swarm_size=4)
    central, short = run_study(TINY, replace(settings, comm_radius_m=0.5), [Condition(0.0, 0.0)])
    everyone_heard = (settings.swarm_size - 1) * TINY.rate_hz
    assert short.received_per_vehicle_s < 0.5 * everyone_heard
    assert short.search_time_s > central.search_time_s


def test_a_partition_halves_what_the_agents_hear(tmp_path, capsys) -> None:
    out = tmp_path / "split"
    assert main(["experiment", "decentralised", "--loss", "0", "--latency-ms", "0", "--runs", "2", "--size", "4",
                 "--partitions", "0,1;2,3", "--max-steps", "100", "--out", str(out)]) == 0  # fmt: skip
    rows = json.loads((out / "rows.json").read_text(encoding="utf-8"))
    assert rows[1]["received_per_vehicle_s"] == pytest.approx(10.0)  # one neighbour heard of three
    assert '--partitions "0,1;2,3"' in (out / "REPORT.md").read_text(encoding="utf-8")


def test_the_command_writes_the_report(tmp_path, capsys) -> None:
    out = tmp_path / "study"
    args = ["experiment", "decentralised", "--loss", "0,0.2", "--latency-ms", "0,200", "--runs", "3", "--size", "3",
            "--max-steps", "200", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "| centralised |" in printed and "8 rows of 3 runs" in printed
    report = (out / "REPORT.md").read_text(encoding="utf-8")
    assert (
        "## Where decentralised wins and loses" in report
        and report.count("| decentralised |") == 4
        and report.count("| centralised |") == 4
    )
    assert "--loss 0,0.2 --latency-ms 0,200 --runs 3 --size 3" in report
    assert len(json.loads((out / "rows.json").read_text(encoding="utf-8"))) == 8


@pytest.mark.parametrize(
    ("flag", "value"), [("--loss", "0,1.5"), ("--latency-ms", "fast"), ("--latency-ms", "-5"), ("--partitions", "0,1;1,2")]
)
def test_bad_values_are_refused_with_the_flag_named(flag: str, value: str, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["experiment", "decentralised", flag, value])
    assert flag in capsys.readouterr().err


def _search_at(position: np.ndarray) -> SwarmSearch:
    search = SwarmSearch(AlgorithmName.FFPSO_GRAV, TINY.algorithm_params, np.array(TINY.goals_m), TINY.detection_radius_m,
                         RunStreams.for_runs(1, len(position)), batch_shape=(len(position),))  # fmt: skip
    search.observe(0, position)
    return search


def test_centralised_over_a_slow_link_flies_its_setpoints_late() -> None:
    position = np.random.default_rng(2).uniform(1.0, 4.0, (2, 3, 3))
    start = np.full((2, 3, 3), 0.3)
    steering = CentralOverNetwork(AlgorithmName.FFPSO_GRAV, NetworkModel(latency_s=0.1), TINY, np.random.default_rng(0))
    search = _search_at(position)
    np.testing.assert_array_equal(steering.steer(0, search, position, start), start)  # nothing has arrived yet
    assert not np.allclose(steering.steer(1, search, position, start), start)  # step 0's setpoints, one step late


def test_centralised_over_a_dead_link_keeps_the_last_command_and_stale_poses() -> None:
    position = np.random.default_rng(3).uniform(1.0, 4.0, (2, 3, 3))
    start = np.full((2, 3, 3), 0.3)
    steering = CentralOverNetwork(AlgorithmName.FFPSO_GRAV, NetworkModel(loss=1.0), TINY, np.random.default_rng(0))
    search = _search_at(position)
    for step in range(5):
        np.testing.assert_array_equal(steering.steer(step, search, position, start), start)
    assert steering.counters.delivered == 0 and steering.counters.max_staleness_s == pytest.approx(0.4)
