"""`algorithm.mode` and `algorithm.decentralised`: defaults, and bad values named by their key path."""

from __future__ import annotations

from pathlib import Path

import pytest

from gcs.config.loader import MissionFileError, load_mission
from gcs.config.models import AlgorithmMode

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _load_changed(tmp_path: Path, old: str, new: str):
    text = (EXAMPLES / "sim-decentralised.yaml").read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "mission.yaml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return load_mission(path)


def test_missions_are_centralised_unless_they_say_otherwise() -> None:
    assert load_mission(EXAMPLES / "sim-search.yaml").algorithm.mode is AlgorithmMode.CENTRALISED
    config = load_mission(EXAMPLES / "sim-decentralised.yaml")
    assert config.algorithm.mode is AlgorithmMode.DECENTRALISED
    assert config.params == load_mission(EXAMPLES / "sim-search.yaml").params  # the network settings are no hyperparameters


@pytest.mark.parametrize(
    ("old", "new", "problem"),
    [
        ("loss: 0.0 ", "loss: 1.5 ", "algorithm.decentralised.loss: "),
        ("latency_ms: 0.0", "latency_ms: -50", "algorithm.decentralised.latency_ms: "),
        ("mode: decentralised", "mode: swarm", "algorithm.mode: "),
        ("partitions: []", "partitions: [[sim1, sim9]]", "algorithm.decentralised.partitions[0]: 'sim9' is not a vehicle id"),
        (
            "partitions: []",
            "partitions: [[sim1], [sim2, sim1]]",
            "algorithm.decentralised.partitions[1]: 'sim1' is already in partitions[0]",
        ),
        ("router: null", "router: null\n    spawn: false", "algorithm.decentralised.spawn: false needs algorithm.decentralised.router"),
        ("latency_ms: 0.0", "latency_mss: 0.0", "algorithm.decentralised.latency_mss: unknown key"),
        ("router: null", "router: 192.0.2.10", "algorithm.decentralised.router: "),
    ],
)
def test_bad_settings_name_their_key(tmp_path: Path, old: str, new: str, problem: str) -> None:
    with pytest.raises(MissionFileError) as caught:
        _load_changed(tmp_path, old, new)
    assert any(line.startswith(problem) for line in caught.value.problems), caught.value.report()
