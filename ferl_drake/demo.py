"""`make demo`: the feedforward alone, hung and on the ground (paper Sec. 2.2), then the shipped
FERL-varied policy running for 10 s in the Drake diagram, with a 3D replay."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ferl_drake import atomic
from ferl_drake.control.observation import FALL_DROP
from ferl_drake.control.policy import PolicyFile
from ferl_drake.diagram import build_diagram, hold_still_feedback
from ferl_drake.figures import save_figure
from ferl_drake.gait.record import Rollout, record, replay_meshcat, write_replay

HANG_HEIGHT = 1.5  # m, torso welded here: the soles hang ~0.55 m above the ground
# The paper's run: model v2, one-tick double stance, seed 0 at 8 M (docs/stance_bounce.md)
POLICY = "ferl_varied_v2_ds0_s0_8M"  # the demo's runner, by its manifest name (in the wheel)


def feedforward_only_run(hang: bool, seconds: float) -> Rollout:
    """The FERL-fixed diagram with zero feedback, hung (torso welded) or on the ground."""
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(),
                       hang_height=HANG_HEIGHT if hang else None)
    return record(fd, seconds=seconds)


def plot(hung: Rollout, ground: Rollout, path: Path) -> None:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for i, (name, color) in enumerate((("left ankle", "tab:red"),
                                       ("right ankle", "tab:green"))):
        z = hung.foot_position[:, i, 2]
        ax1.plot(hung.t, z - z.min(), color=color, label=name)
    lifts = np.isin(hung.k_p, (0, 2))
    ax1.fill_between(hung.t, 0, 1, where=lifts, transform=ax1.get_xaxis_transform(),
                     color="0.9", label="a lift state (k_p = 0 or 2)")
    ax1.set_ylabel("ankle lift (m)")
    ax1.set_title("Hung in the air (torso welded): the feet step alternately")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(ground.t, ground.base_height, color="tab:blue", label="torso height")
    ax2.plot(ground.t, ground.foot_position[:, 0, 2], color="tab:red", lw=1, label="left ankle")
    ax2.plot(ground.t, ground.foot_position[:, 1, 2], color="tab:green", lw=1,
             label="right ankle")
    ax2.axhline(ground.start_height - FALL_DROP, color="k", ls="--", lw=1,
                label="fall threshold (start − 0.4 m)")
    title = "On the ground: the feedforward alone falls"
    if ground.fell:
        ax2.axvline(ground.fell_at, color="0.5", lw=1)
        title += f" (episode would end at {ground.fell_at:.2f} s)"
    ax2.set_title(title)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("height (m)")
    ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


def plot_policy(r: Rollout, path: Path, title: str) -> None:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax1.plot(r.t, r.vx, color="tab:blue", lw=1)
    steady = r.t > 2.0
    if steady.any():
        mean = r.vx[steady].mean()
        ax1.axhline(mean, color="k", ls="--", lw=1, label=f"mean after 2 s: {mean:.2f} m/s")
        ax1.legend(loc="lower right", fontsize=8)
    ax1.set_ylabel("forward velocity (m/s)")
    ax1.set_title(title)
    ax2.plot(r.t, r.t_step * 1000, color="tab:purple", lw=1)
    ax2.set_ylabel("T_step (ms)")
    ax2.set_xlabel("time (s)")
    if r.fell:
        for ax in (ax1, ax2):
            ax.axvline(r.fell_at, color="tab:red", lw=1)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)


TITLES = {"rl": "RL (no feedforward)", "ferl_fixed": "FERL fixed period",
          "ferl_varied": "FERL varied period"}


def policy_demo(out: Path, policy: Path, seconds: float) -> dict:
    """A policy of any case in its diagram: ``<case>_velocity.png`` and ``<case>_replay.html``."""
    pf = PolicyFile.load(policy)
    policy = Path(str(policy))
    case = pf.default_case
    meshcat = replay_meshcat()
    fd = build_diagram(case, feedback=pf, meshcat=meshcat)
    r = record(fd, seconds=seconds)
    write_replay(meshcat, out / f"{case}_replay.html", follow=r)
    plot_policy(r, out / f"{case}_velocity.png",
                f"{TITLES[case]}, policy {policy.name} in the Drake diagram")
    steady = r.t > 2.0
    return {"policy": str(policy), "case": case, "seconds": seconds,
            "fell_at_s": r.fell_at if r.fell else None,
            "mean_vx_after_2s": float(r.vx[steady].mean()),
            "mean_t_step_ms": float(r.t_step[steady].mean() * 1000)}


def main(argv=None) -> dict:
    from ferl_drake.cli import OneLineParser, positive_seconds

    ap = OneLineParser(prog="ferl demo", description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/demo", help="output folder")
    ap.add_argument("--seconds", type=positive_seconds("--seconds"), default=3.0,
                    help="seconds of each feedforward-only run (default 3)")
    ap.add_argument("--policy", default=POLICY,
                    help=f"policy file of any case, or a manifest name (default: {POLICY})")
    ap.add_argument("--policy-seconds", type=positive_seconds("--policy-seconds"),
                    default=10.0, help="seconds of the policy's run (default 10)")
    args = ap.parse_args(argv)
    _ = PolicyFile.load(args.policy).trained_setting  # a bad, missing or other robot's policy:
    # one line before anything is written
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    hung = feedforward_only_run(hang=True, seconds=args.seconds)
    ground = feedforward_only_run(hang=False, seconds=args.seconds)
    plot(hung, ground, out / "feedforward_only.png")
    lift = np.ptp(hung.foot_position[:, :, 2], axis=0)
    summary = {
        "hung_left_lift_m": float(lift[0]),
        "hung_right_lift_m": float(lift[1]),
        "ground_start_height_m": ground.start_height,
        "ground_fall_time_s": ground.fell_at if ground.fell else None,
    }
    print(f"hung: feet lift {lift[0]:.3f} m (left) and {lift[1]:.3f} m (right), alternately")
    print(f"ground: starts at {ground.start_height:.3f} m, falls 0.4 m at "
          f"{summary['ground_fall_time_s']} s")
    print(f"wrote {out / 'feedforward_only.png'}", flush=True)
    summary["policy"] = p = policy_demo(out, args.policy, args.policy_seconds)
    fell = "did not fall" if p["fell_at_s"] is None else f"fell at {p['fell_at_s']:.2f} s"
    print(f"policy ({p['case']}): {p['mean_vx_after_2s']:.2f} m/s after 2 s, T_step "
          f"{p['mean_t_step_ms']:.0f} ms, {fell}; wrote {out / (p['case'] + '_velocity.png')} "
          f"and {out / (p['case'] + '_replay.html')}")
    atomic.write_json(out / "summary.json", summary, strict=True)
    return summary


if __name__ == "__main__":
    main()
