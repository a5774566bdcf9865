"""How and when the shipped policies fall: each fall of the evaluation episodes, its direction
and onset → docs/falls.md.

    python analysis/falls.py [POLICY ...] [--episodes 50] [--only GLOB]

Each policy (default: the 8 M policies of the current model and settings) runs the evaluation's
50 deterministic episodes (`ferl_drake.evaluation.evaluate`'s seeds 10,000+, the same episodes its
fall rate counts), read by `ferl_drake.gait.falls.fall_anatomy`. For each fall: when (s into
the episode); the direction its torso tips, where its tilt first passes 25° (one of eight 45°
sectors), or "sinks" if it never does (the legs fold under an upright torso); the onset, the
last time the torso's height and leans were all inside the band the episodes that did not fall
keep (their 0.5–99.5 % after the first second); the feedforward state at the onset and whether
the foot it lifts was still on the ground; and, over all the episodes, how the torso's
lean forward changes over each side's lift (`ferl_drake.gait.falls.lift_lean`). Cached per
policy in docs/figures/falls.json (`--only` re-runs the matching ones); writes the tables
between the markers of docs/falls.md (the falls; the rock beside the falls over seed blocks;
the falls over a minute, from the robust judge's timed 60-s episodes)
and docs/figures/falls.png (height and leans of every fall against time to the fall, over the
non-falling band).
"""

from __future__ import annotations

import argparse
import collections
import json
import math
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "falls.json"


def rollouts(name: str, episodes: int, reset_options: dict | None = None):
    """The evaluation's episodes of a shipped policy as `ferl_drake.gait.falls` series
    (`reset_options`: the env's, for every episode; analysis/first_lift.py's)."""
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED
    from ferl_drake.gait.falls import lean

    rows = []

    def on_step(env, obs, r, info):
        forward, left, tilt, azimuth = lean(*(float(v) for v in obs[:4]))
        rows.append((info["base_height"] - env.start_height, forward, left, info["vx"],
                     info["k_p"], info["left_contact"], info["right_contact"], tilt, azimuth))

    out = []
    for e in run_episodes(name, range(EVAL_SEED, EVAL_SEED + episodes), on_step=on_step,
                          on_reset=lambda env, obs, info: rows.clear(),
                          reset_options=reset_options):
        out.append((np.array(rows, float), e.terminated))
    return out


def analyse(name: str, episodes: int) -> dict:
    from ferl_drake.env import CONTROL_PERIOD
    from ferl_drake.gait.falls import fall_anatomy, lift_lean

    series = rollouts(name, episodes)
    return {**fall_anatomy(series, CONTROL_PERIOD), "lifts": lift_lean(series, CONTROL_PERIOD)}


START = 2.5  # s: the start from rest (the evaluation's steady speed counts from 2 s, ≥ 2.5 s)


def table(results: dict) -> str:
    lines = ["| policy | falls | when (s into the episode) | direction | onset before the fall "
             "(median, range) | feedforward state at the onset | lifting foot still down | "
             "lean forward over a lift after 2.5 s, left / right (° ± s.e.) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, res in results.items():
        f = res["falls"]
        lifts = " / ".join(f"{m:+.1f} ± {se:.1f}" for m, se, _ in
                           (res["lifts"]["left"], res["lifts"]["right"]))
        if not f:
            lines.append(f"| {name} | 0 of {res['episodes']} | — | — | — | — | — | {lifts} |")
            continue
        times = [x["time"] for x in f]
        onset = [x["onset_before"] for x in f]
        dirs = collections.Counter(x["direction"] for x in f)
        states = collections.Counter(x["onset_state"] for x in f)
        down = [x["lifting_foot_down"] for x in f if x["lifting_foot_down"] is not None]
        lines.append(
            f"| {name} | {len(f)} of {res['episodes']} | {np.median(times):.1f} median "
            f"({min(times):.1f}–{max(times):.1f}); {sum(t <= START for t in times)} in the "
            f"first {START:.1f} s | "
            + ", ".join(f"{d} {c}" for d, c in dirs.most_common())
            + f" | {np.median(onset):.2f} s ({min(onset):.2f}–{max(onset):.2f}) | "
            + ", ".join(f"{s} {c}" for s, c in states.most_common())
            + f" | {sum(down)} of {len(down)} | {lifts} |")
    return "\n".join(lines)


def rock(res: dict) -> float:
    """How far the torso rocks once per stride (°): half the difference between its lean
    forward over a right and over a left lift (the block's last column)."""
    return abs(res["lifts"]["right"][0] - res["lifts"]["left"][0]) / 2


def rock_and_falls(results: dict, falls: dict[str, dict] | None = None,
                   plant_steps: dict[str, float] | None = None) -> str:
    """docs/falls.md's block: each policy's rock beside its pooled falls from rest over the
    seed blocks (300 episodes where the robust judge measured it; `falls`, by default
    analysis/gait_dynamics.fall_measurements()), per case, and Spearman's ρ of the two with its
    exact permutation p; for the runners also over those trained and judged in the paper's
    0.01-s plant (`plant_steps`: policy -> its file's plant step, by default read from the
    files), the plant the reading of 2026-12-18 was written in."""
    from ferl_drake.resources import checkout_script, parse_policy_name

    gd = checkout_script("analysis/gait_dynamics.py")
    pooled = checkout_script("analysis/robust.py").pooled
    falls = gd.fall_measurements() if falls is None else falls
    if plant_steps is None:
        from ferl_drake.control.policy import PolicyFile

        policy_file = checkout_script("analysis/fall_blocks.py").policy_file
        plant_steps = {n: PolicyFile.load(policy_file(n)).plant_options.time_step
                       for n in results if n in falls}
    lines = ["| case | policy | rock (°) | plant step | pooled falls from rest (95 % CI) |",
             "|---|---|---|---|---|"]
    groups: dict[str, list[tuple[str, float, float]]] = {}
    for name, res in sorted(results.items()):
        if name not in falls:
            continue
        case = parse_policy_name(name)["case"]
        r, lo, hi, _ = pooled(falls[name])
        n = sum(b["episodes"] for b in falls[name]["blocks"])
        groups.setdefault(case, []).append((name, rock(res), r))
        lines.append(f"| {case} | {name} | {rock(res):.1f} | {plant_steps[name]:g} s | "
                     f"{100 * r:.1f} % ({100 * lo:.1f}–{100 * hi:.1f}), {n} episodes |")
    lines.append("")

    def rho_line(label, rows):
        x, y = [x for _, x, _ in rows], [y for *_, y in rows]
        if len(rows) < 3:
            return f"- {label}: {len(rows)} policies, too few for a rank correlation."
        r, p, how = gd.spearman_test(x, y)
        return (f"- {label}: Spearman's ρ between the rock and the falls {r:+.2f} over "
                f"{len(rows)} policies ({how} = {p:.3f}, two-sided).")

    for case, rows in sorted(groups.items()):
        lines.append(rho_line(f"{case}, all", rows))
        paper = [x for x in rows if plant_steps[x[0]] == 0.01]
        if len(paper) < len(rows):
            lines.append(rho_line(f"{case}, trained and judged in the 0.01-s plant", paper))
    return "\n".join(lines)


def figure(results: dict, path: Path) -> list[str]:
    """docs/figures/falls.png: every fall of each policy of the block (`results`, the whole
    cache, whichever policies this call measured) that falls, aligned at the fall line.
    Returns the policies drawn."""
    from ferl_drake.env import CONTROL_PERIOD
    from ferl_drake.figures import plt, save_figure

    names = [n for n, r in results.items() if r["falls"]]  # a policy without falls draws none
    fig, axes = plt.subplots(3, len(names), figsize=(2.1 * len(names), 6.5), sharex=True,
                             sharey="row", squeeze=False)
    labels = (("height", "height − start (m)", 1.0), ("forward", "lean forward (°)",
              180 / math.pi), ("left", "lean to the left (°)", 180 / math.pi))
    for col, name in enumerate(names):
        res = results[name]
        for row, (key, label, scale) in enumerate(labels):
            ax = axes[row, col]
            if res["band"] is not None:
                lo, hi = res["band"][key]
                ax.axhspan(lo * scale, hi * scale, color="0.85", zorder=0)
            for tr in res["traces"]:
                y = np.array(tr)[:, row]
                y = (np.unwrap(y) if row else y) * scale  # leans past ±180° stay continuous
                t = (np.arange(len(y)) - len(y) + 1) * CONTROL_PERIOD
                ax.plot(t, y, lw=0.8, alpha=0.7)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(label, fontsize=8)
            if row == 0:
                short = name.removesuffix("_8M").replace("_v2_", " v2\n", 1)
                ax.set_title(f"{short}\n{len(res['falls'])} falls of {res['episodes']}",
                             fontsize=7)
            if row == 2:
                ax.set_xlabel("s before the fall", fontsize=8)
    fig.suptitle("every fall of the 50 evaluation episodes, aligned at the fall line (grey: the "
                 "band the episodes that did not fall keep; policies without a fall left out)",
                 fontsize=9)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    save_figure(fig, path, dpi=90)
    return names


STARTS = (2.5, 5.0)  # s: the start from rest left out (2.5 s, the steady speed's), and with
# it the acceleration to the steady speed (the runners reach it by about 5 s)
LATER = 10.0  # s: where the training episodes of every setting but B's end (1,000 steps)


def rate_ratio_p(k1: int, e1: float, k2: int, e2: float) -> float:
    """Two-sided exact p of equal Poisson rates, k1 events over exposure e1 and k2 over e2:
    given k1 + k2, k1 is binomial with p = e1 / (e1 + e2) (the conditional test); the
    outcomes no more likely than the observed one summed."""
    n, q = k1 + k2, e1 / (e1 + e2)
    probs = [math.comb(n, k) * q ** k * (1 - q) ** (n - k) for k in range(n + 1)]
    return min(1.0, sum(pr for pr in probs if pr <= probs[k1] * (1 + 1e-9)))


def hazard(long: dict, starts=STARTS) -> dict:
    """A 60-s measurement's falls over time: per 10-s window (falls, episodes standing at its
    start); the falls and the episode-seconds standing in [LATER, end) ("later") and in
    [start, LATER) for each of `starts`; and for each start the exact p of equal rates."""
    times, n, end = sorted(long["fall_times"]), long["episodes"], float(long["seconds"])

    def counted(a, b):  # (falls in [a, b), episode-seconds standing in it)
        return (sum(a <= t < b for t in times),
                sum(min(max(t, a), b) - a for t in times) + (n - len(times)) * (b - a))

    windows = [(counted(a, a + 10)[0], n - sum(t < a for t in times))
               for a in range(0, math.ceil(end), 10)]
    later = counted(LATER, end)
    early = {a: counted(a, LATER) for a in starts}
    p = {a: rate_ratio_p(*early[a], *later) if early[a][0] + later[0] else 1.0
         for a in starts}
    return {"windows": windows, "early": early, "later": later, "p": p}


def over_a_minute(robust: dict) -> str:
    """docs/falls.md's block: for each policy whose 60-s episodes the robust judge timed
    (docs/figures/robust.json's fall times), the falls per 10-s window, and the fall rate
    after the training episodes' 10 s against the rate before it."""
    lines = ["| policy | 60-s episodes without a fall | falls per 10-s window, of those standing "
             "at its start | falls per minute standing: 2.5–10 s | 5–10 s | after 10 s | after "
             "10 s ÷ 2.5–10 s (exact p) | after 10 s ÷ 5–10 s (exact p) |",
             "|---|---|---|---|---|---|---|---|"]
    for name, m in sorted(robust.items()):
        long = m.get("long") if isinstance(m, dict) else None
        if not (isinstance(long, dict) and "fall_times" in long):
            continue
        h = hazard(long)
        k2, e2 = h["later"]
        later = 60 * k2 / e2
        rate = {a: 60 * k / e for a, (k, e) in h["early"].items()}
        cells = [f"{rate[a]:.2f} ({h['early'][a][0]})" for a in STARTS]
        cells.append(f"{later:.2f} ({k2})")
        for a in STARTS:
            cells.append(f"{later / rate[a]:.1f} (p {h['p'][a]:.2g})" if rate[a] else
                         "— (none before 10 s)" if k2 else "— (no falls)")
        lines.append(f"| {name} | {long['episodes'] - len(long['fall_times'])} of "
                     f"{long['episodes']} | " + ", ".join(f"{k}/{a}" for k, a in h["windows"])
                     + " | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="*", help="policy names (default: the current 8 M ones)")
    ap.add_argument("--episodes", type=int, default=50)
    ap.add_argument("--only", default=None,
                    help="glob of policy names to (re)run; default: those not in the cache")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import cached_results, write_doc_blocks
    from ferl_drake.manifest import current
    from ferl_drake.resources import checkout_script, in_shipped_group, parse_policy_name

    shipped = sorted(e.name for e in current())  # the manifest names what ships

    wanted = args.policies or [n for n in shipped if in_shipped_group(n)
                               and parse_policy_name(n)["milestone"] == "8M"]
    unknown = sorted(set(wanted) - set(shipped))
    if unknown:
        raise SystemExit(f"no shipped policy named {unknown} (models/policies/)")
    results, todo = cached_results(CACHE, shipped, wanted, args.only,
                                   valid=lambda r: r["episodes"] == args.episodes
                                   and "lifts" in r)
    for name in todo:
        results[name] = analyse(name, args.episodes)
        atomic.write_text(CACHE, json.dumps(dict(sorted(results.items()))))  # compact: traces
        print(table({name: results[name]}).splitlines()[-1], flush=True)
    results = dict(sorted(results.items()))
    figure(results, ROOT / "docs" / "figures" / "falls.png")  # the block's, not this call's
    robust = checkout_script("analysis/robust.py").CACHE
    write_doc_blocks(ROOT / "docs" / "falls.md", {
        "falls": table(results), "rock-and-falls": rock_and_falls(results),
        "over-a-minute": over_a_minute(json.loads(robust.read_text()) if robust.is_file()
                                       else {})}, title="# How the policies fall\n")
    print(table(results))


if __name__ == "__main__":
    main()
