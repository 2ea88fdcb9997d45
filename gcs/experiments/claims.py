"""The paper's claims about its simulation study, checked against our results (REPORT.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gcs.experiments.protocol import StudyProtocol
from gcs.experiments.report import PAPER_LIN_SPEEDUP, CellSummary, table1_markdown
from gcs.swarm.params import AlgorithmName

FAR_MORE_FACTOR = 10.0
RARE_CRASHES_PER_RUN = 0.1
SPEEDUP_TOLERANCE = 0.2


@dataclass(frozen=True)
class Claim:
    text: str
    verdict: str  # "agrees" | "disagrees" | "not tested"
    evidence: str


def _by(summaries: Sequence[CellSummary], algorithm: AlgorithmName) -> dict[int, CellSummary]:
    return {s.swarm_size: s for s in summaries if s.algorithm == algorithm.value}


def _spearman(x: Sequence[float], y: Sequence[float]) -> float:
    rank_x = np.argsort(np.argsort(x)).astype(float)
    rank_y = np.argsort(np.argsort(y)).astype(float)
    if rank_x.std() == 0 or rank_y.std() == 0:
        return 0.0
    return float(np.corrcoef(rank_x, rank_y)[0, 1])


def check_claims(summaries: Sequence[CellSummary]) -> list[Claim]:
    pso = _by(summaries, AlgorithmName.PSO)
    ca = _by(summaries, AlgorithmName.PSO_CA)
    lin = _by(summaries, AlgorithmName.FFPSO_LIN)
    grav = _by(summaries, AlgorithmName.FFPSO_GRAV)
    claims: list[Claim] = []

    others = [ca, lin, grav]
    sizes = [size for size in sorted(pso) if size >= 3 and any(size in other for other in others)]
    if sizes:
        ratios = []
        for size in sizes:
            worst_other = max(other[size].mean_crashes for other in others if size in other)
            ratios.append(pso[size].mean_crashes / max(worst_other, 0.01))
        agrees = all(ratio >= FAR_MORE_FACTOR for ratio in ratios)
        evidence = ", ".join(f"N={size}: {pso[size].mean_crashes:.2f} vs at most {pso[size].mean_crashes / ratio:.3f}" for size, ratio in zip(sizes, ratios))
        claims.append(Claim(f"PSO crashes far more than the others (at least {FAR_MORE_FACTOR:g}x, sizes 3+)", "agrees" if agrees else "disagrees", evidence))
    else:
        claims.append(Claim("PSO crashes far more than the others", "not tested", "needs PSO and another algorithm at sizes 3+"))

    for name, table in (("PSO-CA", ca), ("FFPSO-GRAV", grav)):
        if table:
            total = sum(s.mean_crashes * s.runs for s in table.values())
            claims.append(Claim(f"{name} never crashes", "agrees" if total == 0 else "disagrees", f"{total:.0f} crashes in {sum(s.runs for s in table.values())} runs"))
        else:
            claims.append(Claim(f"{name} never crashes", "not tested", "not run"))

    lin_sizes = [size for size in sorted(lin) if size >= 3]
    if lin_sizes:
        worst = max(lin[size].mean_crashes for size in lin_sizes)
        evidence = ", ".join(f"N={size}: {lin[size].mean_crashes:.3f}" for size in sorted(lin))
        claims.append(Claim(f"FFPSO-LIN crashes rarely (under {RARE_CRASHES_PER_RUN:g} per run at sizes 3+; paper: at most 0.05)", "agrees" if worst < RARE_CRASHES_PER_RUN else "disagrees", evidence))
    else:
        claims.append(Claim("FFPSO-LIN crashes rarely", "not tested", "needs FFPSO-LIN at sizes 3+"))

    for algorithm, table in ((AlgorithmName.PSO, pso), (AlgorithmName.PSO_CA, ca), (AlgorithmName.FFPSO_LIN, lin), (AlgorithmName.FFPSO_GRAV, grav)):
        if len(table) < 3:
            continue
        sizes_sorted = sorted(table)
        steps = [table[size].mean_steps for size in sizes_sorted]
        rho = _spearman(sizes_sorted, steps)
        claims.append(
            Claim(
                f"{algorithm.value.upper()}: search time falls with swarm size" + (" (the paper says PSO-CA does not benefit)" if algorithm is AlgorithmName.PSO_CA else ""),
                "agrees" if (rho < -0.5) != (algorithm is AlgorithmName.PSO_CA) else "disagrees",
                f"Spearman rank correlation of size and mean steps {rho:+.2f}; mean steps " + ", ".join(f"{size}: {step:.0f}" for size, step in zip(sizes_sorted, steps)),
            )
        )

    shared = sorted(set(pso) & set(lin))
    if shared:
        ratio = float(np.mean([pso[size].mean_steps / lin[size].mean_steps for size in shared]))
        close = abs(ratio - PAPER_LIN_SPEEDUP) <= SPEEDUP_TOLERANCE
        claims.append(Claim(f"FFPSO-LIN is about {PAPER_LIN_SPEEDUP} times faster than PSO (mean over sizes of the step ratio)", "agrees" if close else "disagrees", f"ratio {ratio:.2f} over sizes {shared[0]}-{shared[-1]}"))
    shared = sorted(set(ca) & set(grav))
    if shared:
        faster = [size for size in shared if grav[size].mean_steps < ca[size].mean_steps]
        claims.append(Claim("FFPSO-GRAV finds both goals faster than PSO-CA at all sizes but one", "agrees" if len(faster) >= len(shared) - 1 else "disagrees", f"faster at {len(faster)} of {len(shared)} sizes: {faster}"))
    return claims


def report_markdown(protocol: StudyProtocol, summaries: Sequence[CellSummary], elapsed_s: float) -> str:
    claims = check_claims(summaries)
    runs = sum(summary.runs for summary in summaries)
    lines = [
        "# Reproduction of the FFPSO simulation study",
        "",
        f"{runs} simulated runs ({len(summaries)} algorithm x swarm-size cells) in {elapsed_s:.1f} s.",
        f"Vehicle model `{protocol.vehicle_model}`, speed limit {protocol.params.speed_limit_mps:g} m/s, "
        f"collision radius {protocol.collision_radius_m:g} m, detection radius {protocol.detection_radius_m:g} m, "
        f"at most {protocol.max_steps} steps at {protocol.rate_hz:g} Hz. Every choice the paper leaves open is listed in "
        "`gcs/experiments/protocol.py`; the model was not tuned to match the paper.",
        "",
        "## The paper's claims",
        "",
        "| claim | verdict | evidence |",
        "|---|---|---|",
    ]
    lines += [f"| {claim.text} | {claim.verdict} | {claim.evidence} |" for claim in claims]
    lines += [
        "",
        "## Table I: mean crashes per run, ours (paper)",
        "",
        table1_markdown(summaries),
        "## Why results can differ from the paper's",
        "",
        "- Crash counting: we count a contact onset once (a pair that comes closer than the sum of the radii, "
        "having been apart). The paper does not define a crash; its PSO figures (about 200 per run for 5 or more "
        "drones over 1,200 steps) suggest contacts were counted per time step or per physics contact in ARGoS, "
        "so our PSO counts are lower while the ranking of the algorithms is what matters.",
        "- Dynamics: the paper flew ARGoS's quadrotor model; we fly the named model of `sim/vehicle_model.py` "
        "(the default is the paper's own particle, equation 2, with a speed limit). A speed limit is needed for "
        "omega = 1, which otherwise lets velocities grow without bound; the paper does not give its value.",
        "- FFPSO-LIN's field is at most S (0.4 m/s here) while the PSO terms can ask for the full speed limit "
        "towards a shared global best, so in our model the linear field is overridden more often than in the "
        "paper's; the GRAV field grows without bound near contact and is never overridden.",
        "- Two-drone swarms: with omega = 1 and only two particles the swarm often stagnates once both bests "
        "coincide, and the move-apart rule of PSO-CA and the GRAV field keep the pair from closing on the goal, "
        "so many two-drone runs do not find both goals within the step limit.",
        "",
        "Files: `runs.csv` (every run), `summary.json` (per cell, with 95 % confidence intervals: normal "
        "approximation for means, Wilson for the success rate), `table1.md`, `fig4.png`.",
        "",
    ]
    return "\n".join(lines)
