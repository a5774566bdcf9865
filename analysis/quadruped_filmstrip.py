"""What each quadruped case's gait looks like: a filmstrip per case → docs/figures/quadruped/.

    python analysis/quadruped_filmstrip.py [--seed-of-policy 0]

For each case, the 8 M policy of the given training seed runs the evaluation's first episode
(RobotEnv, seed 10,000, from rest) and is drawn from its left (the env's ``rgb_array``
render, RenderEngineVtk) at FRAMES instants 0.05 s apart from 5 s on, well past the start
from rest: about one stride of the trots. The rows are the cases, the frames left to right;
the feet in contact at each frame are named under it (LF RF LH RH), and a frame where a body
other than the feet touches the ground says so. No number is measured here: the gaits'
figures are analysis/quadruped.py's.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
OUT = ROOT / "docs" / "figures" / "quadruped" / "filmstrips.png"
CASES = ("ferl_fixed", "ferl_varied", "rl")
START, EVERY, FRAMES = 5.0, 0.05, 6  # s
SIZE = (320, 240)  # pixels per frame
FEET = ("LF", "RF", "LH", "RH")


def filmstrip(name: str) -> list[tuple[np.ndarray, str]]:
    """(frame, caption) at START, START + EVERY, … of the policy's first evaluation episode."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.evaluation.evaluate import EVAL_SEED
    from ferl_drake.resources import shipped_policy
    from ferl_drake.robot_env import RobotEnv

    pf = PolicyFile.load(shipped_policy(name))
    ticks = {int(round((START + i * EVERY) / 0.01)) for i in range(FRAMES)}
    env = RobotEnv(policy=pf, max_episode_steps=max(ticks) + 1, render_mode="rgb_array",
                   render_size=SIZE)
    obs, _ = env.reset(seed=EVAL_SEED)
    out = []
    for tick in range(1, max(ticks) + 1):
        obs, _, terminated, truncated, info = env.step(env.policy_action(obs))
        if tick in ticks:
            feet = " ".join(f for f, c in zip(FEET, info["contacts"]) if c) or "flight"
            body = "; body on the ground" if info["body_contact"] else ""
            out.append((env.render(), f"{tick * 0.01:.2f} s: {feet}{body}"))
        if terminated or truncated:
            break
    env.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed-of-policy", type=int, default=0,
                    help="the training seed whose 8 M policies are drawn (default 0)")
    args = ap.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_drake import atomic

    names = [f"quadruped_{case}_s{args.seed_of_policy}_8M" for case in CASES]
    strips = [filmstrip(n) for n in names]
    fig, axes = plt.subplots(len(names), FRAMES, figsize=(2.2 * FRAMES, 2.0 * len(names)),
                             squeeze=False)
    for row, (name, strip) in enumerate(zip(names, strips)):
        for col in range(FRAMES):
            ax = axes[row][col]
            ax.set_xticks([])
            ax.set_yticks([])
            if col < len(strip):
                frame, caption = strip[col]
                ax.imshow(frame)
                ax.set_xlabel(caption, fontsize=6.5)
            if col == 0:
                ax.set_ylabel(name.replace("quadruped_", "").replace("_8M", " 8M"), fontsize=8)
    fig.suptitle("The quadruped's gaits seen from its left, 0.05 s apart (feet in contact "
                 "under each frame)", fontsize=9)
    fig.tight_layout()
    with atomic.atomic_path(OUT) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
