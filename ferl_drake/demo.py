"""`make demo`: the feedforward alone, hung and on the ground (paper Sec. 2.2), then the shipped
FERL-varied policy walking for 10 s in the Drake diagram, with a 3D replay."""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from pydrake.systems.analysis import Simulator  # noqa: E402

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles  # noqa: E402
from ferl_drake.control.observation import FALL_DROP  # noqa: E402
from ferl_drake.diagram import build_diagram, hold_still_feedback  # noqa: E402
from ferl_drake.model import FOOT_BODIES, standing_positions  # noqa: E402

HANG_HEIGHT = 1.5  # m, torso welded here: the soles hang ~0.55 m above the ground
POLICY = Path(__file__).resolve().parent.parent / "models" / "policies" / "ferl_varied_8M.pt"


def feedforward_only_run(hang: bool, seconds: float) -> dict:
    """Simulates the FERL-fixed diagram with zero feedback; returns per-step traces."""
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(),
                       hang_height=HANG_HEIGHT if hang else None)
    ctx = fd.diagram.CreateDefaultContext()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    q0 = standing_positions(fd.plant, fd.scene_graph,
                            feedforward_angles(1, 0.0, 0.4, FeedforwardParams()))
    fd.plant.SetPositions(pc, q0)
    sim = Simulator(fd.diagram, ctx)
    sim.Initialize()
    feet = [fd.plant.GetBodyByName(n) for n in FOOT_BODIES]
    z_port = fd.diagram.GetOutputPort("base_height")
    obs_port = fd.diagram.GetOutputPort("observation")
    trace = {"t": [], "left_foot": [], "right_foot": [], "base": [], "k_p": []}
    for k in range(int(round(seconds / 0.01)) + 1):
        if k:
            sim.AdvanceTo(k * 0.01)
        trace["t"].append(k * 0.01)
        for name, body in zip(("left_foot", "right_foot"), feet):
            trace[name].append(fd.plant.EvalBodyPoseInWorld(pc, body).translation()[2])
        trace["base"].append(z_port.Eval(ctx)[0])
        trace["k_p"].append(obs_port.Eval(ctx)[26])
    out = {k: np.array(v) for k, v in trace.items()}
    out["z0"] = float(out["base"][0])
    return out


def plot(hung: dict, ground: dict, path: Path) -> None:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for name, color in (("left_foot", "tab:red"), ("right_foot", "tab:green")):
        ax1.plot(hung["t"], hung[name] - hung[name].min(), color=color,
                 label=name.replace("_", " "))
    lifts = np.isin(hung["k_p"], (0, 2))
    ax1.fill_between(hung["t"], 0, 1, where=lifts, transform=ax1.get_xaxis_transform(),
                     color="0.9", label="a lift state (k_p = 0 or 2)")
    ax1.set_ylabel("ankle lift (m)")
    ax1.set_title("Hung in the air (torso welded): the feet step alternately")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(ground["t"], ground["base"], color="tab:blue", label="torso height")
    ax2.plot(ground["t"], ground["left_foot"], color="tab:red", lw=1, label="left ankle")
    ax2.plot(ground["t"], ground["right_foot"], color="tab:green", lw=1, label="right ankle")
    ax2.axhline(ground["z0"] - FALL_DROP, color="k", ls="--", lw=1,
                label="fall threshold (start − 0.4 m)")
    fell = ground["t"][ground["base"] < ground["z0"] - FALL_DROP]
    title = "On the ground: the feedforward alone falls"
    if len(fell):
        ax2.axvline(fell[0], color="0.5", lw=1)
        title += f" (episode would end at {fell[0]:.2f} s)"
    ax2.set_title(title)
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("height (m)")
    ax2.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def plot_policy(trace: dict, path: Path, title: str) -> None:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 5.5), sharex=True)
    ax1.plot(trace["t"], trace["vx"], color="tab:blue", lw=1)
    steady = trace["t"] > 2.0
    if steady.any():
        mean = trace["vx"][steady].mean()
        ax1.axhline(mean, color="k", ls="--", lw=1, label=f"mean after 2 s: {mean:.2f} m/s")
        ax1.legend(loc="lower right", fontsize=8)
    ax1.set_ylabel("forward velocity (m/s)")
    ax1.set_title(title)
    ax2.plot(trace["t"], trace["t_step"] * 1000, color="tab:purple", lw=1)
    ax2.set_ylabel("T_step (ms)")
    ax2.set_xlabel("time (s)")
    if trace["fell_at"] is not None:
        for ax in (ax1, ax2):
            ax.axvline(trace["fell_at"], color="tab:red", lw=1)
    fig.tight_layout()
    tmp = path.with_suffix(".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path)


def policy_demo(out: Path, policy: Path, seconds: float) -> dict:
    from ferl_drake.rollout import simulate

    trace = simulate("ferl_varied", policy, seconds, replay_html=out / "ferl_varied_replay.html")
    plot_policy(trace, out / "ferl_varied_velocity.png",
                f"FERL varied period, shipped policy ({policy.name}) in the Drake diagram")
    steady = trace["t"] > 2.0
    return {"policy": str(policy), "seconds": seconds, "fell_at_s": trace["fell_at"],
            "mean_vx_after_2s": float(trace["vx"][steady].mean()),
            "mean_t_step_ms": float(trace["t_step"][steady].mean() * 1000)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default="runs/demo", help="output folder")
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--policy", type=Path, default=POLICY, help="FERL-varied policy file")
    ap.add_argument("--policy-seconds", type=float, default=10.0)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    hung = feedforward_only_run(hang=True, seconds=args.seconds)
    ground = feedforward_only_run(hang=False, seconds=args.seconds)
    plot(hung, ground, out / "feedforward_only.png")
    fell = ground["t"][ground["base"] < ground["z0"] - FALL_DROP]
    summary = {
        "hung_left_lift_m": float(np.ptp(hung["left_foot"])),
        "hung_right_lift_m": float(np.ptp(hung["right_foot"])),
        "ground_start_height_m": ground["z0"],
        "ground_fall_time_s": float(fell[0]) if len(fell) else None,
    }
    print(f"hung: feet lift {summary['hung_left_lift_m']:.3f} m (left) and "
          f"{summary['hung_right_lift_m']:.3f} m (right), alternately")
    print(f"ground: starts at {summary['ground_start_height_m']:.3f} m, falls 0.4 m at "
          f"{summary['ground_fall_time_s']} s")
    print(f"wrote {out / 'feedforward_only.png'}", flush=True)
    if args.policy.is_file():
        summary["policy"] = policy_demo(out, args.policy, args.policy_seconds)
        p = summary["policy"]
        fell_at = "did not fall" if p["fell_at_s"] is None else f"fell at {p['fell_at_s']:.2f} s"
        print(f"policy: {p['mean_vx_after_2s']:.2f} m/s after 2 s, T_step "
              f"{p['mean_t_step_ms']:.0f} ms, {fell_at}; wrote "
              f"{out / 'ferl_varied_velocity.png'} and {out / 'ferl_varied_replay.html'}",
              flush=True)
    else:
        print(f"no policy at {args.policy}: skipped the closed-loop part")
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


if __name__ == "__main__":
    main()
