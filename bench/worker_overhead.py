"""What the fast path's typed worker messages and the shared actor normalization cost, against
the plain tuples and inline code they replaced, interleaved in one process.

    python bench/worker_overhead.py [--out docs/PERFORMANCE.md]

Per message: a pickle round trip (what the pipe to a worker does) of the RunChunk sent once per
64-step chunk and of the Step sent per step on SB3's loop, each beside the tuple of before; the
observation normalization of 8 envs' observations, control/actor.normalize against the inline
expression. Medians of interleaved blocks; the figure is new / old.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

import numpy as np

from ferl_drake.control.actor import normalize
from ferl_drake.training.vec_env import RunChunk, Step

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import write_section  # noqa: E402


def per_call_us(f, n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t0) / n * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=7)
    ap.add_argument("--calls", type=int, default=5000)
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    mean, var = np.zeros(28), np.ones(28)
    noise = np.zeros((64, 8, 9), np.float32)
    obs = np.random.default_rng(0).normal(size=(8, 28))
    pairs = {
        "RunChunk message (once per 64-step chunk and worker)": (
            lambda: pickle.loads(pickle.dumps(("run", (mean, var, noise)))),
            lambda: pickle.loads(pickle.dumps(RunChunk(mean, var, noise)))),
        "Step message (per step and worker, SB3's loop)": (
            lambda: pickle.loads(pickle.dumps(("step", noise[0]))),
            lambda: pickle.loads(pickle.dumps(Step(noise[0])))),
        "normalize 8 observations (per step and worker)": (
            lambda: np.clip((obs - mean) / np.sqrt(var + 1e-8), -5.0, 5.0).astype(np.float32),
            lambda: normalize(obs, mean, var, 1e-8, 5.0).astype(np.float32)),
    }
    rows = ["| what | before (µs) | now (µs) | now / before |", "|---|---|---|---|"]
    for name, (old, new) in pairs.items():
        times = {"old": [], "new": []}
        for _ in range(args.blocks):  # interleaved: a drift of the machine hits both
            times["old"].append(per_call_us(old, args.calls))
            times["new"].append(per_call_us(new, args.calls))
        o, n = np.median(times["old"]), np.median(times["new"])
        rows.append(f"| {name} | {o:.1f} | {n:.1f} | {n / o:.2f} |")
    table = "\n".join(rows)
    print(table)
    if not args.no_write:
        write_section(Path(args.out), "worker-overhead", table, args,
                      command="python bench/worker_overhead.py")


if __name__ == "__main__":
    main()
