"""Animated GIFs of the shipped policies' gaits from their committed rollouts (docs/figures/).

    python analysis/gait_animations.py [--results docs/figures/results]

`ferl analyze` writes the same `gait.gif` for any policy; this regenerates the shipped ones
from the rollouts `analysis/results.py` recorded, without re-running the analysis.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ferl_drake.gait.record import Rollout
from ferl_drake.gait.report import write_animation


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="docs/figures/results")
    args = ap.parse_args()
    for rollout in sorted(Path(args.results).glob("*/rollout.npz")):
        out = write_animation(Rollout.load(rollout), rollout.with_name("gait.gif"))
        print(f"{out} ({out.stat().st_size / 1e3:.0f} kB)")


if __name__ == "__main__":
    main()
