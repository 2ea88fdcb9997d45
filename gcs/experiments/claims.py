"""The paper's claims about its simulation study (section V-A, Table I, Fig. 4), checked against summaries.

Every verdict is computed from the summaries passed in; nothing here knows
what the numbers "should" be beyond the paper's own figures. Each failing
claim carries the reason: the sizes and numbers where it fails.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from gcs.experiments.summary import PAPER_LIN_SPEEDUP, CellSummary, paper_table1
from gcs.swarm.params import AlgorithmName

FAR_MORE_FACTOR = 10.0
"""PSO "far more" crashes: at least this many times the worst other algorithm."""
RARE_CRASHES_PER_RUN = 0.1
"""FFPSO-LIN crashes "very few": under this many per run (the paper's are at most 0.05)."""
TABLE_FACTOR = 3.0
"""Table I reproduced: FFPSO-LIN within this factor of the paper at every size >= 3."""
SPEEDUP_TOLERANCE = 0.2
""""1.42 times faster": the mean step ratio within this fraction of 1.42."""
GRAV_N3_STEPS = 1200.0
""""It takes around 2 minutes (10 time steps per second) for FFPSO-GRAV ... swarm size of 3"."""
GRAV_N3_TOLERANCE = 0.2
TWO_DRONE_FACTOR = 5.0
"""FFPSO-LIN crashes "much higher with 2 drones": N = 2 at least this many times the mean over N >= 3."""
FALLS_RHO = -0.5
"""Search time falls with swarm size: Spearman rank correlation of size and mean steps below this."""


class Verdict(str, enum.Enum):
    AGREES = "agrees"
    DISAGREES = "disagrees"
    NOT_TESTED = "not tested"


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: where it is made, what it says, our verdict and the numbers behind it."""

    key: str
    source: str
    text: str
    verdict: Verdict
    evidence: str
    reason: str = ""  # for a disagreement: where and by how much it fails


Table = Mapping[int, CellSummary]


def by_algorithm(summaries: Sequence[CellSummary], algorithm: AlgorithmName) -> dict[int, CellSummary]:
    return {s.swarm_size: s for s in summaries if s.algorithm == algorithm.value}


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman rank correlation (0 when either side is constant)."""
    rank_x = np.argsort(np.argsort(x)).astype(float)
    rank_y = np.argsort(np.argsort(y)).astype(float)
    if rank_x.std() == 0 or rank_y.std() == 0:
        return 0.0
    return float(np.corrcoef(rank_x, rank_y)[0, 1])


def _verdict(ok: bool) -> Verdict:
    return Verdict.AGREES if ok else Verdict.DISAGREES


def _not_tested(key: str, source: str, text: str, needs: str) -> Claim:
    return Claim(key, source, text, Verdict.NOT_TESTED, f"needs {needs}")


def _pso_far_more(t: dict[AlgorithmName, dict[int, CellSummary]]) -> Claim:
    text = f"PSO crashes far more than the others (at least {FAR_MORE_FACTOR:g}x the worst other, sizes 3+)"
    pso = t[AlgorithmName.PSO]
    others = [t[a] for a in (AlgorithmName.PSO_CA, AlgorithmName.FFPSO_LIN, AlgorithmName.FFPSO_GRAV)]
    sizes = [n for n in sorted(pso) if n >= 3 and any(n in o for o in others)]
    if not sizes:
        return _not_tested("pso_far_more", "Table I", text, "PSO and another algorithm at sizes 3+")
    worst = {n: max(o[n].mean_crashes for o in others if n in o) for n in sizes}
    ratio = {n: pso[n].mean_crashes / max(worst[n], 0.01) for n in sizes}
    failing = [n for n in sizes if ratio[n] < FAR_MORE_FACTOR]
    evidence = ", ".join(f"N={n}: {pso[n].mean_crashes:.2f} vs {worst[n]:.3f}" for n in sizes)
    reason = "; ".join(f"N={n}: PSO {pso[n].mean_crashes:.2f} is only {ratio[n]:.1f}x the worst other ({worst[n]:.3f})" for n in failing)
    return Claim("pso_far_more", "Table I", text, _verdict(not failing), evidence, reason)


def _never_crashes(key: str, name: str, table: Table) -> Claim:
    text = f"{name} never crashes"
    if not table:
        return _not_tested(key, "Table I", text, f"{name} runs")
    totals = {n: round(s.mean_crashes * s.runs) for n, s in sorted(table.items())}
    total = sum(totals.values())
    runs = sum(s.runs for s in table.values())
    reason = "; ".join(f"N={n}: {count} crashes in {table[n].runs} runs" for n, count in totals.items() if count)
    return Claim(key, "Table I", text, _verdict(total == 0), f"{total} crashes in {runs} runs", reason)


def _lin_rare(lin: Table) -> Claim:
    text = f"FFPSO-LIN crashes very rarely (under {RARE_CRASHES_PER_RUN:g} per run at sizes 3+; paper at most 0.05)"
    sizes = [n for n in sorted(lin) if n >= 3]
    if not sizes:
        return _not_tested("lin_rare", "Table I", text, "FFPSO-LIN at sizes 3+")
    failing = [n for n in sizes if lin[n].mean_crashes >= RARE_CRASHES_PER_RUN]
    evidence = ", ".join(f"N={n}: {lin[n].mean_crashes:.3f}" for n in sizes)
    reason = "; ".join(f"N={n}: {lin[n].mean_crashes:.3f} per run" for n in failing)
    return Claim("lin_rare", "Table I", text, _verdict(not failing), evidence, reason)


def lin_table_factors(lin: Table, paper: Mapping[tuple[AlgorithmName, int], float]) -> dict[int, float]:
    """Ours over the paper's FFPSO-LIN crashes per size >= 3 (inf where ours > 0 = paper, 0 where ours is 0)."""
    factors = {}
    for n in sorted(lin):
        reference = paper.get((AlgorithmName.FFPSO_LIN, n))
        if n < 3 or reference is None:
            continue
        ours = lin[n].mean_crashes
        factors[n] = ours / reference if reference > 0 else (np.inf if ours > 0 else 1.0)
    return factors


def _lin_matches_table(lin: Table, paper: Mapping[tuple[AlgorithmName, int], float]) -> Claim:
    text = f"Table I's FFPSO-LIN row (sizes 3+) reproduced within a factor of {TABLE_FACTOR:g}"
    factors = lin_table_factors(lin, paper)
    if not factors:
        return _not_tested("lin_table", "Table I", text, "FFPSO-LIN at sizes 3+ with the paper's figures")
    failing = [n for n, f in factors.items() if not (1.0 / TABLE_FACTOR <= f <= TABLE_FACTOR)]
    evidence = ", ".join(
        f"N={n}: {lin[n].mean_crashes:.3f} ({paper[(AlgorithmName.FFPSO_LIN, n)]:g}, x{f:.2f})" for n, f in factors.items()
    )
    reason = "; ".join(
        f"N={n}: {lin[n].mean_crashes:.3f} (95 % CI {lin[n].crashes_ci95[0]:.3f}-{lin[n].crashes_ci95[1]:.3f}) is {factors[n]:.2f}x the paper's {paper[(AlgorithmName.FFPSO_LIN, n)]:g}"
        for n in failing
    )
    return Claim("lin_table", "Table I", text, _verdict(not failing), evidence, reason)


def _lin_two_drones(lin: Table) -> Claim:
    text = f"FFPSO-LIN crashes much more with 2 drones than with 3+ (at least {TWO_DRONE_FACTOR:g}x the mean over 3+; paper 2.274 vs at most 0.05)"
    larger = [n for n in lin if n >= 3]
    if 2 not in lin or not larger:
        return _not_tested("lin_two_drones", "Sec. V-A", text, "FFPSO-LIN at size 2 and at sizes 3+")
    mean_larger = float(np.mean([lin[n].mean_crashes for n in larger]))
    ratio = lin[2].mean_crashes / max(mean_larger, 1e-3)
    evidence = f"N=2: {lin[2].mean_crashes:.3f}; mean over 3+: {mean_larger:.3f} (x{ratio:.1f})"
    reason = "" if ratio >= TWO_DRONE_FACTOR else f"N=2 is only {ratio:.1f}x the mean over sizes 3+"
    return Claim("lin_two_drones", "Sec. V-A", text, _verdict(ratio >= TWO_DRONE_FACTOR), evidence, reason)


def _time_falls(algorithm: AlgorithmName, table: Table) -> Claim:
    name = algorithm.value.upper()
    inverted = algorithm is AlgorithmName.PSO_CA
    text = f"{name} does not benefit from more drones (Fig. 4 caption)" if inverted else f"{name}: search time falls with swarm size"
    key = f"time_falls_{algorithm.value}"
    if len(table) < 3:
        return _not_tested(key, "Fig. 4", text, f"{name} at 3 or more sizes")
    sizes = sorted(table)
    steps = [table[n].mean_steps for n in sizes]
    rho = spearman(sizes, steps)
    falls = rho < FALLS_RHO
    evidence = f"Spearman {rho:+.2f}; mean steps " + ", ".join(f"{n}: {s:.0f}" for n, s in zip(sizes, steps, strict=True))
    ok = (not falls) if inverted else falls
    reason = ""
    if not ok:
        reason = (
            f"{name}'s steps fall from {steps[0]:.0f} to {steps[-1]:.0f} (Spearman {rho:+.2f})"
            if inverted
            else f"{name}'s steps do not fall with size (Spearman {rho:+.2f})"
        )
    return Claim(key, "Fig. 4", text, _verdict(ok), evidence, reason)


def _faster_everywhere(
    key: str, source: str, text: str, fast: Table, slow: Table, fast_name: str, slow_name: str, allowed_exceptions: int
) -> Claim:
    shared = sorted(set(fast) & set(slow))
    if not shared:
        return _not_tested(key, source, text, f"{fast_name} and {slow_name} at common sizes")
    slower_at = [n for n in shared if not fast[n].mean_steps < slow[n].mean_steps]
    evidence = f"faster at {len(shared) - len(slower_at)} of {len(shared)} sizes"
    reason = "; ".join(f"N={n}: {fast_name} {fast[n].mean_steps:.0f} vs {slow_name} {slow[n].mean_steps:.0f} steps" for n in slower_at)
    return Claim(key, source, text, _verdict(len(slower_at) <= allowed_exceptions), evidence, reason)


def lin_speedup(pso: Table, lin: Table) -> tuple[float, list[int]]:
    """Mean over shared sizes of PSO's mean steps over FFPSO-LIN's, and those sizes."""
    shared = sorted(set(pso) & set(lin))
    if not shared:
        return float("nan"), []
    return float(np.mean([pso[n].mean_steps / lin[n].mean_steps for n in shared])), shared


def _lin_speedup(pso: Table, lin: Table) -> Claim:
    text = f"FFPSO-LIN is {PAPER_LIN_SPEEDUP} times faster than PSO on average over sizes (within {SPEEDUP_TOLERANCE:.0%})"
    ratio, shared = lin_speedup(pso, lin)
    if not shared:
        return _not_tested("lin_speedup", "Sec. V-A", text, "PSO and FFPSO-LIN at common sizes")
    ok = abs(ratio / PAPER_LIN_SPEEDUP - 1.0) <= SPEEDUP_TOLERANCE
    per_size = ", ".join(f"{n}: {pso[n].mean_steps / lin[n].mean_steps:.2f}" for n in shared)
    reason = (
        ""
        if ok
        else f"mean ratio {ratio:.2f}, {'above' if ratio > PAPER_LIN_SPEEDUP else 'below'} {PAPER_LIN_SPEEDUP} by {abs(ratio / PAPER_LIN_SPEEDUP - 1):.0%}"
    )
    return Claim("lin_speedup", "Sec. V-A", text, _verdict(ok), f"mean ratio {ratio:.2f} (per size {per_size})", reason)


def _grav_n3(grav: Table) -> Claim:
    text = f"FFPSO-GRAV with 3 drones takes around {GRAV_N3_STEPS:.0f} steps (about 2 minutes; within {GRAV_N3_TOLERANCE:.0%})"
    if 3 not in grav:
        return _not_tested("grav_n3", "Sec. V-B", text, "FFPSO-GRAV at size 3")
    steps = grav[3].mean_steps
    ok = abs(steps / GRAV_N3_STEPS - 1.0) <= GRAV_N3_TOLERANCE
    evidence = f"{steps:.0f} steps (success {grav[3].success_rate:.0%}; failures count as the step limit)"
    reason = (
        ""
        if ok
        else f"{steps:.0f} steps is {abs(steps / GRAV_N3_STEPS - 1):.0%} {'below' if steps < GRAV_N3_STEPS else 'above'} {GRAV_N3_STEPS:.0f}"
    )
    return Claim("grav_n3", "Sec. V-B", text, _verdict(ok), evidence, reason)


ClaimCheck = Callable[[dict[AlgorithmName, dict[int, CellSummary]], Mapping[tuple[AlgorithmName, int], float]], Claim]

CLAIM_CHECKS: tuple[ClaimCheck, ...] = (
    lambda t, p: _pso_far_more(t),
    lambda t, p: _never_crashes("ca_never", "PSO-CA", t[AlgorithmName.PSO_CA]),
    lambda t, p: _never_crashes("grav_never", "FFPSO-GRAV", t[AlgorithmName.FFPSO_GRAV]),
    lambda t, p: _lin_rare(t[AlgorithmName.FFPSO_LIN]),
    lambda t, p: _lin_matches_table(t[AlgorithmName.FFPSO_LIN], p),
    lambda t, p: _lin_two_drones(t[AlgorithmName.FFPSO_LIN]),
    lambda t, p: _time_falls(AlgorithmName.PSO, t[AlgorithmName.PSO]),
    lambda t, p: _time_falls(AlgorithmName.FFPSO_LIN, t[AlgorithmName.FFPSO_LIN]),
    lambda t, p: _time_falls(AlgorithmName.FFPSO_GRAV, t[AlgorithmName.FFPSO_GRAV]),
    lambda t, p: _time_falls(AlgorithmName.PSO_CA, t[AlgorithmName.PSO_CA]),
    lambda t, p: _faster_everywhere(
        "lin_faster_than_ca",
        "Fig. 4",
        "FFPSO-LIN is faster than PSO-CA at every size",
        t[AlgorithmName.FFPSO_LIN],
        t[AlgorithmName.PSO_CA],
        "FFPSO-LIN",
        "PSO-CA",
        0,
    ),
    lambda t, p: _faster_everywhere(
        "lin_faster_than_grav",
        "Fig. 4",
        "FFPSO-LIN is faster than FFPSO-GRAV at every size",
        t[AlgorithmName.FFPSO_LIN],
        t[AlgorithmName.FFPSO_GRAV],
        "FFPSO-LIN",
        "FFPSO-GRAV",
        0,
    ),
    lambda t, p: _faster_everywhere(
        "lin_faster_than_pso",
        "Fig. 4",
        "FFPSO-LIN is faster than PSO at almost every size (all but one)",
        t[AlgorithmName.FFPSO_LIN],
        t[AlgorithmName.PSO],
        "FFPSO-LIN",
        "PSO",
        1,
    ),
    lambda t, p: _lin_speedup(t[AlgorithmName.PSO], t[AlgorithmName.FFPSO_LIN]),
    lambda t, p: _faster_everywhere(
        "grav_faster_than_ca",
        "Fig. 4",
        "FFPSO-GRAV is faster than PSO-CA at all sizes but one",
        t[AlgorithmName.FFPSO_GRAV],
        t[AlgorithmName.PSO_CA],
        "FFPSO-GRAV",
        "PSO-CA",
        1,
    ),
    lambda t, p: _grav_n3(t[AlgorithmName.FFPSO_GRAV]),
)
"""Every claim checked, in the order of REPORT.md."""


def check_claims(summaries: Sequence[CellSummary], paper: Mapping[tuple[AlgorithmName, int], float] | None = None) -> list[Claim]:
    """Verdicts on every claim of the paper's simulation results, from ``summaries`` alone."""
    tables = {algorithm: by_algorithm(summaries, algorithm) for algorithm in AlgorithmName}
    reference = paper_table1() if paper is None else paper
    return [check(tables, reference) for check in CLAIM_CHECKS]
