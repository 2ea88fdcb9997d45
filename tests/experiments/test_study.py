"""Study cells, outputs, sweeps and the Dask path."""

import json

import numpy as np
import pytest

from gcs.cli import main
from gcs.experiments.protocol import StudyProtocol
from gcs.experiments.study import cell_seed, group_cells, make_cells, run_cells
from gcs.experiments.sweep import (
    SweepSpecError,
    apply_point,
    parse_param,
    run_sweep,
    sweep_points,
)
from gcs.swarm.params import AlgorithmName

SMALL = StudyProtocol(max_steps=300)


def test_cell_seeds_depend_only_on_identity():
    assert cell_seed(1, AlgorithmName.PSO, 3) == cell_seed(1, AlgorithmName.PSO, 3)
    assert len({cell_seed(1, algorithm, size) for algorithm in AlgorithmName for size in range(2, 11)}) == 36


def test_results_do_not_depend_on_workers_or_order():
    cells = make_cells(SMALL, [AlgorithmName.PSO, AlgorithmName.FFPSO_GRAV], [2, 4], 8, seed=3)
    serial = run_cells(cells, workers=1)
    parallel = run_cells(list(reversed(cells)), workers=2)[::-1]
    for (cell_a, a), (cell_b, b) in zip(serial, parallel, strict=True):
        assert cell_a == cell_b
        np.testing.assert_array_equal(a.steps_to_goal, b.steps_to_goal)
        np.testing.assert_array_equal(a.crashes, b.crashes)


def test_groups_go_smallest_swarms_first_and_the_last_is_shared_out():
    cells = make_cells(SMALL, list(AlgorithmName), [5, 2, 3], 10, seed=1)
    groups = group_cells(cells, workers=2)
    sizes = [{cells[index].swarm_size for index in group} for group in groups]
    assert sizes == [{2}, {3}, {5}, {5}]
    assert sorted(index for group in groups for index in group) == list(range(len(cells)))
    assert [len(group) for group in group_cells(cells)] == [4, 4, 4]  # one worker: nothing to share out


def test_paper_command_writes_every_output(tmp_path):
    out = tmp_path / "paper"
    code = main(
        [
            "experiment",
            "paper",
            "--runs",
            "6",
            "--sizes",
            "2-4",
            "--algorithms",
            "pso,ffpso-grav",
            "--seed",
            "7",
            "--max-steps",
            "150",
            "--out",
            str(out),
            "--workers",
            "1",
        ]
    )
    assert code == 0
    for name in ("runs.csv", "summary.json", "table1.md", "fig4.png", "REPORT.md"):
        assert (out / name).stat().st_size > 0
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary) == 6
    record = summary[0]
    for key in (
        "algorithm",
        "swarm_size",
        "runs",
        "mean_crashes",
        "mean_steps",
        "success_rate",
        "crashes_ci95",
        "steps_ci95",
        "success_ci95",
    ):
        assert key in record
    assert record["runs"] == 6
    assert (out / "fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len((out / "runs.csv").read_text().splitlines()) == 1 + 6 * 6
    report = (out / "REPORT.md").read_text()
    assert "| source | claim | verdict | evidence |" in report
    assert "| Table I | PSO-CA never crashes | not tested |" in report
    assert "at most 150 steps at 10 Hz" in report
    assert all(record["mean_steps"] <= 150 for record in summary)


def test_paper_command_with_goal_sets_and_readings(tmp_path):
    out = tmp_path / "paper"
    code = main(
        [
            "experiment",
            "paper",
            "--runs",
            "4",
            "--sizes",
            "2,3",
            "--goals",
            "near-walls",
            "--goal-sets",
            "paper",
            "--compare-readings",
            "per-step",
            "--max-steps",
            "150",
            "--out",
            str(out),
            "--workers",
            "1",
            "--no-runs-csv",
        ]
    )
    assert code == 0
    assert not (out / "runs.csv").exists()
    records = json.loads((out / "summary.json").read_text())
    assert {(r["reading"], r["goal_set"]) for r in records} == {
        ("per-second-paper-body", "near-walls"),
        ("per-step", "near-walls"),
        ("per-second-paper-body", "paper"),
    }
    report = (out / "REPORT.md").read_text()
    assert "## Readings of the protocol, side by side" in report and "## Held-out goal sets" in report
    assert "| claim | `near-walls` | `paper` |" in report


def test_param_specs_parse_ranges_and_lists():
    assert parse_param("safety_distance=0.2:0.8:0.2") == ("safety_distance", [0.2, 0.4, 0.6, 0.8])
    assert parse_param("theta3=0.5,1,2") == ("theta3", [0.5, 1.0, 2.0])
    assert len(sweep_points([("theta3", [1.0, 2.0]), ("p", [1.0, 1.5, 2.0])])) == 6
    protocol = apply_point(StudyProtocol(), {"safety_distance": 0.6, "detection_radius": 0.3})
    assert protocol.params.safety_distance_m == 0.6 and protocol.detection_radius_m == 0.3
    for bad in ("theta3", "nosuch=1,2", "theta3=a,b", "p=2:1:0.5"):
        with pytest.raises(SweepSpecError):
            parse_param(bad)


def test_sweep_on_a_local_dask_cluster_matches_the_local_run():
    from distributed import Client, LocalCluster

    points = sweep_points([parse_param("theta3=0.5,2")])
    local = run_sweep(SMALL, points, [AlgorithmName.FFPSO_LIN], [3], 6, seed=9, workers=1)
    cluster_options = {
        "n_workers": 1,
        "threads_per_worker": 2,
        "processes": False,
        "protocol": "tcp",
        "host": "127.0.0.1",
        "dashboard_address": None,
    }
    with LocalCluster(**cluster_options) as cluster, Client(cluster.scheduler_address) as client:
        remote = run_sweep(SMALL, points, [AlgorithmName.FFPSO_LIN], [3], 6, seed=9, executor=client.get_executor())
    assert [row.summary for row in remote] == [row.summary for row in local]
    assert [row.point for row in remote] == [{"theta3": 0.5}, {"theta3": 2.0}]


def test_sweep_command(tmp_path):
    code = main(
        [
            "experiment",
            "sweep",
            "--param",
            "theta3=0.5,1",
            "--runs",
            "4",
            "--sizes",
            "3",
            "--algorithms",
            "ffpso-lin",
            "--out",
            str(tmp_path),
            "--workers",
            "1",
        ]
    )
    assert code == 0
    assert len((tmp_path / "sweep.csv").read_text().splitlines()) == 3
    assert main(["experiment", "sweep", "--param", "bogus=1", "--out", str(tmp_path)]) == 2
