"""The paper's six gait claims, and the criterion that judges them per seed and over seeds.

The criterion was written down before the seeds were trained (docs/evaluation.md): a claim
passes for a seed when the paper's gait is the class of ≥ 50 % of that policy's evaluation
episodes; it holds for a case when it passes on ≥ 2 of the case's 3 training seeds and fails
when it fails on 2; with fewer seeds and neither decided it is open.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Claim:
    case: str
    milestone: str  # the policy's training stage: "2.4M", "3.6M" or "8M"
    gait: str  # the classifier's word for the paper's gait
    speed: float  # the paper's forward speed, m/s
    words: str  # how the paper says it


CLAIMS = {(c.case, c.milestone): c for c in (
    Claim("rl", "3.6M", "hop", 2.7, "hop, no leg alternation"),
    Claim("rl", "8M", "hop", 4.3, "hop"),
    Claim("ferl_fixed", "2.4M", "walk", 1.7, "walk"),
    Claim("ferl_fixed", "8M", "skip", 3.0, "skip"),
    Claim("ferl_varied", "2.4M", "walk", 2.2, "walk"),
    Claim("ferl_varied", "8M", "run", 4.3, "run, T_step ~200 ms"),
)}
HOLD_SHARE = 0.5  # a claim passes for a seed when ≥ 50 % of its episodes have the paper's gait
SEEDS = 3  # training seeds per case
SEEDS_NEEDED = 2  # ... and holds for the case when it passes on ≥ 2 of them


def passes(claim: Claim, gait_share: dict[str, float]) -> bool:
    """Whether one policy's evaluation (its share of episodes per gait class) passes."""
    return gait_share.get(claim.gait, 0.0) >= HOLD_SHARE


def verdict(n_pass: int, n_seeds: int) -> str:
    """"holds", "fails" or "open" for a case with n_pass of n_seeds seeds passing."""
    if not 0 <= n_pass <= n_seeds <= SEEDS:
        raise ValueError(f"{n_pass} passes of {n_seeds} seeds: need 0 ≤ passes ≤ seeds ≤ {SEEDS}")
    if n_pass >= SEEDS_NEEDED:
        return "holds"
    if n_seeds - n_pass > SEEDS - SEEDS_NEEDED:
        return "fails"
    return "open"


def over_seeds(claim: Claim, evaluations: list[dict]) -> dict:
    """Mean and range over seeds of one claim's evaluations (`Evaluation.to_dict()` each):
    the paper's gait's share of episodes, falls, speed over whole episodes and once up to
    speed, each speed also as a ratio to the paper's."""
    if not evaluations:
        raise ValueError(f"no evaluations of {claim.case} at {claim.milestone}")
    cols = {"share": [e["gait_share"].get(claim.gait, 0.0) for e in evaluations],
            "falls": [e["fall_rate"] for e in evaluations],
            "speed": [e["mean_vx"] for e in evaluations],
            "steady": [e["steady_vx"] for e in evaluations]}
    out = {"seeds": len(evaluations),
           "passes": sum(passes(claim, e["gait_share"]) for e in evaluations)}
    out["verdict"] = verdict(out["passes"], out["seeds"])
    for k, v in cols.items():
        v = np.asarray(v, dtype=float)
        out[k] = {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max())}
    for k in ("speed", "steady"):
        out[f"{k}_ratio"] = {s: x / claim.speed for s, x in out[k].items()}
    return out
