"""Claims and REPORT.md come from the data: summaries built to agree, then changed to flip each verdict."""

from dataclasses import replace

import pytest

from gcs.experiments.claims import Verdict, check_claims
from gcs.experiments.protocol import READINGS, StudyProtocol
from gcs.experiments.report import RunFacts, report_markdown
from gcs.experiments.summary import CellSummary, paper_table1
from gcs.experiments.variants import Variant, VariantResult
from gcs.swarm.params import AlgorithmName as A

SIZES = range(2, 11)
PAPER = paper_table1()
PSO_STEPS = [1000, 700, 600, 500, 450, 400, 380, 360, 340]
STEPS = {
    A.PSO: PSO_STEPS,
    A.FFPSO_LIN: [s / 1.42 for s in PSO_STEPS],
    A.PSO_CA: [1190, 1170, 1185, 1175, 1180, 1172, 1188, 1178, 1183],  # no trend: "does not benefit"
    A.FFPSO_GRAV: [1195, 1150, 800, 700, 650, 600, 560, 540, 520],  # slower than PSO-CA at N=2 only
}


def cell(algorithm: A, size: int, crashes: float, steps: float, success: float = 1.0) -> CellSummary:
    return CellSummary(
        algorithm=algorithm.value,
        swarm_size=size,
        runs=500,
        mean_crashes=crashes,
        crashes_ci95=(crashes * 0.8, crashes * 1.2),
        mean_steps=steps,
        steps_ci95=(steps - 10, steps + 10),
        success_rate=success,
        success_ci95=(max(0.0, success - 0.05), min(1.0, success + 0.05)),
        mean_steps_when_found=steps,
        mean_min_separation_m=0.2,
        paper_mean_crashes=PAPER[(algorithm, size)],
        found_first_rate=success,
    )


def paper_like() -> dict[tuple[A, int], CellSummary]:
    """Summaries with the paper's crash counts and steps shaped as its text describes."""
    return {(a, n): cell(a, n, PAPER[(a, n)], STEPS[a][n - 2]) for a in A for n in SIZES}


def verdicts(table: dict[tuple[A, int], CellSummary]) -> dict[str, Verdict]:
    return {claim.key: claim.verdict for claim in check_claims(list(table.values()))}


def changed(table, algorithm: A, size: int, **changes):
    out = dict(table)
    out[(algorithm, size)] = replace(out[(algorithm, size)], **changes)
    return out


def test_paper_like_summaries_agree_with_every_claim():
    result = verdicts(paper_like())
    assert set(result.values()) == {Verdict.AGREES}, result
    assert len(result) == 16


FLIPS = {
    "pso_far_more": lambda t: changed(t, A.PSO, 5, mean_crashes=0.1),
    "ca_never": lambda t: changed(t, A.PSO_CA, 4, mean_crashes=0.002),
    "grav_never": lambda t: changed(t, A.FFPSO_GRAV, 9, mean_crashes=0.002),
    "lin_rare": lambda t: changed(t, A.FFPSO_LIN, 6, mean_crashes=0.5),
    "lin_table": lambda t: changed(t, A.FFPSO_LIN, 7, mean_crashes=0.024 * 4),
    "lin_two_drones": lambda t: changed(t, A.FFPSO_LIN, 2, mean_crashes=0.05),
    "time_falls_pso": lambda t: {**t, **{(A.PSO, n): replace(t[(A.PSO, n)], mean_steps=300 + 10 * n) for n in SIZES}},
    "time_falls_pso-ca": lambda t: {**t, **{(A.PSO_CA, n): replace(t[(A.PSO_CA, n)], mean_steps=1200 - 10 * n) for n in SIZES}},
    "time_falls_ffpso-lin": lambda t: {**t, **{(A.FFPSO_LIN, n): replace(t[(A.FFPSO_LIN, n)], mean_steps=200 + n) for n in SIZES}},
    "time_falls_ffpso-grav": lambda t: {**t, **{(A.FFPSO_GRAV, n): replace(t[(A.FFPSO_GRAV, n)], mean_steps=600 + n) for n in SIZES}},
    "lin_faster_than_ca": lambda t: changed(t, A.FFPSO_LIN, 4, mean_steps=1186),
    "lin_faster_than_grav": lambda t: changed(t, A.FFPSO_LIN, 5, mean_steps=701),
    "lin_faster_than_pso": lambda t: changed(changed(t, A.FFPSO_LIN, 8, mean_steps=390), A.FFPSO_LIN, 9, mean_steps=370),
    "lin_speedup": lambda t: {**t, **{(A.FFPSO_LIN, n): replace(t[(A.FFPSO_LIN, n)], mean_steps=PSO_STEPS[n - 2] / 1.05) for n in SIZES}},
    "grav_faster_than_ca": lambda t: changed(t, A.FFPSO_GRAV, 5, mean_steps=1190),
    "grav_n3": lambda t: changed(t, A.FFPSO_GRAV, 3, mean_steps=300),
}


@pytest.mark.parametrize("key", sorted(FLIPS))
def test_each_claim_flips_with_its_data(key):
    flipped = verdicts(FLIPS[key](paper_like()))
    assert flipped[key] is Verdict.DISAGREES


def test_missing_data_is_not_tested_rather_than_agreeing():
    only_pso = [s for (a, n), s in paper_like().items() if a is A.PSO]
    result = verdicts({(A.PSO, s.swarm_size): s for s in only_pso})
    assert result["ca_never"] is Verdict.NOT_TESTED
    assert result["lin_table"] is Verdict.NOT_TESTED
    assert result["time_falls_pso"] is Verdict.AGREES


def _report(table) -> str:
    protocol = StudyProtocol()
    main = VariantResult(Variant("per-second-paper-body", "paper", protocol), [], list(table.values()))
    other = VariantResult(Variant("per-step", "paper", READINGS["per-step"]), [], list(table.values()))
    return report_markdown(main, [main, other], [main], RunFacts(elapsed_s=1.0, workers=2, load_average=0.5))


def test_the_report_flips_with_the_verdict_and_names_the_reason():
    agreeing = _report(paper_like())
    row = "| Sec. V-B | FFPSO-GRAV with 3 drones takes around 1200 steps"
    assert f"{row} (about 2 minutes; within 20%) | agrees |" in agreeing
    assert "Where the disagreeing claims fail" not in agreeing
    failing = _report(FLIPS["grav_n3"](paper_like()))
    assert f"{row} (about 2 minutes; within 20%) | disagrees |" in failing
    assert "300 steps is 75% below 1200" in failing


def test_the_narrative_comes_from_the_numbers():
    table = paper_like()
    assert "Our PSO counts are at or above it at N = 2, 3, 4, 5, 6, 7, 8, 9, 10" in _report(table)
    lower = {**table, **{(A.PSO, n): replace(table[(A.PSO, n)], mean_crashes=1.0) for n in range(3, 11)}}
    text = _report(lower)
    assert "Our PSO counts are below the paper's at N = 3, 4, 5, 6, 7, 8, 9, 10 and at or above it at N = 2" in text
    # The two-drone lines quote the success rates they are given.
    two = changed(table, A.PSO, 2, success_rate=0.37, found_first_rate=0.61)
    assert "PSO: both goals found in 37% of two-drone runs (three drones: 100%); the first goal in 61%" in _report(two)


def test_the_readings_table_states_the_rule_and_whether_the_default_meets_it():
    table = paper_like()
    text = _report(table)
    assert "By that rule it is the best of the readings compared here." in text
    protocol = StudyProtocol()
    worse = {**table, **{(A.FFPSO_LIN, n): replace(table[(A.FFPSO_LIN, n)], mean_crashes=1.0) for n in range(3, 11)}}
    main = VariantResult(Variant("per-second-paper-body", "paper", protocol), [], list(worse.values()))
    other = VariantResult(Variant("per-step", "paper", READINGS["per-step"]), [], list(table.values()))
    flipped = report_markdown(main, [main, other], [main], RunFacts(1.0, 2))
    assert "By that rule `per-step` does better here (8 of 8 sizes" in flipped
    assert "the default should be revisited" in flipped


def test_the_stranded_section_counts_what_the_summaries_say():
    table = paper_like()
    assert "- N = 5 is more than" not in _report(table)
    # 36 crashes in 500 runs (4x the paper's 0.018), 14 of them in one stranded run.
    stranded = changed(table, A.FFPSO_LIN, 5, mean_crashes=0.072, stranded_runs=1, stranded_crashes=14, failed_runs=1)
    text = _report(stranded)
    assert "| 5 | 0.072 (0.018) | 1 | 14 | 0.044 | 1 |" in text
    assert "- N = 5 is more than 3x Table I; 14 of its 36 crashes come from 1 stranded run(s)." in text
    assert "- At N >= 3, 1 of FFPSO-LIN's 1 failed runs are stranded." in text


def test_the_report_names_the_wall_rule_it_ran_with():
    from gcs.experiments.protocol import WallRule

    table = paper_like()
    assert "This study's wall rule is `reflect`" in _report(table)
    stopped = VariantResult(Variant("per-second-paper-body", "paper", StudyProtocol(walls=WallRule.STOP)), [], list(table.values()))
    text = report_markdown(stopped, [stopped], [stopped], RunFacts(1.0, 2))
    assert (
        "This study's wall rule is `stop`" in text
        and "is `stop`: the command with the component that pointed through the wall dropped" in text
    )
