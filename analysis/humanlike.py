"""How human each shipped gait is: markers against human ranges, the paper's two statements.

    python analysis/humanlike.py [--seconds 30] [--only GLOB] [--figure GLOB ...]

From a 30 s rollout of each shipped policy in the Drake diagram (the longest of up to 9
starts if it falls, `record_longest`):
`ferl_drake.gait.human` markers with bootstrap intervals over strides, each against the human
range of its gait class (walk or run; skip and hop against the nearer of the two by duty
factor), the paper's "straight stance leg" and "push-off" statements judged, and the left
leg's joint angles over a normalized stride (mean ± 1 sd) over the human curve shapes of its
reference gait (`human_curve`). Results are cached per policy in docs/figures/humanlike.json:
by default only policies missing from it are run, and those judged against other human ranges
than the reference file's now (`references_digest`: a row cached before a marker was added
counts fewer markers); `--only` re-runs the matching ones. Writes
docs/humanlike.md's tables for every policy and docs/figures/humanlike_joints.png for those
matching `--figure` (default: seed 0 of each case on the current model and settings).
"""

from __future__ import annotations

import fnmatch
from pathlib import Path

import numpy as np

from ferl_drake.resources import SHIPPED_GROUPS

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "humanlike.json"
# The joint-angle figure: the current model and settings of each case, seed 0 (a group's name
# part is its words joined by "_": "v2 ds0" -> ferl_varied_v2_ds0_s0_*).
FIGURE = tuple(f"{case}_{group.replace(' ', '_')}_s0_*" for case, group in SHIPPED_GROUPS.items())
GRID = np.linspace(0, 1, 51)
INSIDE = {True: "yes", False: "**no**", None: "not measured"}
JOINTS = ((1, "hip pitch", "hip_flexion_deg"), (2, "knee", "knee_flexion_deg"),
          (3, "ankle", "ankle_dorsiflexion_deg"))
NAMES = {"duty_factor": "duty factor", "double_support": "double support",
         "flight": "flight", "stance_knee_flexion_deg": "stance knee flexion (°)",
         "knee_rom_deg": "knee ROM (°)", "hip_rom_deg": "hip ROM (°)",
         "pushoff_plantarflexion_deg": "push-off plantarflexion (°)", "froude": "Froude",
         "stride_length_per_leg": "stride length / leg", "stride_frequency_hz":
         "stride frequency (Hz)", "stride_time_cv": "stride-time CV",
         "step_time_symmetry": "step-time symmetry index",
         "step_length_symmetry": "step-length symmetry index"}
# Markers without a human range in the reference file: reported as measured.
EXTRA = {"pushoff_impulse": "late-stance impulse / (weight × stride)",
         "swing_clearance_per_leg": "swing ankle lift / leg", "torso_pitch_deg": "torso pitch (°)"}


def measure(name: str, seconds: float) -> dict:
    """One policy's markers table, the paper's statements row and mean joint curves."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.human import humanlike_markers, judge, paper_statements, references_digest
    from ferl_drake.gait.metrics import rollout_metrics
    from ferl_drake.gait.record import record_longest
    from ferl_drake.gait.stride import stride_events

    pf = PolicyFile.load(ROOT / "models" / "policies" / f"{name}.pt")
    r, start = record_longest(build_diagram(pf.default_case, feedback=pf), seconds)
    gait = rollout_metrics(r).gait_before_fall
    m = humanlike_markers(r)
    if "error" in m:
        return {"gait": gait, "references": references_digest(),
                "table": f"**{name}**: {m['error']}\n", "statement": None}
    rows = judge(m, gait)
    ref = rows[0]["reference"] if rows else "walk"
    lasted = r.fell_at if r.fell else r.t[-1]
    lines = [f"**{name}** — {gait} ({m['strides']} strides of a {lasted:.0f} s rollout "
             f"from the {start} start; against human {ref})", "",
             "| marker | robot (95 % CI) | human | inside |", "|---|---|---|---|"]
    for row in rows:
        lo, hi = row["ci"]
        ci = f" ({lo:.2f}–{hi:.2f})" if np.isfinite(lo) else ""
        lines.append(f"| {NAMES.get(row['marker'], row['marker'])} | {row['value']:.2f}"
                     f"{ci} | {row['range'][0]}–{row['range'][1]} [{row['source']}] | "
                     f"{INSIDE[row['inside']]} |")
    for key, label in EXTRA.items():
        v, lo, hi = m[key]
        ci = f" ({lo:.2f}–{hi:.2f})" if np.isfinite(lo) else ""
        lines.append(f"| {label} | {v:.2f}{ci} | — | — |")
    inside = sum(row["inside"] is True for row in rows)
    measured = sum(row["inside"] is not None for row in rows)
    lines.append(f"\n{inside} of {measured} markers inside the human {ref} range.\n")
    s = paper_statements(m)
    statement = (
        f"| {name} | {gait} | {s['straight_stance_leg']['value_deg']:.0f}° | "
        f"{'yes' if s['straight_stance_leg']['holds'] else 'no'} | "
        f"{s['push_off']['value_deg']:.0f}° | {'yes' if s['push_off']['holds'] else 'no'} |")
    events = stride_events(r)
    curves = {}
    for joint, _, human_joint in JOINTS:
        c = [np.interp(GRID, np.linspace(0, 1, b - a), np.degrees(r.joint_angles[a:b, joint]))
             for a, b in zip(events, events[1:]) if b - a > 3]
        if c:
            curves[human_joint] = [np.mean(c, 0).tolist(), np.std(c, 0).tolist()]
    return {"gait": gait, "reference": ref, "references": references_digest(),
            "table": "\n".join(lines),
            "statement": statement, "curves": curves}


def figure(results: dict, path: Path):
    from ferl_drake.figures import plt, save_figure
    from ferl_drake.gait.human import human_curve

    names = [n for n in results if results[n].get("curves")]
    fig, axes = plt.subplots(3, len(names), figsize=(2.5 * len(names), 6.2), sharex=True,
                             sharey="row", squeeze=False)
    for col, name in enumerate(names):
        res = results[name]
        for row_i, (_, label, human_joint) in enumerate(JOINTS):
            ax = axes[row_i, col]
            human = human_curve(res["reference"], human_joint, GRID * 100)
            if human is not None:
                h, band = human
                ax.plot(GRID * 100, h, color="0.4", lw=1, ls="--")
                ax.fill_between(GRID * 100, h - band, h + band, color="0.6", alpha=0.2)
            if human_joint in res["curves"]:
                mean, sd = (np.array(a) for a in res["curves"][human_joint])
                ax.plot(GRID * 100, mean, color="tab:red")
                ax.fill_between(GRID * 100, mean - sd, mean + sd, color="tab:red", alpha=0.25)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"left {label} (°)", fontsize=8)
            if row_i == 0:
                ax.set_title(f"{name} ({res['gait']})", fontsize=8)
            if row_i == 2:
                ax.set_xlabel("% of the left stride", fontsize=8)
    fig.suptitle("left-leg joint angles over a normalized stride (red: mean ± 1 sd)\ngrey "
                 "dashed: the human curve of its reference gait, approximate, ± a typical "
                 "spread; flexion and dorsiflexion +", fontsize=9)
    save_figure(fig, path, dpi=100)


def main():
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--only", default=None,
                    help="glob of policy names to (re)run; default: those not in the cache")
    ap.add_argument("--figure", nargs="+", default=list(FIGURE),
                    help="globs of the policies drawn in the joint-angle figure")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import cached_results, write_doc_blocks
    from ferl_drake.gait.human import references_digest
    from ferl_drake.manifest import current

    # the manifest's Ranger Max policies (the markers are a biped's)
    shipped = sorted(e.name for e in current(robot=None))
    digest = references_digest()
    results, todo = cached_results(CACHE, shipped, only=args.only,
                                   valid=lambda r: r.get("references") == digest)
    print(f"{len(todo)} policies to run, {len(shipped) - len(todo)} cached", flush=True)
    for name in todo:
        results[name] = measure(name, args.seconds)
        atomic.write_json(CACHE, dict(sorted(results.items())))  # a kill loses one policy
        print(results[name]["statement"] or results[name]["table"], flush=True)
    results = dict(sorted(results.items()))
    atomic.write_json(CACHE, results)  # superseded policies leave the cache with their files
    figure({n: r for n, r in results.items()
            if any(fnmatch.fnmatch(n, g) for g in args.figure)},
           ROOT / "docs" / "figures" / "humanlike_joints.png")
    out = blocks(results)
    write_doc_blocks(ROOT / "docs" / "humanlike.md", out)
    print(out["humanlike-statements"])


def blocks(results: dict) -> dict[str, str]:
    """docs/humanlike.md's two blocks from the cached results (policy name → measure())."""
    statements = ["| policy | gait | mid-stance knee flexion | straight stance leg (≤ 25°) | "
                  "push-off plantarflexion | push-off (≥ 10°) |", "|---|---|---|---|---|---|"]
    statements += [r["statement"] for _, r in sorted(results.items()) if r["statement"]]
    return {"humanlike-statements": "\n".join(statements),
            "humanlike-markers": "\n".join(r["table"] for _, r in sorted(results.items()))}


if __name__ == "__main__":
    main()
