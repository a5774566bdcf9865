"""The fast path's learning against fp32 runs: reward curves to 2.46 M steps, over seeds.

    python analysis/learning_check.py [--out docs/figures/learning_check.png]

Two comparisons, one figure each, and the tables of docs/PERFORMANCE.md#learning-with-the-fast-path:

1. model v1, seed 0 (the first check): the shipped SB3-loop curve against the fast-path check
   runs kept in docs/figures/learning_check/*.csv (one seed each).
2. model v2, over seeds: the shipped fp32 runs (models/policies/ferl_varied_v2_s*_curves.csv)
   against the bf16 runs in docs/figures/learning_check/v2_<label>_s<seed>.csv
   (`ferl train --config configs/ferl_varied.yaml --seed S --steps 2457600
   --set runtime.precision=bf16 --set runtime.n_envs=32`, their curves.csv copied there).
"""

from __future__ import annotations

import argparse
import csv
import functools
import json
import re
from pathlib import Path

import numpy as np

from ferl_drake.figures import plt, save_figure

ROOT = Path(__file__).parents[1]
POLICIES = ROOT / "models" / "policies"
SHIPPED = POLICIES / "ferl_varied_curves.csv"
CHECKS = ROOT / "docs" / "figures" / "learning_check"
MILESTONE = 2_457_600


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= MILESTONE]
    return tuple(np.array([float(r[k]) for r in rows])
                 for k in ("timesteps", "ep_rew_mean", "steps_per_s"))


LAST = 5  # the 2.46 M return is the mean of the last 5 logged updates (each a 100-episode
# mean already); a single row swings ±5 % between neighbouring updates


def _finish(fig, ax, out: Path, title: str, fontsize: int) -> None:
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("mean episode return (stochastic, last 100)")
    ax.set_title(title)
    ax.legend(fontsize=fontsize, loc="upper left")
    ax.grid(alpha=0.3)
    save_figure(fig, out, dpi=110)


def v1_check(out: Path) -> None:
    curves = {"shipped: SB3 loop, fp32 (AMD EPYC)": SHIPPED}
    curves |= {p.stem.replace("_", " "): p for p in sorted(CHECKS.glob("fast_*.csv"))}
    ref = read(SHIPPED)[1][-1]
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    print("| run | return at 2.46 M | vs shipped | mean steps/s |")
    print("|---|---|---|---|")
    for name, path in curves.items():
        t, r, sps = read(path)
        ax.plot(t / 1e6, r, lw=2.2 if "shipped" in name else 1.4, label=name)
        print(f"| {name} | {r[-1]:,.0f} | {r[-1] / ref - 1:+.0%} | {sps[-1]:,.0f} |")
    ax.axhspan(0.85 * ref, 1.15 * ref, xmin=0.9, color="0.85", zorder=0,
               label="±15 % of the shipped return at 2.46 M")
    _finish(fig, ax, out, "model v1, ferl_varied seed 0: the fast path against the shipped run",
            fontsize=7)


def v2_groups() -> dict[str, dict[int, Path]]:
    groups: dict[str, dict[int, Path]] = {"fp32, 16 envs (shipped)": {}}
    for p in sorted(POLICIES.glob("ferl_varied_v2_s*_curves.csv")):
        groups["fp32, 16 envs (shipped)"][int(re.search(r"_s(\d+)_", p.name)[1])] = p
    for p in sorted(CHECKS.glob("v2_*_s*.csv")):
        m = re.fullmatch(r"v2_(.+)_s(\d+)", p.stem)
        groups.setdefault(m[1].replace("_", " "), {})[int(m[2])] = p
    return groups


@functools.cache
def _shipped_evaluations() -> dict:
    return json.loads((ROOT / "docs" / "figures" / "evaluation.json").read_text())


def deterministic(group: str, seed: int) -> dict | None:
    """The 2.46 M policy's 50-episode evaluation (`ferl evaluate --json`, seeds 10,000+):
    the shipped ones from docs/figures/evaluation.json, the checks' beside their curves."""
    if group.startswith("fp32"):
        return _shipped_evaluations().get(f"ferl_varied_v2_s{seed}_2.4M|nominal")
    path = CHECKS / f"v2_{group.replace(' ', '_')}_s{seed}.eval.json"
    return json.loads(path.read_text()) if path.is_file() else None


def _evaluation_cells(e: dict | None) -> str:
    if e is None:
        return "not evaluated | | "
    gait = ", ".join(f"{k} {v:.0%}" for k, v in sorted(e["gait_share"].items(),
                                                       key=lambda kv: -kv[1]))
    lo, hi = e["fall_ci"]
    return f"{e['fall_rate']:.0%} ({lo:.0%}–{hi:.0%}) | {e['mean_vx']:.2f} | {gait}"


def v2_check(out: Path) -> None:
    groups = v2_groups()
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    print("\n| runs (model v2, ferl_varied) | seed | return at 2.46 M (stochastic, mean of the "
          "last 5 updates) | steps/s over the run | deterministic, 50 episodes: falls (95 %) "
          "| speed (m/s) | gait |")
    print("|---|---|---|---|---|---|---|")
    means = {}
    for (name, seeds), color in zip(groups.items(), ("C0", "C3", "C2", "C4")):
        finals = []
        for seed, path in sorted(seeds.items()):
            t, r, sps = read(path)
            ax.plot(t / 1e6, r, color=color, lw=1.3, alpha=0.85,
                    label=f"{name}" if not finals else None)
            finals.append(float(r[-LAST:].mean()))
            print(f"| {name} | {seed} | {finals[-1]:,.0f} | {sps[-1]:,.0f} | "
                  f"{_evaluation_cells(deterministic(name, seed))} |")
        means[name] = np.mean(finals)
        print(f"| {name} | mean of {len(finals)} (lowest–highest) | **{means[name]:,.0f}** "
              f"({min(finals):,.0f}–{max(finals):,.0f}) | | | | |")
    ref_name = next(iter(groups))
    for name, m in means.items():
        if name != ref_name:
            print(f"\n{name} vs {ref_name}: {m / means[ref_name] - 1:+.1%} (seed means)")
    _finish(fig, ax, out, "model v2, ferl_varied: bf16 against fp32, every seed", fontsize=8)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "learning_check.png"))
    ap.add_argument("--out-v2", default=str(ROOT / "docs" / "figures" / "learning_check_v2.png"))
    args = ap.parse_args()
    v1_check(Path(args.out))
    v2_check(Path(args.out_v2))


if __name__ == "__main__":
    main()
