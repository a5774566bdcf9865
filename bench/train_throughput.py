"""End-to-end Table-1 PPO env steps/s per case: the fast path, SB3's own loop, one bare env.

    python bench/train_throughput.py [--iterations 4] [--out docs/PERFORMANCE.md]

Per case and path, the shipped config (16 envs in 2 worker processes, buffer 20480, 3×512 nets)
learns for `iterations` updates; the first warms up, the rest are timed. Each timed iteration
is split per process: the trainer's collection (waiting for / filing the envs' steps), its
batched value pass (fast path), its PPO update; each env worker's time inside env steps and
the rest of its busy time (the fast path's actor inference). Beside them, one env alone on one
core with random actions: the figure is end-to-end / bare env.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

import ferl_drake
from ferl_drake.cli import set_changes
from ferl_drake.training.config import load_config
from ferl_drake.training.fast import FastPPO, resolve_precision
from ferl_drake.training.train import build_model, build_venv

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import write_section

CONFIGS = Path(__file__).parents[1] / "configs"


class Phases(BaseCallback):
    """Wall time of each rollout and update, and the env workers' busy time per rollout."""

    def __init__(self, threads):
        super().__init__()
        self.threads, self.marks, self.busy = threads, [], []

    def _on_rollout_start(self):
        torch.set_num_threads(1)
        self.marks.append(("rollout_start", time.perf_counter()))
        self.busy.append(self.training_env.venv.worker_busy())

    def _on_rollout_end(self):
        torch.set_num_threads(self.threads)
        self.marks.append(("rollout_end", time.perf_counter()))

    def _on_step(self):
        return True


def bench_case(case: str, fast: bool, iterations: int, changes: dict | None = None) -> dict:
    config = load_config(CONFIGS / f"{case}.yaml").replace(
        **{"runtime.fast_path": fast, **(changes or {})})
    venv = build_venv(config, 0)
    model = build_model(config, venv)
    cb = Phases(config.runtime.torch_threads)
    batched = []
    if isinstance(model, FastPPO):  # time the batched pass inside the rollout
        inner = model._batched_pass

        def timed(*a, **k):
            t0 = time.perf_counter()
            out = inner(*a, **k)
            batched.append(time.perf_counter() - t0)
            return out

        model._batched_pass = timed
    buffer = config.hyperparameters.buffer_size
    model.learn(total_timesteps=buffer * iterations, callback=cb)
    t_end = time.perf_counter()
    busy_last = venv.venv.worker_busy()
    venv.close()
    starts = [t for k, t in cb.marks if k == "rollout_start"]
    ends = [t for k, t in cb.marks if k == "rollout_end"]
    rollout = np.array(ends) - np.array(starts)
    update = np.array(starts[1:] + [t_end]) - np.array(ends)
    busy = (cb.busy[1:] + [busy_last])[1:]  # per timed rollout: [(busy, env) per worker]
    t = slice(1, None)
    bp = np.array(batched[1:]) if batched else np.zeros(len(rollout) - 1)
    worker_env = np.mean([[w[1] if fast else w[0] for w in b] for b in busy], axis=0)
    worker_busy = np.mean([[w[0] for w in b] for b in busy], axis=0)
    return {
        "end_to_end": buffer / (rollout[t] + update[t]).mean(),
        "collect_s": (rollout[t] - bp).mean(), "batched_s": bp.mean(),
        "update_s": update[t].mean(), "worker_env_s": worker_env.mean(),
        "worker_other_s": (worker_busy - worker_env).mean() if fast else 0.0,
        "precision": resolve_precision(config.runtime.precision) if fast else "fp32",
    }


def single_env_rate(case, steps=3000):
    import gymnasium as gym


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


def bare_rate(case: str) -> float:
    """One env in its own process pinned to one core (nothing else of ours runs then)."""
    import subprocess

    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            f"from train_throughput import single_env_rate; print(single_env_rate({case!r}))")
    out = subprocess.run(["taskset", "-c", "0", sys.executable, "-c", code],
                         capture_output=True, text=True, check=True).stdout
    return float(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--cases", default="rl,ferl_fixed,ferl_varied")
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--variant", action="append", default=[], metavar="K=V[,K=V]",
                    help="an extra fast-path row with these config changes, e.g. "
                         "runtime.precision=bf16 (repeatable)")
    args = ap.parse_args()
    variants = [(None, {})] + [(v, set_changes(v.split(","), "--variant"))
                                for v in args.variant]
    rows = ["| case | path | end-to-end env steps/s | one bare env, one core, just before and "
            "after (steps/s) | ÷ that bare env | trainer: collection (s / 20480) | trainer: "
            "batched values (s) | trainer: PPO update (s) | each worker: in env steps (s) | each "
            "worker: inference etc. (s) | 8 M steps |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for case in args.cases.split(","):
        bare = []
        runs = [(True, v, c) for v, c in variants] + [(False, None, {})]
        for fast, label, changes in runs:  # bare env measured around each, interleaved
            bare.append(bare_rate(case))
            r = bench_case(case, fast, args.iterations, changes)
            r["path"] = (f"fast ({r['precision']})" if fast else "SB3 loop (fp32)") + (
                f", {label}" if label else "")
            bare.append(bare_rate(case))
            # The peer is the bare env measured just before and after this path: the shared
            # VM's speed drifts by up to 30 % within minutes, a case's median would mix them.
            b = float(np.mean(bare[-2:]))
            rows.append(
                f"| {case} | {r['path']} | {r['end_to_end']:,.0f} | {b:,.0f} | "
                f"{r['end_to_end'] / b:.2f} "
                f"| {r['collect_s']:.2f} | {r['batched_s']:.2f} | {r['update_s']:.2f} | "
                f"{r['worker_env_s']:.2f} | {r['worker_other_s']:.2f} | "
                f"{8e6 / r['end_to_end'] / 60:.0f} min |")
            print(rows[-1], flush=True)
        rows.append(f"| {case} | one bare env, one core (median of the {len(bare)}) | "
                    f"{np.median(bare):,.0f} | | 1.00 | | | | | | "
                    f"{8e6 / np.median(bare) / 60:.0f} min |")
        print(rows[-1], flush=True)
    text = "\n".join(rows)
    print(text)
    if not args.no_write:
        write_section(Path(args.out), "train-throughput", text, args,
                      command="python bench/train_throughput.py --iterations "
                              f"{args.iterations}" + "".join(f" --variant {v}"
                                                             for v in args.variant),
                      cores="both used; the bare env on one",
                      method="means of the timed iterations; each path's ratio against the mean "
                             "of the bare-env runs just before and after it")


if __name__ == "__main__":
    main()
