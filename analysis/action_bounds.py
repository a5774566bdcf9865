"""How much of the training noise the action bounds hide: where each policy's action mean
lies against ±1, and the share of its training noise the clip lets through → docs/falls.md.

    python analysis/action_bounds.py [--only GLOB]

The env takes actions in [−1, 1]; SB3 samples a training action as the mean plus N(0, std²)
noise and clips it (docs/falls.md, the action noise). A mean component past a bound is one
whose noise the clip swallows in part: at a mean m ≥ 1 the action differs from its clipped
mean only when the noise reaches back below 1. A policy that rests its means past the bounds
explores less than its std says (whether it learned that to hide from its noise is M's
question). Each policy (analysis/action_noise.py's
list, so candidate M's shipped 8 M policies join) runs EPISODES deterministic episodes from
rest (the evaluation's seeds 10,000+, its plant and crouch); at every step of them, for each
action component: the share of components whose mean lies past ±1, the 99th percentile of
|mean|, and the noise let through, E|clip(m + ε) − clip(m)| ÷ E|ε| with ε ~ N(0, std²) at the
std training acted with (action_noise.training_std), exact for a Gaussian (let_through). The
joints' actions and ferl_varied's T_step action apart. Cached per policy in
docs/figures/action_bounds.json; the block ``action-bounds``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "action_bounds.json"
EPISODES = 10
JOINTS = 8  # Ranger Max's joint actions; a ninth is ferl_varied's T_step


def _noise():
    return checkout_script("analysis/action_noise.py")


def _phi(z: np.ndarray) -> np.ndarray:
    return np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)


def _Phi(z: np.ndarray) -> np.ndarray:
    import torch

    return torch.special.ndtr(torch.as_tensor(z, dtype=torch.float64)).numpy()


def _partial(a: np.ndarray, s: np.ndarray) -> np.ndarray:
    """E[(X − a)⁺] for X ~ N(0, s²), elementwise (any real a)."""
    z = a / s
    return s * _phi(z) - a * (1.0 - _Phi(z))


def let_through(mean: np.ndarray, std: np.ndarray | float) -> np.ndarray:
    """E|clip(m + ε, −1, 1) − clip(m, −1, 1)| ÷ E|ε|, ε ~ N(0, std²), elementwise in m: 1 far
    inside the bounds, falling towards 0 as m moves past one. Exact: for c = clip(m), the
    rooms up = 1 − c and down = 1 + c to the bounds and e = m − c the mean's excess past them,
    |clip(m + ε) − c| is the move e + ε upwards capped at up plus its move downwards capped at
    down."""
    m = np.asarray(mean, float)
    s = np.broadcast_to(np.asarray(std, float), m.shape)
    c = np.clip(m, -1.0, 1.0)
    # X = m + ε − c = e + ε, the action's move before its own clip, e the excess past a bound
    e = m - c
    up, down = 1.0 - c, 1.0 + c  # room to each bound from the clipped mean

    def mean_abs_capped(shift, cap):
        """E[min((e + ε)⁺, cap)] for ε ~ N(0, s²), with e = shift: the move towards a bound."""
        # E[min(Y⁺, cap)] = E[Y⁺] − E[(Y − cap)⁺], Y = shift + ε
        return _partial(-shift, s) - _partial(cap - shift, s)

    moved = mean_abs_capped(e, up) + mean_abs_capped(-e, down)
    return moved / (s * math.sqrt(2 / math.pi))


def measure(name: str) -> dict:
    import torch

    from ferl_drake import manifest
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.env import RangerMaxEnv
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED

    pf = PolicyFile.load(manifest.fetch(name))
    std, source = _noise().training_std(name, pf)
    env, net = RangerMaxEnv(policy=pf, contact_info=False), pf.build_mlp()
    means = []

    def act(env, obs):  # the deterministic action, its mean kept before the clip
        with torch.no_grad():
            mu = net(torch.as_tensor(pf.normalize(obs)[None])).numpy()[0]
        means.append(mu.astype(float))
        return np.clip(mu, -1, 1).astype(np.float32)

    for _ in run_episodes(pf, range(EVAL_SEED, EVAL_SEED + EPISODES), act=act, env=env):
        pass
    means = np.array(means)
    through = let_through(means, np.broadcast_to(std, means.shape[1:]))
    out = {"episodes": EPISODES, "steps": len(means), "std": float(np.mean(std)),
           "std_source": source}
    for part, cols in (("joints", slice(0, JOINTS)), ("t_step", slice(JOINTS, None))):
        m = means[:, cols]
        if m.size == 0:
            continue
        out[part] = {"past": float(np.mean(np.abs(m) > 1.0)),
                     "p99": float(np.percentile(np.abs(m), 99)),
                     "let_through": float(np.mean(through[:, cols]))}
    return out


def table(results: dict) -> str:
    def cells(r, part):
        if part not in r:
            return "—", "—", "—"
        p = r[part]
        return f"{100 * p['past']:.1f} %", f"{p['p99']:.2f}", f"{100 * p['let_through']:.0f} %"

    lines = ["| policy | std (source) | joints: means past ±1 | joints: |mean| 99th pct. | "
             "joints: noise let through | T_step: means past ±1 | T_step: |mean| 99th pct. | "
             "T_step: noise let through |", "|---|---|---|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {r['std']:.3f} ({r['std_source']}) | "
                     + " | ".join(cells(r, "joints") + cells(r, "t_step")) + " |")
    lines += ["", f"{EPISODES} deterministic ten-second episodes from rest (seeds 10,000+), "
              "every step's action mean; noise let through: E|clip(m + ε) − clip(m)| ÷ E|ε| "
              "at the std training acted with (100 %: no mean near a bound)."]
    return "\n".join(lines)


def main():
    from ferl_drake.figures import measure_block, only_arguments

    args = only_arguments(__doc__)
    print(measure_block(CACHE, _noise().policy_names(), measure, table,
                        ROOT / "docs" / "falls.md", "action-bounds", only=args.only))


if __name__ == "__main__":
    main()
