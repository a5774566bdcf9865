"""The fast path's learning against the shipped run: reward curves to 2.46 M steps, one figure.

    python analysis/learning_check.py [--out docs/figures/learning_check.png]

Reads the shipped ferl_varied curve (SB3's own loop, fp32) and the curves of the check runs
kept in docs/figures/learning_check/ (`ferl train --config configs/ferl_varied.yaml --steps
2457600 --set runtime.precision=... --out ...`, their curves.csv copied there), and prints the
table of docs/PERFORMANCE.md#learning-with-the-fast-path.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from ferl_drake.figures import plt, save_figure

ROOT = Path(__file__).parents[1]
SHIPPED = ROOT / "models" / "policies" / "ferl_varied_curves.csv"
CHECKS = ROOT / "docs" / "figures" / "learning_check"
MILESTONE = 2_457_600


def read(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["timesteps"]) <= MILESTONE]
    return tuple(np.array([float(r[k]) for r in rows])
                 for k in ("timesteps", "ep_rew_mean", "steps_per_s"))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs" / "figures" / "learning_check.png"))
    args = ap.parse_args()
    curves = {"shipped: SB3 loop, fp32 (AMD EPYC)": SHIPPED}
    curves |= {p.stem.replace("_", " "): p for p in sorted(CHECKS.glob("*.csv"))}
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
    ax.set_xlabel("env steps (M)")
    ax.set_ylabel("mean episode return (stochastic, last 100)")
    ax.set_title("ferl_varied seed 0: the fast path against the shipped run")
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    save_figure(fig, args.out, dpi=110)


if __name__ == "__main__":
    main()
