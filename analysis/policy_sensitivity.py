"""How sensitive each policy is to its observation, against its falls → docs/falls.md.

    python analysis/policy_sensitivity.py [--episodes 3] [--table-only]

Smoothness regularizers (Lipschitz-constrained policies, Chen et al. 2024, a gradient
penalty) make a policy less sensitive to its input, on the premise that a sensitive policy
makes a fragile closed loop. This measures the premise where the policies act, before any
run of such a candidate: along each judged 8 M policy's deterministic rollouts from rest
(protocol seeds from EVAL_SEED, up to 6 s each) the Jacobian J = ∂μ/∂s of the action mean
(the MLP's output, before the clip) with respect to the normalized observation the network
reads, its squared Frobenius norm and its spectral norm (the local Lipschitz constant),
beside the policy's pooled falls from rest over seed blocks; Spearman's ρ per group of
policies that share a feedforward. Cached in docs/figures/policy_sensitivity.json; the block
``policy-sensitivity`` in docs/falls.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "policy_sensitivity.json"
DOC = ROOT / "docs" / "falls.md"
# Policies that share a feedforward and a case: a rank correlation compares like with like.
GROUPS = {
    "runners, one-tick double stance (ds0 and its candidates)": (
        "ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M", "ferl_varied_v2_ds0_s2_8M",
        "ferl_varied_v2_robust_pushes_s0_8M", "ferl_varied_v2_robust_ramp_s0_8M",
        "ferl_varied_v2_robust_mirror_s0_8M"),
    "ferl_varied, the paper's double stance": (
        "ferl_varied_v2_s0_8M", "ferl_varied_v2_s1_8M", "ferl_varied_v2_s2_8M"),
    "ferl_fixed skippers": (
        "ferl_fixed_v2_s0_8M", "ferl_fixed_v2_s1_8M", "ferl_fixed_v2_s2_8M",
        "ferl_fixed_v2_robust_fixed_long_s0_8M", "ferl_fixed_v2_robust_fixed_horizon_s0_8M"),
}
STEPS = 600  # 6 s an episode


def jacobians(net, x: np.ndarray) -> np.ndarray:
    """J[i] = ∂net/∂x at each row x[i] (samples × actions × observations)."""
    import torch
    from torch.func import jacrev, vmap

    X = torch.from_numpy(np.asarray(x, dtype=np.float64))
    with torch.no_grad():
        return vmap(jacrev(lambda s: net(s[None])[0]))(X).numpy()


def measure(name: str, episodes: int) -> dict:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    seen, last = [], {}  # the observations the policy acted on (not an episode's last)

    def on_reset(env, obs, info):
        last["obs"] = obs

    def on_step(env, obs, r, info):
        seen.append(pf.normalize(last["obs"]))
        last["obs"] = obs

    for _ in run_episodes(pf, range(EVAL_SEED, EVAL_SEED + episodes), on_step=on_step,
                          on_reset=on_reset, max_episode_steps=STEPS):
        pass
    J = jacobians(pf.build_mlp(), np.array(seen))
    frobenius = (J ** 2).sum(axis=(1, 2))
    spectral = np.linalg.norm(J, ord=2, axis=(1, 2))
    return {"samples": len(seen), "episodes": episodes,
            "frobenius2_mean": float(frobenius.mean()),
            "spectral_mean": float(spectral.mean()),
            "spectral_p95": float(np.quantile(spectral, 0.95))}


def table(results: dict, falls: dict | None = None) -> str:
    from ferl_drake.resources import checkout_script

    gd = checkout_script("analysis/gait_dynamics.py")
    pooled = checkout_script("analysis/robust.py").pooled
    falls = gd.fall_measurements() if falls is None else falls
    rows = ["| group | policy | ‖J‖²_F, mean | ‖J‖₂ (local Lipschitz constant): mean, 95th "
            "percentile | pooled falls from rest (95 % CI) |", "|---|---|---|---|---|"]
    notes = []
    for group, names in GROUPS.items():
        x, y = [], []
        for name in names:
            if (r := results.get(name)) is None or name not in falls:
                continue
            rate, lo, hi, _ = pooled(falls[name])
            x.append(r["spectral_mean"])
            y.append(rate)
            rows.append(f"| {group if len(x) == 1 else ''} | {name} | "
                        f"{r['frobenius2_mean']:.1f} | {r['spectral_mean']:.2f}, "
                        f"{r['spectral_p95']:.2f} | {100 * rate:.1f} % ({100 * lo:.1f}–"
                        f"{100 * hi:.1f}) |")
        if len(x) >= 3:
            rho, p, how = gd.spearman_test(x, y)
            notes.append(f"- {group}: Spearman's ρ between the mean spectral norm and the "
                         f"falls {rho:+.2f} over {len(x)} policies ({how} = {p:.2f}, "
                         "two-sided).")
    n = next(iter(results.values()), None)
    where = (f"Along each policy's deterministic rollouts ({n['episodes']} episodes of up to "
             f"{STEPS / 100:g} s from rest, the protocol's first seeds); J with respect to "
             "the normalized observation the network reads." if n else "")
    return "\n".join(rows + ["", where, ""] + notes).rstrip() + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=3)
    ap.add_argument("--table-only", action="store_true")
    args = ap.parse_args()
    from ferl_drake.figures import measure_into_cache, write_doc_blocks

    results = measure_into_cache(
        CACHE, [] if args.table_only else [n for g in GROUPS.values() for n in g],
        lambda name: measure(name, args.episodes),
        cached=lambda r: r.get("episodes") == args.episodes)
    if results:
        write_doc_blocks(DOC, {"policy-sensitivity": table(results)})
        print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
