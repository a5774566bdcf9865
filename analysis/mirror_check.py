"""How far each runner is from its own mirror image along its own rollouts → docs/falls.md.

    python analysis/mirror_check.py [--episodes 3]

Candidate F trained with Yu et al.'s (2018) symmetry term, weight 4: the mean over training
samples of ‖μ(s) − M_a μ(M_o s)‖² (μ the action mean on the normalized observation, M_o and
M_a the sagittal mirror of ferl_drake.control.observation). This measures the same quantity
where the policy acts: along its deterministic 10-s rollouts from rest (protocol seeds from
EVAL_SEED, 6 s each), for F's 2.4 M and 8 M files and for the ds0 runners it was screened
against (trained without the term). Also whether the file's normalization statistics are
mirror-symmetric (the term's mirror of a normalized observation is exact only then). Cached
in docs/figures/mirror_check.json; the block ``mirror-check`` in docs/falls.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "mirror_check.json"
DOC = ROOT / "docs" / "falls.md"
POLICIES = ("ferl_varied_v2_robust_mirror_s0_2.4M", "ferl_varied_v2_robust_mirror_s0_8M",
            "ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M", "ferl_varied_v2_ds0_s2_8M")
STEPS = 600  # 6 s an episode: past the start, before most falls


def measure(name: str, episodes: int) -> dict:
    import torch

    from ferl_drake.control.observation import (
        MIRROR_OBS_INDEX,
        MIRROR_OBS_SIGN,
        OBS,
        mirror_action_index,
        mirror_observation,
    )
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.env import RangerMaxEnv
    from ferl_drake.evaluation.evaluate import EVAL_SEED
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    net = pf.build_mlp()
    keep = np.arange(28) != OBS["k_p"]  # k_p moves half a cycle: its statistics need not match
    asym_mean = float(np.abs(pf.obs_mean[MIRROR_OBS_INDEX] * MIRROR_OBS_SIGN
                             - pf.obs_mean)[keep].max())
    swap = mirror_action_index(pf.act_dim)

    def mu(obs):
        with torch.inference_mode():
            return net(torch.from_numpy(pf.normalize(obs))).numpy()

    env = RangerMaxEnv(policy=pf)
    errors, per_action = [], []
    for e in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED + e)
        for _ in range(STEPS):
            d = mu(obs) - mu(mirror_observation(obs))[swap]
            errors.append(float(np.sum(d ** 2)))
            per_action.append(np.abs(d))
            obs, _, terminated, truncated, _ = env.step(env.policy_action(obs))
            if terminated or truncated:
                break
    return {"samples": len(errors), "symmetry_error": float(np.mean(errors)),
            "mean_abs_per_action": np.mean(per_action, axis=0).round(4).tolist(),
            "stats_asymmetry": asym_mean, "episodes": episodes}


def table(results: dict) -> str:
    rows = ["| policy | trained with the term | ‖μ(s) − M_a μ(M_o s)‖², mean | largest mean "
            "\\|difference\\| of one action | statistics mirror-symmetric |",
            "|---|---|---|---|---|"]
    for name in POLICIES:
        if (r := results.get(name)) is None:
            continue
        rows.append(f"| {name} | {'yes, weight 4' if 'mirror' in name else 'no'} | "
                    f"{r['symmetry_error']:.2f} | {max(r['mean_abs_per_action']):.2f} | "
                    f"{'yes' if r['stats_asymmetry'] < 1e-9 else 'no'} |")
    n = next(iter(results.values()))
    rows += ["", f"Along each policy's own rollouts ({n['episodes']} episodes of up to "
             f"{STEPS / 100:g} s from rest, seeds from the protocol's first; the actions "
             "unclipped, as the term weighs them)."]
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--table-only", action="store_true")
    args = ap.parse_args()
    from ferl_drake.figures import measure_into_cache, write_doc_blocks

    results = measure_into_cache(CACHE, [] if args.table_only else POLICIES,
                                 lambda name: measure(name, args.episodes))
    if results:
        write_doc_blocks(DOC, {"mirror-check": table(results)})
        print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
