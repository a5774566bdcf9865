"""End-to-end env steps/s of the Table-1 PPO for each case, beside the envs alone (2 cores).

    python bench/train_throughput.py [--iterations 3] [--out docs/PERFORMANCE.md]

Per case: the shipped config (16 envs in 2 processes, buffer 20480, 3×512 nets) learns for
`iterations` updates; the first is warm-up, the rest are timed and split into rollout
collection and PPO update. Beside it, the same vector env steps random actions with no policy
(what collection would cost with free inference), and one env alone on one core.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from ferl_drake.training.config import load_config  # noqa: E402
from ferl_drake.training.train import build_model, build_venv  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import write_section  # noqa: E402

CONFIGS = Path(__file__).parents[1] / "configs"


class Phases(BaseCallback):
    """Wall time of each rollout (collection) and of each update between rollouts."""

    def __init__(self, threads):
        super().__init__()
        self.threads, self.marks = threads, []

    def _on_rollout_start(self):
        torch.set_num_threads(1)
        self.marks.append(("rollout_start", time.perf_counter()))

    def _on_rollout_end(self):
        torch.set_num_threads(self.threads)
        self.marks.append(("rollout_end", time.perf_counter()))

    def _on_step(self):
        return True


def bench_case(case, iterations):
    config = load_config(CONFIGS / f"{case}.yaml")
    venv = build_venv(config, 0)
    model = build_model(config, venv)
    cb = Phases(config.runtime.torch_threads)
    buffer = config.hyperparameters.buffer_size
    model.learn(total_timesteps=buffer * iterations, callback=cb)
    t_end = time.perf_counter()
    starts = [t for k, t in cb.marks if k == "rollout_start"]
    ends = [t for k, t in cb.marks if k == "rollout_end"]
    collect = np.array(ends) - np.array(starts)
    update = np.array(starts[1:] + [t_end]) - np.array(ends)
    timed = slice(1, None)  # the first iteration warms up
    per_iter = collect[timed] + update[timed]
    # The same vector env without a policy: random actions.
    rng = np.random.default_rng(0)
    inner = venv.venv
    inner.reset()
    n = inner.num_envs
    steps = 200
    acts = rng.uniform(-1, 1, (steps, n, inner.action_space.shape[0])).astype(np.float32)
    t1 = time.perf_counter()
    for a in acts:
        inner.step(a)
    env_alone = steps * n / (time.perf_counter() - t1)
    venv.close()
    return {
        "end_to_end": buffer / per_iter.mean(),
        "collect_s": collect[timed].mean(), "update_s": update[timed].mean(),
        "collect_rate": buffer / collect[timed].mean(), "env_alone": env_alone,
    }


def single_env_rate(case, steps=2000):
    import gymnasium as gym

    import ferl_drake

    env = gym.make(ferl_drake.ENV_ID, case=case, contact_info=False).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (steps, env.action_space.shape[0]))
    t0 = time.perf_counter()
    for a in acts:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    rows = ["| case | end-to-end PPO env steps/s | rollout collection (s / 20480) | PPO update "
            "(s / 20480) | collection rate (steps/s) | same vector env, random actions, no "
            "policy (steps/s) | one env, one core (steps/s) | 8 M steps at this rate |",
            "|---|---|---|---|---|---|---|---|"]
    for case in ("rl", "ferl_fixed", "ferl_varied"):
        r = bench_case(case, args.iterations)
        single = single_env_rate(case)
        hours = 8e6 / r["end_to_end"] / 3600
        rows.append(f"| {case} | {r['end_to_end']:,.0f} | {r['collect_s']:.1f} | "
                    f"{r['update_s']:.1f} | {r['collect_rate']:,.0f} | {r['env_alone']:,.0f} | "
                    f"{single:,.0f} | {hours:.2f} h |")
        print(rows[-1], flush=True)
    text = "\n".join(rows)
    print(text)
    if not args.no_write:
        write_section(Path(args.out), "train-throughput", text, args,
                      command=f"python bench/train_throughput.py --iterations {args.iterations}")


if __name__ == "__main__":
    main()
