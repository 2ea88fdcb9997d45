"""The same figures on every machine: nothing in a flight or the study depends on numpy's CPU dispatch.

numpy picks SIMD code for some functions at run time (AVX-512 on this
machine, AVX2 or plain C on another), and some of those (a general
``power``, ``exp``, ``log``, the trigonometric functions) round their last
bit differently per path. The swarm is chaotic: one bit becomes another
flight within a few hundred steps. Each check runs once as numpy chooses and
once in a child with every dispatched feature switched off
(``NPY_DISABLE_CPU_FEATURES``), and the results must be identical.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
from numpy._core._multiarray_umath import __cpu_dispatch__

from gcs.swarm.fields import inverse_power

REPO_ROOT = Path(__file__).resolve().parents[2]

MISSION = """
name: dispatch check
seed: 3
arena: {max_m: [10, 10, 5]}
vehicles: [{id: a, driver: sim}, {id: b, driver: sim}, {id: c, driver: sim}, {id: d, driver: sim}, {id: e, driver: sim}]
goals: {positions_m: [[3, 5, 2.5]], detection_radius_m: 0.000001}
loop: {max_steps: 150}
takeoff: {duration_s: 1.0}
log: {enabled: false}
"""

PROGRAM = """
import json, sys
import numpy as np
from gcs.config.loader import parse_mission
from gcs.experiments.batch import run_batch
from gcs.experiments.protocol import StudyProtocol
from gcs.mission import Mission
from gcs.swarm.params import AlgorithmName
import asyncio

batch = run_batch(StudyProtocol(max_steps=300), AlgorithmName.FFPSO_GRAV, 5, 40, 11)
mission = Mission(parse_mission(sys.stdin.read()), fast=True, log_path=False)
summary = asyncio.run(mission.run())
positions = mission.bus.arrays(mission.vehicle_ids).positions_m
print(json.dumps({
    "batch": [batch.steps_to_goal.tolist(), batch.crashes.tolist(), batch.min_separation_m.tolist()],
    "mission": [summary.steps, float(summary.min_separation_m), positions.tobytes().hex()],
}))
"""


def run(disabled: list[str]) -> dict:
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(disabled)}
    env.pop("NPY_ENABLE_CPU_FEATURES", None)
    done = subprocess.run(
        [sys.executable, "-c", PROGRAM], input=MISSION, capture_output=True, text=True, cwd=REPO_ROOT, env=env, timeout=120, check=False
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.splitlines()[-1])


def test_a_flight_and_a_batch_of_the_study_are_the_same_bits_with_and_without_simd_dispatch():
    as_chosen, plain = run([]), run(list(__cpu_dispatch__))
    assert as_chosen["mission"] == plain["mission"]
    assert as_chosen["batch"] == plain["batch"]


def test_inverse_power_is_power_to_the_last_bits_and_exact_in_its_own_operations():
    rng = np.random.default_rng(5)
    base = rng.uniform(1e-3, 10.0, 10_000)
    for p in (0.5, 1.0, 1.5, 2.0, 3.5):
        ours, theirs = inverse_power(base, p), base ** (-p)
        assert np.allclose(ours, theirs, rtol=4 * np.finfo(float).eps, atol=0.0), p
    assert np.array_equal(inverse_power(base, 1.5), 1.0 / (base * np.sqrt(base)))
    assert np.array_equal(inverse_power(base, 0.7), base**-0.7)  # not a half-whole exponent: numpy's power
