"""What training sees: each policy's falls with its training's action noise beside its
deterministic falls → docs/falls.md.

    python analysis/action_noise.py [--only GLOB]

PPO trains a Gaussian policy and the judge runs its mean. SB3's state-independent std is a
learned parameter; here it stays near its initial value (network_settings.init_action_std)
through every run whose checkpoints were read. This asks what the training episodes' falls say
about the judged policy's: each policy (POLICY_NAMES, then every shipped 8 M policy of
candidate M, whose noise is annealed) runs the evaluation's first EPISODES episodes from rest
(seeds 10,000+) three ways: deterministic (the judge's action, the mean clipped to ±1);
stochastic (the mean plus N(0, std²) noise, then clipped: SB3's sampling, where the noise is
added to the unclipped mean), with std the one training acted with (its policy file's record,
else its run's last checkpoint while runs/ keeps it, else its config's: training_std); and with
the same small noise for every policy, SMALL_STD (M's final std). Per policy: falls and mean
episode length each way, and the training's own mean episode length over its last update (its
curves), which the stochastic episodes should reproduce. Cached per policy in
docs/figures/action_noise.json; the block ``action-noise`` and docs/figures/action_noise.png.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from ferl_drake.resources import policy_run_name

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "action_noise.json"
FIGURE = ROOT / "docs" / "figures" / "action_noise.png"
POLICIES = ROOT / "models" / "policies"
EPISODES = 60
NOISE_SEED = 7  # the stochastic episodes' noise, one stream per policy
SMALL_STD = 0.1  # a third way, for every policy: M's final noise (added 2026-12-25)
POLICY_NAMES = ["ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M",
                "ferl_varied_v2_ds0_s2_8M", "ferl_varied_v2_robust_ramp_s1_8M",
                "ferl_varied_v2_robust_starts_s1_8M", "ferl_varied_v2_robust_frictions_s1_8M",
                "ferl_fixed_v2_s1_8M", "ferl_fixed_v2_robust_fixed_frictions_s1_8M"]
# candidate M: the noise annealed; N and O: the noise learned under ML-Agents' PPO (its file's std)
NOISE_SETTINGS = ("robust_noise", "robust_fixed_noise", "robust_mlagents",
                  "robust_fixed_mlagents", "robust_mlagents_adam", "robust_fixed_mlagents_adam")


def policy_names() -> list[str]:
    """POLICY_NAMES, then every shipped 8 M policy of candidates M and N (their registrations'
    checks beside the rule: their falls with their final noise against their deterministic
    falls; N's is the noise it learned, with which the paper's trainer acts, Table 1's
    `deterministic: false`)."""
    from ferl_drake.manifest import current
    from ferl_drake.resources import parse_policy_name

    annealed = sorted(e.name for e in current()
                      if parse_policy_name(e.name)["setting"] in NOISE_SETTINGS
                      and e.name.endswith("_8M"))
    return POLICY_NAMES + [n for n in annealed if n not in POLICY_NAMES]


def training_std(name: str, pf) -> tuple[np.ndarray | float, str]:
    """(std, where it came from), the first there of: the std its policy file `pf` records
    (meta.action_std, written at export since 2026-12-25); its run's last checkpoint's while
    runs/ keeps it (an 8 M policy's own); its config's annealed schedule at the file's steps
    (exact: the std is set, not learned); its config's init_action_std."""
    from ferl_drake.training.checkpoint import CheckpointError, find_checkpoint, read_checkpoint
    from ferl_drake.training.config import load_config

    if "action_std" in pf.meta:
        return np.asarray(pf.meta["action_std"], float), "recorded (its policy file)"
    run = policy_run_name(name)
    config = load_config(POLICIES / f"{run}.config.yaml")
    annealed = config.action_std(0) is not None  # the std set by a schedule, not learned
    try:
        folder = find_checkpoint(ROOT / "runs" / run, repair=False)[0]
        _, payload, _ = read_checkpoint(folder)
        return (payload["policy"]["log_std"].exp().double().numpy(),
                f"{'annealed' if annealed else 'learned'} (its checkpoint)")
    except (CheckpointError, FileNotFoundError, KeyError):
        scheduled = config.action_std(int(pf.meta.get("timesteps", config.max_steps)))
        if scheduled is not None:
            return scheduled, "annealed (its config's schedule)"
        return float(config.network_settings.init_action_std), "initial (its config)"


def training_length(name: str) -> float:
    """The run's mean training episode length at its last update (curves.csv)."""
    with open(POLICIES / f"{policy_run_name(name)}_curves.csv", newline="") as f:
        return float(list(csv.DictReader(f))[-1]["ep_len_mean"])


def episodes(env, pf, net, std, stochastic: bool) -> tuple[int, float]:
    """(falls, mean length in steps) over EPISODES episodes from rest of the policy file `pf`
    (its actor `net`) in its env."""
    import torch

    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED

    rng = np.random.default_rng(NOISE_SEED)

    def act(env, obs):
        with torch.no_grad():
            mu = net(torch.as_tensor(pf.normalize(obs)[None])).numpy()[0]
        if stochastic:
            mu = mu + std * rng.standard_normal(mu.shape)
        return np.clip(mu, -1, 1).astype(np.float32)

    eps = list(run_episodes(pf, range(EVAL_SEED, EVAL_SEED + EPISODES), act=act, env=env))
    return sum(e.terminated for e in eps), float(np.mean([e.steps for e in eps]))


def measure(name: str) -> dict:
    """The three ways; the two an earlier run cached for this policy (same episodes) are kept,
    so adding the third measured only it."""
    import json

    from ferl_drake import manifest
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.env import RangerMaxEnv

    pf = PolicyFile.load(manifest.fetch(name))  # loaded and built once for every way
    env, net = RangerMaxEnv(policy=pf, contact_info=False), pf.build_mlp()
    old = json.loads(CACHE.read_text()).get(name, {}) if CACHE.is_file() else {}
    if old.get("episodes") == EPISODES and "stochastic" in old:
        out = {k: old[k] for k in ("episodes", "std", "std_source", "deterministic",
                                   "stochastic", "training_length")}
    else:
        std, source = training_std(name, pf)
        out = {"episodes": EPISODES, "std": float(np.mean(std)), "std_source": source,
               "deterministic": list(episodes(env, pf, net, std, False)),
               "stochastic": list(episodes(env, pf, net, std, True)),
               "training_length": training_length(name)}
    out["small"] = list(episodes(env, pf, net, SMALL_STD, True))
    return out


def table(results: dict) -> str:
    from ferl_drake.evaluation.evaluate import wilson

    def rate(k, n):
        lo, hi = wilson(k, n)
        return f"{k} of {n} ({100 * lo:.0f}–{100 * hi:.0f} %)"

    lines = ["| policy | action std (mean over actions; source) | deterministic: falls (95 % "
             "CI), mean length | with its training noise: falls, mean length | with noise "
             f"{SMALL_STD}: falls, mean length | training's mean episode length, last update |",
             "|---|---|---|---|---|---|"]
    for name, r in results.items():
        n = r["episodes"]
        (fd, ld), (fs, ls) = r["deterministic"], r["stochastic"]
        small = f"{rate(r['small'][0], n)}, {r['small'][1]:.0f}" if "small" in r else "—"
        lines.append(f"| {name} | {r['std']:.3f}; {r['std_source']} | {rate(fd, n)}, {ld:.0f} "
                     f"| {rate(fs, n)}, {ls:.0f} | {small} | {r['training_length']:.0f} |")
    lines += ["", f"{EPISODES} ten-second episodes from rest each way (seeds 10,000+); "
              "lengths in control steps (1,000 = 10 s)."]
    return "\n".join(lines)


def figure(results: dict, path: Path = FIGURE) -> None:
    """Each policy's falls from rest (Wilson 95 %) the three ways, a row a policy."""
    import matplotlib.pyplot as plt

    from ferl_drake.evaluation.evaluate import wilson
    from ferl_drake.figures import save_figure

    ways = (("deterministic", "deterministic (judged)", "k", "o"),
            ("stochastic", "its training noise", "tab:red", "s"),
            ("small", f"noise {SMALL_STD}", "tab:blue", "^"))
    names = list(results)
    fig, ax = plt.subplots(figsize=(8.0, 0.45 * len(names) + 1.4))
    for j, (key, label, color, marker) in enumerate(ways):
        for i, name in enumerate(names):
            r = results[name]
            if key not in r:
                continue
            k, n = r[key][0], r["episodes"]
            lo, hi = wilson(k, n)
            y = i + (j - 1) * 0.22
            ax.plot([100 * lo, 100 * hi], [y, y], color=color, lw=1.5)
            ax.plot(100 * k / n, y, marker, color=color, label=label if i == 0 else None)
    ax.set_yticks(range(len(names)), [n.removesuffix("_8M") for n in names], fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel(f"falls in {EPISODES} ten-second episodes from rest, % (Wilson 95 %)")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path)


def main():
    from ferl_drake.figures import cached_results, measure_block, only_arguments

    args = only_arguments(__doc__)
    names, valid = policy_names(), (lambda r: "small" in r)
    print(measure_block(CACHE, names, measure, table, ROOT / "docs" / "falls.md",
                        "action-noise", only=args.only, valid=valid))
    figure(cached_results(CACHE, names, valid=valid)[0])


if __name__ == "__main__":
    main()
