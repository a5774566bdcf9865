"""What a robot spec costs per env step: Ranger Max's own env against the same robot through
its spec (ferl_drake/Robot-v0) and against the quadruped, on one core.

    python bench/robot_env_throughput.py [--steps 3000] [--block 250]

Per case, three envs take seeded uniform random actions (resets included) in interleaved
blocks (the machine is noisy): ferl_drake/RangerMax-v0, Robot-v0 with
``ferl_drake.robot.RANGER_MAX`` (the bit-for-bit spec of the same robot) and Robot-v0 with
models/robots/quadruped.yaml. Medians over blocks; the ratios are against RangerMax-v0 in the
same run. Block ``robot-env-throughput`` in docs/PERFORMANCE.md.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ferl_drake
from ferl_drake.resources import data_dir
from ferl_drake.robot import RANGER_MAX, load_spec

try:  # run as a script (python bench/robot_env_throughput.py) or as bench.robot_env_…
    from env_throughput import write_section
except ImportError:  # pragma: no cover
    from bench.env_throughput import write_section


class Runner:
    """An env stepping seeded random actions, resetting on episode ends; run(n) → seconds."""

    def __init__(self, env, seed: int):
        self.env, self.seed = env, seed
        self.rng = np.random.default_rng(seed)
        self.resets = 0
        env.reset(seed=seed)

    def run(self, n: int) -> float:
        env, shape = self.env, self.env.action_space.shape
        actions = self.rng.uniform(-1, 1, (n, *shape)).astype(np.float32)
        t0 = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                self.resets += 1
                env.reset(seed=self.seed + self.resets)
        return time.perf_counter() - t0


def bench_case(case: str, steps: int, block: int, seed: int) -> dict:
    quadruped = load_spec(data_dir() / "robots" / "quadruped.yaml")
    runners = {
        "ranger": Runner(gym.make(ferl_drake.ENV_ID, case=case).unwrapped, seed),
        "spec": Runner(gym.make(ferl_drake.ROBOT_ENV_ID, spec=RANGER_MAX, case=case).unwrapped,
                       seed),
        "quadruped": Runner(gym.make(ferl_drake.ROBOT_ENV_ID, spec=quadruped,
                                     case=case).unwrapped, seed),
    }
    for r in runners.values():  # warm up
        r.run(block)
    times = {k: [] for k in runners}
    for _ in range(steps // block):
        for name, r in runners.items():
            times[name].append(r.run(block) / block)
    out = {k: float(np.median(v)) * 1e6 for k, v in times.items()}
    out["resets"] = {k: r.resets for k, r in runners.items()}
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--block", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.steps < args.block or args.block < 1:
        raise SystemExit("--steps must be at least --block, and --block at least 1")
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    table = ["| case | RangerMax-v0 µs/step | Robot-v0, Ranger Max spec µs/step | spec / own | "
             "Robot-v0, quadruped µs/step | quadruped / Ranger Max | quadruped steps/s |",
             "|---|---|---|---|---|---|---|"]
    for case in ("rl", "ferl_fixed", "ferl_varied"):
        m = bench_case(case, args.steps, args.block, args.seed)
        print(case, m, flush=True)
        table.append(f"| {case} | {m['ranger']:.0f} | {m['spec']:.0f} | "
                     f"{m['spec'] / m['ranger']:.2f} | {m['quadruped']:.0f} | "
                     f"{m['quadruped'] / m['ranger']:.2f} | {1e6 / m['quadruped']:,.0f} |")
    text = "\n".join(table)
    print(text)
    if not args.no_write:
        load = os.getloadavg()[0]  # other jobs on the machine inflate the µs, not the ratios
        write_section(Path(args.out), "robot-env-throughput", text, args,
                      f"python bench/robot_env_throughput.py --steps {args.steps} --block "
                      f"{args.block}", cores="one used" + (
                          f", load average {load:.1f} from other jobs" if load > 1.5 else ""))


if __name__ == "__main__":
    main()
