"""Hop or skip: rl_v2_s1_8M's boundary case, by its contact sequences → docs/evaluation.md.

    python analysis/hop_or_skip.py [--episodes 20]

An independent judge called rl_v2_s1_8M a hop in 20 of 20 episodes (its seeds 5000–5019) where
this project's classifier said skip. A hop and a skip differ in one number, the phase offset
between the feet (`gait.metrics`: hop within 0.2 of 0 or 1, skip between 0.2 and 0.4 or 0.6 and
0.8), and the classifier takes it from the feet's fore-aft swing relative to the torso
(`motion_phase`), where a touchdown-based judge takes it from the touchdowns (`phase_offset`).
So each episode is classified both ways, on the judge's seeds and this project's evaluation
seeds, for the shipped file (trained in the mended physics) and for the file it replaced
(read from git at the commit docs/figures/replaced.json names; run in today's mended env), for
the other rl files and for eight walkers, runners and skippers (`GAITED`: the stride band must
not read a harmonic of their strides), with the episodes' phase offsets both ways, the share
of touchdown events where both feet land together (within `SYNC_WINDOW`), and a picture of
4 s of contacts and swings per file (docs/figures/hop_or_skip.png). Cached in
docs/figures/hop_or_skip.json.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import hashlib
import json
import math
import subprocess
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "hop_or_skip.json"
FIGURE = ROOT / "docs" / "figures" / "hop_or_skip.png"
REPLACED = ROOT / "docs" / "figures" / "replaced.json"
NAME = "rl_v2_s1_8M"
OTHERS = ("rl_v2_s0_3.6M", "rl_v2_s0_8M", "rl_v2_s1_3.6M", "rl_v2_s2_3.6M", "rl_v2_s2_8M")
# Walkers, runners and skippers: where a stance's bounces could push the band's lower edge
# above the stride frequency and the band read a harmonic (the check before adopting it).
GAITED = ("ferl_varied_v2_ds0_s0_2.4M", "ferl_varied_v2_ds0_s1_2.4M", "ferl_fixed_v2_ds0_s1_2.4M",
          "ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M", "ferl_varied_v2_ds0_s2_8M",
          "ferl_fixed_v2_s0_8M", "ferl_varied_v2_s0_8M")
SEED_BLOCKS = {"judge's seeds": 5000, "evaluation seeds": 10000}
MAX_TOUCHDOWNS_PER_STRIDE = 4  # the stride band: a stance with at most three bounces
WINDOW = (3.0, 7.0)  # s of the pictured episode (of the judge's block)


def policies() -> dict:
    """Label -> PolicyFile: the shipped file, each file it replaced (from git), the other rl
    files and the gaited ones."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.resources import shipped_policy

    out = {f"{NAME} (shipped)": PolicyFile.load(shipped_policy(NAME))}
    out |= {name: PolicyFile.load(shipped_policy(name)) for name in OTHERS + GAITED}
    replaced = json.loads(REPLACED.read_text()).get(NAME, {}) if REPLACED.is_file() else {}
    for sha, r in replaced.items():
        blob = subprocess.run(["git", "show", f"{r['commit']}:models/policies/{NAME}.pt"],
                              cwd=ROOT, capture_output=True, check=True).stdout
        if hashlib.sha256(blob).hexdigest() != sha:
            raise SystemExit(f"{NAME} at {r['commit'][:7]} is not the replaced file {sha[:12]}")
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{NAME}.pt"
            path.write_bytes(blob)
            out[f"{NAME} (the file replaced at {r['commit'][:7]})"] = PolicyFile.load(path)
    return out


def measure(pf, first_seed: int, episodes: int) -> dict:
    from ferl_drake.control.feedforward import CONTROL_PERIOD
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import SKIP
    from ferl_drake.gait.metrics import (
        SYNC_WINDOW,
        classify,
        debounce,
        gait_metrics,
        motion_phase,
        touchdowns,
    )

    rows, per, disagreed = [], [], False

    def on_step(env, obs, r, info):
        plant, pc = env.fd.plant, env.plant_context
        rows.append((info["left_contact"], info["right_contact"], info["vx"],
                     *[plant.EvalBodyPoseInWorld(pc, plant.GetBodyByName(f)).translation()[0]
                       for f in ("left_foot", "right_foot")], plant.GetPositions(pc)[4]))

    for e in run_episodes(pf, range(first_seed, first_seed + episodes), on_step=on_step,
                          on_reset=lambda env, obs, info: rows.clear()):
        a = np.array(rows, dtype=float)
        k = min(int(SKIP / CONTROL_PERIOD), max(0, len(a) - 20))
        c, vx, feet, body = a[k:, :2] > 0.5, a[k:, 2], a[k:, 3:5], a[k:, 5]
        swing = gait_metrics(c, CONTROL_PERIOD, vx, feet, fell=e.terminated, body_x=body)
        land = gait_metrics(c, CONTROL_PERIOD, vx, feet, fell=e.terminated)
        td = touchdowns(debounce(c, CONTROL_PERIOD))
        # The stride band: the swing's dominant frequency searched only where a stride holds
        # at most MAX_TOUCHDOWNS_PER_STRIDE touchdowns of a foot (slower motion is a sway).
        rate = np.mean([len(x) for x in td]) / (len(c) * CONTROL_PERIOD)
        off, period = motion_phase(feet, body, CONTROL_PERIOD,
                                   min_freq=rate / MAX_TOUCHDOWNS_PER_STRIDE)
        band = dataclasses.replace(swing, fell=False, phase_offset=off, stride_time=period,
                                   touchdowns_per_stride=rate * period) \
            if math.isfinite(off) else dataclasses.replace(land, fell=False)
        t_l, t_r = td[0] * CONTROL_PERIOD, td[1] * CONTROL_PERIOD
        together = (float(np.mean([np.min(np.abs(t_r - t)) <= SYNC_WINDOW for t in t_l]))
                    if len(t_l) and len(t_r) else float("nan"))
        per.append({"seed": e.seed, "fell": bool(e.terminated),
                    "class_swing": swing.gait_before_fall, "class_touchdowns":
                    land.gait_before_fall, "class_band": classify(band)[0],
                    "offset_band": band.phase_offset, "offset_swing": swing.phase_offset,
                    "offset_touchdowns": land.phase_offset, "together": together,
                    "touchdowns_per_stride": swing.touchdowns_per_stride,
                    "touchdowns_per_stride_band": band.touchdowns_per_stride})
        # The picture's episode: the first where the swing and the touchdowns disagree.
        if e.seed == first_seed or (not disagreed and swing.gait_before_fall !=
                                    land.gait_before_fall):
            trace, disagreed = _window(a), swing.gait_before_fall != land.gait_before_fall
            pictured = len(per) - 1
    return {"episodes": per, "trace": trace, "pictured": pictured}


def _window(a: np.ndarray) -> dict:
    """The pictured window of an episode's record (rows from tick `start`), 4 decimals: the
    cache keeps only what the figure draws."""
    from ferl_drake.control.feedforward import CONTROL_PERIOD

    start, stop = (int(round(t / CONTROL_PERIOD)) for t in WINDOW)
    return {"start": start, "rows": np.round(np.asarray(a)[start:stop], 4).tolist()}


def _pictured(label: str, block: str) -> bool:
    return label.startswith(NAME) and block == next(iter(SEED_BLOCKS))


def _circular_mean(x) -> float:
    """`gait.footfalls.circular_mean` of the finite offsets (NaN where an episode had none)."""
    from ferl_drake.gait.footfalls import circular_mean

    x = [v for v in x if math.isfinite(v)]
    return circular_mean(x) if x else float("nan")


def table(results: dict) -> str:
    lines = ["| policy | seeds | episodes | class by the feet's swing (this project's rule) | "
             "class by the touchdowns | class by the swing in the stride band | phase offset: "
             "swing, touchdowns, stride band (circular means) | touchdowns of a foot per "
             "stride: swing, stride band (mean; range of the swing's) | left touchdowns with "
             "the right one within 30 ms |",
             "|---|---|---|---|---|---|---|---|---|"]
    keys = ("class_swing", "class_touchdowns", "class_band")
    for label, blocks in results.items():
        for block, r in blocks.items():
            ep = r["episodes"]
            share = {key: collections.Counter(e[key] for e in ep) for key in keys}
            cells = [", ".join(f"{g} {n / len(ep):.0%}" for g, n in share[key].most_common())
                     for key in keys]
            together = np.nanmean([e["together"] for e in ep])
            offsets = ", ".join(f"{_circular_mean(e[k] for e in ep):.2f}"
                                for k in ("offset_swing", "offset_touchdowns", "offset_band"))
            tps = [e["touchdowns_per_stride"] for e in ep]
            band = np.nanmean([e["touchdowns_per_stride_band"] for e in ep])
            lines.append(
                f"| {label} | {block} ({ep[0]['seed']}–{ep[-1]['seed']}) | {len(ep)} | "
                f"{' | '.join(cells)} | {offsets} | {np.nanmean(tps):.1f}, {band:.1f} "
                f"({np.nanmin(tps):.1f}–{np.nanmax(tps):.1f}) | {together:.0%} |")
    return "\n".join(lines)


def figure(results: dict, path: Path) -> None:
    """Per file, 4 s of a judge's-seed episode (the first where the swing and the touchdowns
    disagree, else the first): contact bars and each foot's fore-aft position relative to the
    torso (a hop swings both legs together, a skip out of phase)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ferl_drake.control.feedforward import CONTROL_PERIOD
    from ferl_drake.figures import save_figure

    labels = [label for label in results if label.startswith(NAME)]
    fig, axes = plt.subplots(len(labels), 1, figsize=(9, 2.6 * len(labels)), squeeze=False)
    for ax, label in zip(axes[:, 0], labels):
        block = results[label][next(iter(SEED_BLOCKS))]
        a = np.array(block["trace"]["rows"])
        t = (block["trace"]["start"] + np.arange(len(a)) + 1) * CONTROL_PERIOD
        m = (t >= WINDOW[0]) & (t <= WINDOW[1])
        for f, (name, colour) in enumerate((("left", "tab:blue"), ("right", "tab:red"))):
            ax.plot(t[m], a[m, 3 + f] - a[m, 5], color=colour, label=f"{name} foot x − torso x")
            down = a[m, f] > 0.5
            ax.fill_between(t[m], -0.62 - 0.1 * f, -0.54 - 0.1 * f, where=down, color=colour,
                            step="mid", alpha=0.8)
        ep = block["episodes"][block["pictured"]]
        ax.set_title(f"{label}, seed {ep['seed']}: swing says {ep['class_swing']} "
                     f"(offset {ep['offset_swing']:.2f}), touchdowns say "
                     f"{ep['class_touchdowns']} (offset {ep['offset_touchdowns']:.2f})",
                     fontsize=9)
        ax.set_ylabel("m (bars: contact)")
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("time in the episode (s)")
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--again", action="store_true", help="measure again, ignoring the cache")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks

    files = policies()
    results = {} if args.again or not CACHE.is_file() else json.loads(CACHE.read_text())
    results = {k: v for k, v in results.items() if k in files}
    for label, pf in files.items():
        if label in results and all(len(b["episodes"]) == args.episodes and
                                    "touchdowns_per_stride_band" in b["episodes"][0]
                                    for b in results[label].values()):
            continue
        results[label] = {block: measure(pf, seed, args.episodes)
                          for block, seed in SEED_BLOCKS.items()
                          if label.startswith(NAME) or block == "evaluation seeds"}
        for block, r in results[label].items():
            if not _pictured(label, block):
                del r["trace"], r["pictured"]
        atomic.write_json(CACHE, results)
        print(label, "measured", flush=True)
    figure(results, FIGURE)
    write_doc_blocks(ROOT / "docs" / "evaluation.md", {"hop-or-skip": table(results)})
    print(table(results))


if __name__ == "__main__":
    main()
