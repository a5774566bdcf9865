"""Env steps/s of each case beside the raw plant step and MuJoCo Walker2d-v5, on one core.

    python bench/env_throughput.py [--steps 3000] [--block 250] [--out docs/PERFORMANCE.md]

For each case a random-action run (resets included) is first recorded; then, in interleaved
blocks (the machine is noisy), the env replays the same actions, the plant alone (same model
and settings, its desired-state input fixed to the recorded value each step: the floor of this
design) replays the same desired states and resets, and Walker2d-v5 takes random actions.
Medians over blocks are reported.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder

import ferl_drake  # noqa: F401  (registers the env)
from ferl_drake.env import CONTROL_PERIOD
from ferl_drake.model import PlantOptions, add_ranger_max


def record(env, actions, seed):
    """Desired states and reset start positions of a random-action run."""
    fd = env.fd
    dsys = fd.diagram.GetSubsystemByName("desired_state")
    dctx = dsys.GetMyContextFromRoot(env.context)
    env.reset(seed=seed)
    starts, desired, reset_after = [env.fd.plant.GetPositions(env.plant_context).copy()], [], []
    for k, a in enumerate(actions):
        env.set_action(np.clip(a, -1, 1))
        desired.append(dsys.get_output_port().Eval(dctx).copy())
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset(seed=seed + k + 1)
            reset_after.append(k)
            starts.append(env.fd.plant.GetPositions(env.plant_context).copy())
    return np.array(desired), set(reset_after), starts


class EnvRunner:
    def __init__(self, env, actions, seed):
        self.env, self.actions, self.seed, self.k = env, actions, seed, 0
        env.reset(seed=seed)

    def run(self, n):
        env, t0 = self.env, time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(self.actions[self.k])
            if term or trunc:
                env.reset(seed=self.seed + self.k + 1)
            self.k += 1
        return time.perf_counter() - t0


class RawPlantRunner:
    """The plant alone in a diagram, desired state fixed per step, same resets as the env."""

    def __init__(self, options, desired, reset_after, starts):
        builder = DiagramBuilder()
        self.plant, _ = add_ranger_max(builder, options)
        port = self.plant.get_desired_state_input_port(
            self.plant.GetModelInstanceByName("ranger_max"))
        builder.ExportInput(port, "desired_state")
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.default = self.context.Clone()
        self.fixed = self.diagram.get_input_port(0).FixValue(self.context, desired[0])
        self.simulator = Simulator(self.diagram, self.context)
        self.desired, self.reset_after, self.starts = desired, reset_after, list(starts)
        self.k, self.episode, self.steps = 0, 0, 0
        self._reset()

    def _reset(self):
        self.context.SetTimeStateAndParametersFrom(self.default)
        self.plant.SetPositions(self.plant_context, self.starts[self.episode])
        self.simulator.Initialize()
        self.steps = 0

    def run(self, n):
        t0 = time.perf_counter()
        for _ in range(n):
            self.fixed.GetMutableData().get_mutable_value().SetFromVector(self.desired[self.k])
            self.steps += 1
            self.simulator.AdvanceTo(self.steps * CONTROL_PERIOD)
            if self.k in self.reset_after:
                self.episode += 1
                self._reset()
            self.k += 1
        return time.perf_counter() - t0


class GymRunner:
    def __init__(self, env_id, seed):
        self.env = gym.make(env_id)
        self.env.reset(seed=seed)
        self.env.action_space.seed(seed)

    def run(self, n):
        env, t0 = self.env, time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            if term or trunc:
                env.reset()
        return time.perf_counter() - t0


class _Timed:
    """Wraps an object's method to accumulate the seconds spent in it."""

    def __init__(self, obj, method):
        self.obj, self.method, self.seconds = obj, method, 0.0
        self._inner = getattr(obj, method)

        def timed(*a, **kw):
            t0 = time.perf_counter()
            try:
                return self._inner(*a, **kw)
            finally:
                self.seconds += time.perf_counter() - t0

        setattr(obj, method, timed)

    def restore(self):
        setattr(self.obj, self.method, self._inner)


def breakdown(case, steps, seed):
    """Where an env step's time goes: simulator, contact read, the rest (Python)."""
    env = gym.make("ferl_drake/RangerMax-v0", case=case).unwrapped
    actions = np.random.default_rng(seed).uniform(-1, 1, (steps, env.action_space.shape[0]))
    runner = EnvRunner(env, actions, seed)
    runner.run(min(500, steps // 4))  # warm up
    runner.k = 0
    env.reset(seed=seed)

    class Sim:  # Simulator methods cannot be replaced on the pybind object itself
        def __init__(self, sim):
            self.sim = sim
            self.AdvanceTo, self.Initialize = sim.AdvanceTo, sim.Initialize

    env.simulator = Sim(env.simulator)
    adv = _Timed(env.simulator, "AdvanceTo")
    con = _Timed(env.contacts, "flags")
    total = runner.run(steps)
    adv.restore()
    con.restore()
    return {"total": total / steps * 1e6, "simulator": adv.seconds / steps * 1e6,
            "contacts": con.seconds / steps * 1e6}


def bench_case(case, steps, block, seed, walker, **env_kwargs):
    options = PlantOptions()
    env = gym.make("ferl_drake/RangerMax-v0", case=case, **env_kwargs).unwrapped
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, env.action_space.shape[0]))
    desired, reset_after, starts = record(env, actions, seed)
    runners = {
        "env": EnvRunner(env, actions, seed),
        "plant": RawPlantRunner(options, desired, reset_after, starts),
        "walker": walker,
    }
    times = {k: [] for k in runners}
    for _ in range(steps // block):
        for name, r in runners.items():
            times[name].append(r.run(block) / block)
    med = {k: float(np.median(v)) * 1e6 for k, v in times.items()}
    return med, len(reset_after)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=4000)
    ap.add_argument("--block", type=int, default=250)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    walker = GymRunner("Walker2d-v5", args.seed)
    rows = []
    for case, kwargs in (("rl", {}), ("ferl_fixed", {}), ("ferl_varied", {}),
                         ("ferl_fixed", {"contact_info": False})):
        med, resets = bench_case(case, args.steps, args.block, args.seed, walker, **kwargs)
        if kwargs:
            case += ", " + ", ".join(f"{k}={v}" for k, v in kwargs.items())
        rows.append((case, med, resets))
        print(f"{case:12s} env {med['env']:6.1f} us  plant {med['plant']:6.1f} us  "
              f"walker {med['walker']:6.1f} us  env/plant {med['env'] / med['plant']:.2f}  "
              f"env/walker {med['env'] / med['walker']:.2f}  ({resets} resets)", flush=True)
    table = [
        "| case | env µs/step | env steps/s | raw plant µs/step | env / plant | Walker2d-v5 "
        "µs/step | env / Walker2d-v5 | resets |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for case, m, resets in rows:
        table.append(
            f"| {case} | {m['env']:.0f} | {1e6 / m['env']:,.0f} | {m['plant']:.0f} | "
            f"{m['env'] / m['plant']:.2f} | {m['walker']:.0f} | {m['env'] / m['walker']:.2f} | "
            f"{resets} |")
    bd = breakdown("ferl_fixed", args.steps, args.seed)
    rest = bd["total"] - bd["simulator"] - bd["contacts"]
    table += [
        "",
        "Where a ferl_fixed env step goes (µs, one separate timed run; the timers add a little):",
        "",
        "| env step | in Simulator.AdvanceTo (plant + diagram) | contact flags from the plant's "
        "contact results | rest of the Python step (action checks, observation, reward, info) |",
        "|---|---|---|---|",
        f"| {bd['total']:.0f} | {bd['simulator']:.0f} | {bd['contacts']:.0f} | {rest:.0f} |",
    ]
    text = "\n".join(table)
    print(text)
    if not args.no_write:
        write_section(Path(args.out), "env-throughput", text, args, default_command(args))


def default_command(args) -> str:
    return f"python bench/env_throughput.py --steps {args.steps} --block {args.block}"


def write_section(path: Path, key: str, table: str, args, command: str | None = None,
                  cores: str = "one used", method: str = "medians of interleaved blocks") -> None:
    """Replaces the section between <!-- key:begin --> and <!-- key:end --> (atomic write)."""
    from importlib.metadata import version

    cpu = platform.processor() or platform.machine()
    header = (f"Measured {time.strftime('%Y-%m-%d')} on {cpu}"
              f" ({os.cpu_count()} cores, {cores}), drake {version('drake')}, mujoco "
              f"{version('mujoco')}, `{command or default_command(args)}`; {method}.")
    body = f"<!-- {key}:begin -->\n{header}\n\n{table}\n<!-- {key}:end -->"
    text = path.read_text() if path.exists() else "# Performance\n"
    begin, end = f"<!-- {key}:begin -->", f"<!-- {key}:end -->"
    if begin in text and end in text:
        text = text[: text.index(begin)] + body + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + body + "\n"
    from ferl_drake import atomic

    atomic.write_text(path, text)


if __name__ == "__main__":
    main()
