"""Evaluates the shipped policies and writes the results table and figures for docs/results.md.

    python analysis/results.py [--episodes 10] [--no-push] [--only 'ferl_fixed_*']

For every models/policies/<case>_<steps>.pt: 10 deterministic episodes in the env (return,
speed, falls), a 10 s closed-loop rollout in the Drake diagram (gait class, duty factor,
alternation, Floquet multipliers, largest push), figures in docs/figures/results/, and the
reward curves of the runs in models/policies/<case>_curves.csv (paper Fig. 4) and each case's
forward velocity (Figs. 5, 8, 11, `velocities.png`). By default only the policies without a
row in results.json run (e.g. a replaced one: analysis/ship_run.py archives its row); `--only`
re-evaluates the matching policies and keeps the other rows.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
from pathlib import Path

from ferl_drake import atomic
from ferl_drake.evaluation.claims import CLAIMS
from ferl_drake.evaluation.evaluate import evaluate
from ferl_drake.figures import write_doc_blocks
from ferl_drake.gait.record import Rollout
from ferl_drake.gait.report import (
    analyze,
    plot_case_velocities,
    plot_reward_bands,
    plot_reward_curves,
)
from ferl_drake.resources import parse_policy_name
from ferl_drake.training.config import load_config

ROOT = Path(__file__).resolve().parents[1]
POLICIES = ROOT / "models" / "policies"
RESUME = ROOT / "models" / "resume"  # committed checkpoints of runs that go on next session
FIG = ROOT / "docs" / "figures" / "results"
CACHE = FIG / "results.json"  # one row per policy file


def _label(name: str, config: Path) -> str:
    """Curve label with the feedback scale it was trained with (hip pitch, rad)."""
    if not config.is_file():
        return name
    c = load_config(config)
    return f"{c.case} (±{c.env.joint_scale[1]:g} rad)"


def table(rows: list[dict]) -> str:
    """The block ``results`` of docs/results.md from results.json's rows."""
    lines = ["| policy | return (10 ep.) | speed m/s (paper) | falls | gait (paper) | duty "
             "factor | alternation | phase offset | touchdowns/s | per foot per stride | "
             "stride s | T_step ms | max Floquet | smallest push survived N·s |", "|" + "---|" * 14]
    for r in rows:
        fl = f"{r['floquet']:.2f}" if r["floquet"] is not None else "none found"
        push = f"{r['push']:.0f}" if r["push"] is not None else "—"
        t_step = "—" if r["case"] == "rl" else f"{r['t_step_ms']:.0f}"  # rl has no feedforward
        lines.append(
            f"| {r['policy']} | {r['return']:.0f} | {r['vx']:.2f} ({r['paper_vx']}) | "
            f"{r['fall_rate']:.0%} | {r['gait']}, before it: {r['before_fall']} "
            f"({r['paper_gait']}) | {r['duty']:.2f} | {r['alternation']:.2f} | "
            f"{r['phase_offset']:.2f} | {r['touchdowns']:.1f} | {r['per_stride']:.1f} | "
            f"{r['stride_s']:.2f} | {t_step} | {fl} | "
            f"{push} |")
    return "\n".join(lines)


def ranger_max(run: str) -> bool:
    """Whether a run (shipped or carried) is Ranger Max's, this page's robot; other robots'
    curves are their pages' (the quadruped's: analysis/quadruped.py)."""
    return parse_policy_name(run)["robot"] is None


def write_cache(kept: dict) -> list[dict]:
    """Writes results.json (atomically) from the rows by policy; returns them in table order."""
    order = {"rl": 0, "ferl_fixed": 1, "ferl_varied": 2}
    rows = sorted(kept.values(), key=lambda r: (
        r.get("model", "v1"), order.get(r["case"], 3), float(r["steps"].rstrip("M")),
        r.get("seed", 0)))
    atomic.write_text(CACHE, json.dumps(rows, indent=2, default=float) + "\n")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--no-push", action="store_true")
    ap.add_argument("--only", default=None, help="glob of policy names to (re)evaluate; "
                                                 "default: those without a row")
    args = ap.parse_args()
    FIG.mkdir(parents=True, exist_ok=True)
    from ferl_drake.manifest import current

    shipped = {e.file for e in current(robot=None)}  # the manifest's Ranger Max policies
    kept = {r["policy"]: r for r in (json.loads(CACHE.read_text()) if CACHE.is_file() else [])
            if r["policy"] in shipped}
    only = args.only if args.only is None or args.only.endswith(".pt") else f"{args.only}.pt"
    for policy in [POLICIES / f for f in sorted(shipped)
                   if (fnmatch.fnmatch(f, only) if only else f not in kept)]:
        info = parse_policy_name(policy.stem)
        case, steps = info["case"], info["milestone"]
        ev = evaluate(policy, episodes=args.episodes)
        s = analyze(policy, FIG / policy.stem, seconds=10.0, push=not args.no_push,
                    replay=False)
        g, lc = s["gait"], s["limit_cycle"]
        pushes = [p["max_impulse"] for p in s["pushes"]]
        claim = CLAIMS.get((case, steps))  # the paper's speed and gait words, if it claims any
        paper_v, paper_gait = (claim.speed, claim.words) if claim else (float("nan"), "—")
        kept[policy.name] = row = {
            "policy": policy.name, "case": case, "steps": steps, "model": info["group"],
            "seed": info["seed"],
            "return": ev.mean_return, "vx": ev.mean_vx, "fall_rate": ev.fall_rate,
            "gait": g["gait"], "gait_reason": g["reason"], "before_fall": g["gait_before_fall"],
            "duty": sum(g["duty_factor"]) / 2,
            "alternation": g["alternation"], "phase_offset": g["phase_offset"],
            "t_step_ms": ev.mean_t_step * 1000, "touchdowns": sum(g["touchdown_rate"]) / 2,
            "per_stride": g["touchdowns_per_stride"], "stride_s": g["stride_time"],
            "floquet": lc["max_multiplier"] if lc["found"] else None,
            "floquet_reason": lc["reason"], "push": min(pushes) if pushes else None,
            "paper_vx": paper_v, "paper_gait": paper_gait,
        }
        print(json.dumps(row, default=float), flush=True)
        write_cache(kept)  # after each policy: a stop or a crash keeps what is done
    rows = write_cache(kept)  # also when none ran: rows of files no longer shipped drop out
    curves = {}  # shipped runs, then the earlier settings in tried/
    for p in sorted(POLICIES.glob("*_curves.csv")) + sorted(POLICIES.glob("tried/*_curves.csv")):
        name = p.stem.removesuffix("_curves")
        if not ranger_max(name):
            continue
        curves[_label(name, p.with_name(name + ".config.yaml"))] = p
    for run in sorted(RESUME.glob("*/curves.csv")):  # runs still training
        if not ranger_max(run.parent.name):
            continue
        curves[_label(run.parent.name, run.parent / "config.yaml") + ", in progress"] = run
    if curves:
        plot_reward_curves(curves, FIG / "reward_curves.png")
    bands = {}  # Fig. 4 over seeds: each case and model, every shipped seed's run
    for p in sorted(POLICIES.glob("*_curves.csv")):
        info = parse_policy_name(p.stem.removesuffix("_curves"))
        if info["robot"] is not None:  # another robot's run: its own page (ranger_max)
            continue
        bands.setdefault(f"{info['case']}, model {info['group']}", []).append(p)
    if bands:
        plot_reward_bands(bands, FIG / "reward_bands.png")
    cases = {}  # the paper's Figs. 5, 8, 11: each case's policies in one panel
    for r in rows:
        npz = FIG / r["policy"].removesuffix(".pt") / "rollout.npz"
        if npz.is_file():
            paper = None if r["paper_vx"] != r["paper_vx"] else r["paper_vx"]  # NaN: no claim
            label = r["policy"].removesuffix(".pt").removeprefix(r["case"] + "_")
            cases.setdefault(r["case"], {})[label] = (Rollout.load(npz), paper)
    if cases:
        plot_case_velocities(cases, FIG / "velocities.png")
    table_ = table(rows)
    atomic.write_text(FIG / "table.md", table_ + "\n")
    write_doc_blocks(ROOT / "docs" / "results.md", {"results": table_})
    print(table_)


if __name__ == "__main__":
    main()
