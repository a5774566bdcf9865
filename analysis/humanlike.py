"""How human each shipped gait is: markers against human ranges, the paper's two statements.

    python analysis/humanlike.py [--seconds 30]

From a 30 s rollout of each shipped policy in the Drake diagram (the longest of up to 9
starts if it falls, `record_longest`):
`ferl_drake.gait.human` markers with bootstrap intervals over strides, each against the human
range of its gait class (walk or run; skip and hop against the nearer of the two by duty
factor), the paper's "straight stance leg" and "push-off" statements judged, and the left
leg's joint angles over a normalized stride (mean ± 1 sd) over the human curve shapes of its
reference gait (`human_curve`). Writes docs/humanlike.md's tables
and docs/figures/humanlike_joints.png.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
POLICIES = sorted(p.stem for p in (ROOT / "models" / "policies").glob("*.pt"))
NAMES = {"duty_factor": "duty factor", "double_support": "double support",
         "flight": "flight", "stance_knee_flexion_deg": "stance knee flexion (°)",
         "knee_rom_deg": "knee ROM (°)", "hip_rom_deg": "hip ROM (°)",
         "pushoff_plantarflexion_deg": "push-off plantarflexion (°)", "froude": "Froude",
         "stride_length_per_leg": "stride length / leg", "stride_frequency_hz":
         "stride frequency (Hz)", "stride_time_cv": "stride-time CV"}
EXTRA = {"step_time_symmetry": "step-time symmetry index", "step_length_symmetry":
         "step-length symmetry index", "pushoff_impulse": "late-stance impulse / (weight × "
         "stride)", "swing_clearance_per_leg": "swing ankle lift / leg",
         "torso_pitch_deg": "torso pitch (°)"}


def main():
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.figures import plt, save_figure, write_doc_blocks
    from ferl_drake.gait.human import human_curve, humanlike_markers, judge, paper_statements
    from ferl_drake.gait.metrics import rollout_metrics
    from ferl_drake.gait.record import record_longest
    from ferl_drake.gait.stride import stride_events

    tables, statements = [], ["| policy | gait | mid-stance knee flexion | straight stance "
                              "leg (≤ 25°) | push-off plantarflexion | push-off (≥ 10°) |",
                              "|---|---|---|---|---|---|"]
    fig, axes = plt.subplots(3, len(POLICIES), figsize=(2.5 * len(POLICIES), 6.2),
                             sharex=True, sharey="row")
    for col, name in enumerate(POLICIES):
        pf = PolicyFile.load(ROOT / "models" / "policies" / f"{name}.pt")
        r, start = record_longest(build_diagram(pf.default_case, feedback=pf), args.seconds)
        gait = rollout_metrics(r).gait_before_fall
        m = humanlike_markers(r)
        if "error" in m:
            tables.append(f"**{name}**: {m['error']}\n")
            continue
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
                         f"{'yes' if row['inside'] else '**no**'} |")
        for key, label in EXTRA.items():  # no human range given: reported as measured
            v, lo, hi = m[key]
            ci = f" ({lo:.2f}–{hi:.2f})" if np.isfinite(lo) else ""
            lines.append(f"| {label} | {v:.2f}{ci} | — | — |")
        inside = sum(row["inside"] for row in rows)
        lines.append(f"\n{inside} of {len(rows)} markers inside the human {ref} range.\n")
        tables.append("\n".join(lines))
        s = paper_statements(m)
        statements.append(
            f"| {name} | {gait} | {s['straight_stance_leg']['value_deg']:.0f}° | "
            f"{'yes' if s['straight_stance_leg']['holds'] else 'no'} | "
            f"{s['push_off']['value_deg']:.0f}° | {'yes' if s['push_off']['holds'] else 'no'} |")
        events = stride_events(r)
        grid = np.linspace(0, 1, 51)
        joints = ((1, "hip pitch", "hip_flexion_deg"), (2, "knee", "knee_flexion_deg"),
                  (3, "ankle", "ankle_dorsiflexion_deg"))
        for row_i, (joint, label, human_joint) in enumerate(joints):
            curves = [np.interp(grid, np.linspace(0, 1, b - a),
                                np.degrees(r.joint_angles[a:b, joint]))
                      for a, b in zip(events, events[1:]) if b - a > 3]
            ax = axes[row_i, col]
            human = human_curve(ref, human_joint, grid * 100)
            if human is not None:
                h, band = human
                ax.plot(grid * 100, h, color="0.4", lw=1, ls="--")
                ax.fill_between(grid * 100, h - band, h + band, color="0.6", alpha=0.2)
            if curves:
                c = np.array(curves)
                ax.plot(grid * 100, c.mean(0), color="tab:red")
                ax.fill_between(grid * 100, c.mean(0) - c.std(0), c.mean(0) + c.std(0),
                                color="tab:red", alpha=0.25)
            ax.grid(alpha=0.3)
            if col == 0:
                ax.set_ylabel(f"left {label} (°)", fontsize=8)
            if row_i == 0:
                ax.set_title(f"{name} ({gait})", fontsize=8)
            if row_i == 2:
                ax.set_xlabel("% of the left stride", fontsize=8)
    fig.suptitle("left-leg joint angles over a normalized stride (red: mean ± 1 sd; grey "
                 "dashed: the human curve of its reference gait, approximate, ± a typical "
                 "spread; flexion and dorsiflexion +)", fontsize=9)
    save_figure(fig, ROOT / "docs" / "figures" / "humanlike_joints.png", dpi=100)
    write_doc_blocks(ROOT / "docs" / "humanlike.md",
                     {"humanlike-statements": "\n".join(statements),
                      "humanlike-markers": "\n".join(tables)})
    print("\n".join(statements))


if __name__ == "__main__":
    main()
