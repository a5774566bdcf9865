"""Renders Ranger Max (RenderEngineVtk, headless) to a PNG for docs/model.md."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.gait.render import Renderer
from ferl_drake.model import standing_positions


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="docs/figures/ranger_max.png")
    args = ap.parse_args()
    r = Renderer(width=420, height=560)
    q = standing_positions(r.plant, r.scene_graph,
                           feedforward_angles(0, 0.2, 0.4, FeedforwardParams()))
    target = [0, 0, 0.75]
    views = [("front (x toward camera)", [3.0, 0, 2.0]),
             ("side (left leg toward camera)", [0, 3.0, 2.0]),
             ("three-quarter", [2.2, 2.0, 2.2])]
    fig, axes = plt.subplots(1, len(views), figsize=(3.6 * len(views), 5.2))
    for ax, (name, eye) in zip(axes, views):
        ax.imshow(r.render(q, eye, target))
        ax.set_title(name, fontsize=10)
        ax.axis("off")
    fig.suptitle("Ranger Max model (left lift at its top: red = left leg, green = right)")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
