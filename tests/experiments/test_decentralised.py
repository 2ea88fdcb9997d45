"""`flysafe experiment decentralised`: the same runs centralised and decentralised, tiny sizes."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from gcs.cli import main
from gcs.experiments.decentralised import CENTRALISED, Condition, StudySettings, run_study, verdicts
from gcs.experiments.protocol import StudyProtocol

TINY = StudyProtocol(max_steps=300)


def test_without_loss_or_latency_the_decentralised_runs_are_the_centralised_ones() -> None:
    rows = run_study(TINY, StudySettings(runs=6, swarm_size=4), [Condition(0.0, 0.0), Condition(0.5, 200.0)])
    central, same, lossy = rows
    assert central.mode == CENTRALISED and central.condition is None
    assert (same.success_rate, same.search_time_s, same.crashes_per_run, same.min_separation_m) == pytest.approx(
        (central.success_rate, central.search_time_s, central.crashes_per_run, central.min_separation_m)
    )
    assert same.sent_per_vehicle_s == pytest.approx(10.0) and same.received_per_vehicle_s == pytest.approx(30.0)
    assert lossy.received_per_vehicle_s < 0.7 * same.received_per_vehicle_s
    assert lossy.max_staleness_s >= 0.2 and lossy.mean_staleness_s >= 0.2
    assert same.wire_bytes_per_vehicle_s > central.wire_bytes_per_vehicle_s
    assert verdicts(rows)[0].startswith("- loss 0%, latency 0 ms: as centralised")


def test_a_short_range_splits_the_swarm_and_costs_success() -> None:
    settings = StudySettings(runs=8, swarm_size=4)
    rows = run_study(TINY, replace(settings, comm_radius_m=0.5), [Condition(0.0, 0.0)])
    everyone_heard = (settings.swarm_size - 1) * TINY.rate_hz
    assert rows[1].received_per_vehicle_s < 0.5 * everyone_heard
    assert rows[1].search_time_s > rows[0].search_time_s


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
    assert "| centralised |" in printed and "5 rows of 3 runs" in printed
    report = (out / "REPORT.md").read_text(encoding="utf-8")
    assert "## Where decentralised wins and loses" in report and report.count("| decentralised |") == 4
    assert "--loss 0,0.2 --latency-ms 0,200 --runs 3 --size 3" in report
    assert len(json.loads((out / "rows.json").read_text(encoding="utf-8"))) == 5


@pytest.mark.parametrize(
    ("flag", "value"), [("--loss", "0,1.5"), ("--latency-ms", "fast"), ("--latency-ms", "-5"), ("--partitions", "0,1;1,2")]
)
def test_bad_values_are_refused_with_the_flag_named(flag: str, value: str, capsys) -> None:
    with pytest.raises(SystemExit):
        main(["experiment", "decentralised", flag, value])
    assert flag in capsys.readouterr().err
