"""Swing-foot scuffs: short contacts of a foot inside the other's stance → docs/evaluation.md.

    python analysis/swing_scuffs.py [--episodes 20] [--only GLOB]

The classifier counts every contact of a foot that outlasts the 20-ms chatter gap as a
touchdown, so a swing foot that brushes the ground while the other foot carries the body breaks
the feet's alternation and turns a run into a "skip" (docs/gait.md). Each policy runs the
evaluation's first episodes (10 s from rest, seeds from EVAL_SEED, the first second skipped as
the evaluation does) and its scuffs are found by `gait.metrics.swing_scuffs` (a contact of at
most 30 ms that begins and ends inside the other foot's stance): how many per step of that
foot, how long after its lift-off, with what peak force and on which end of the sole (the
toe: the contact point ahead of the ankle). Beside the evaluation's class, and not a rule, the
class of the same episodes with the scuffs taken out. The rows: the robust candidate G's
shipped runners (trained in a 0.0025-s plant), the shipped ds0 runners in their own 0.01-s
plant, and ds0 seed 1 in the 0.0025-s plant, where it skips (docs/falls.md#the-plant-step);
ferl_fixed's paper seed 0, a skipper, as the control whose class should not move. Cached in
docs/figures/swing_scuffs.json; the block ``swing-scuffs`` in docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "swing_scuffs.json"
DOC = ROOT / "docs" / "evaluation.md"
TOE = 0.05  # m ahead of the ankle in the foot's frame: the toe's half of the sole
# (label, shipped policy, plant step or None for the policy's own)
FIXED = [("ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s0_8M", None),
         ("ferl_varied_v2_ds0_s1_8M", "ferl_varied_v2_ds0_s1_8M", None),
         ("ferl_varied_v2_ds0_s2_8M", "ferl_varied_v2_ds0_s2_8M", None),
         ("ferl_varied_v2_ds0_s1_8M in a 0.0025-s plant", "ferl_varied_v2_ds0_s1_8M", 0.0025),
         ("ferl_fixed_v2_s0_8M", "ferl_fixed_v2_s0_8M", None)]


def entries() -> list[tuple[str, str, float | None]]:
    """FIXED and G's shipped runners (by the robust judge's names)."""
    from ferl_drake.manifest import load_manifest
    from ferl_drake.resources import checkout_script

    robust = checkout_script("analysis/robust.py")
    shipped = set(load_manifest())
    return FIXED + [(n, n, None) for n in robust.candidate_names("G") if n in shipped]


def measure(policy: str, step: float | None, episodes: int) -> dict:
    from ferl_drake.control.feedforward import CONTROL_PERIOD
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED, SKIP
    from ferl_drake.gait.metrics import debounce, gait_metrics, swing_scuffs, touchdowns
    from ferl_drake.model import FOOT_BODIES
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(policy))
    kw = {} if step is None else {
        "plant_options": dataclasses.replace(pf.plant_options, time_step=step)}
    rows: list[tuple] = []
    feet: list = []

    def on_reset(env, obs, info):
        rows.clear()
        feet[:] = [env.fd.plant.GetBodyByName(n) for n in FOOT_BODIES]

    def on_step(env, obs, r, info):
        plant, pc = env.fd.plant, env.plant_context
        poses = [plant.EvalBodyPoseInWorld(pc, f) for f in feet]
        toe = [False, False]
        results = plant.get_contact_results_output_port().Eval(pc)
        for i in range(results.num_point_pair_contacts()):
            c = results.point_pair_contact_info(i)
            for k, f in enumerate(feet):
                if f.index() in (c.bodyA_index(), c.bodyB_index()):
                    toe[k] |= poses[k].inverse().multiply(c.contact_point())[0] > TOE
        rows.append((info["left_contact"], info["right_contact"], *env.contacts.forces(pc),
                     *toe, *[p.translation()[0] for p in poses], plant.GetPositions(pc)[4],
                     info["vx"]))

    gaits, cleaned = collections.Counter(), collections.Counter()
    scuffs, steps, delays, forces, toes = [0, 0], [0, 0], [], [], []
    for e in run_episodes(pf, range(EVAL_SEED, EVAL_SEED + episodes), on_step=on_step,
                          on_reset=on_reset, **kw):
        a = np.array(rows, dtype=float)
        k = min(int(SKIP / CONTROL_PERIOD), max(0, len(a) - 20))
        a = a[k:]
        contact = a[:, 0:2] > 0.5
        found = swing_scuffs(contact, CONTROL_PERIOD)
        c = debounce(contact, CONTROL_PERIOD)
        out = contact.copy()
        for f, s, t in found:
            out[s:t, f] = False
            scuffs[f] += 1
            before = np.flatnonzero(c[:s, f])
            if len(before):
                delays.append((s - before[-1]) * CONTROL_PERIOD)
            forces.append(float(a[s:t, 2 + f].max()))
            toes.append(bool(a[s:t, 4 + f].any()))
        for f, td in enumerate(touchdowns(c)):  # the foot's steps: its touchdowns less scuffs
            steps[f] += len(td) - sum(1 for g, _, _ in found if g == f)
        m = [gait_metrics(x, CONTROL_PERIOD, a[:, 9], a[:, 6:8], fell=e.terminated,
                          body_x=a[:, 8]) for x in (contact, out)]
        gaits[m[0].gait_before_fall] += 1
        cleaned[m[1].gait_before_fall] += 1

    def share(cnt):
        return {g: n / episodes for g, n in cnt.most_common()}

    return {"episodes": episodes, "plant_step": pf.plant_options.time_step if step is None
            else step, "scuffs": scuffs, "steps": steps,
            "delay_ms": float(1000 * np.median(delays)) if delays else None,
            "force_n": float(np.median(forces)) if forces else None,
            "toe_share": float(np.mean(toes)) if toes else None,
            "gait": share(gaits), "gait_without_scuffs": share(cleaned)}


def table(results: dict) -> str:
    def gaits(d):
        return ", ".join(f"{g} {100 * s:.0f} %" for g, s in d.items())

    def num(x, f):
        return "—" if x is None else f.format(x)

    lines = ["| policy | plant step | episodes | scuffs per step: left, right | after the foot's "
             "lift-off (median) | peak force (median) | on the toe | class (the evaluation's "
             "rule) | class without the scuffs (not a rule) |", "|---|---|---|---|---|---|---|"
             "---|---|"]
    for label, r in results.items():
        per = ", ".join(f"{s / max(n, 1):.2f}" for s, n in zip(r["scuffs"], r["steps"]))
        lines.append(
            f"| {label} | {r['plant_step']:g} s | {r['episodes']} | {per} | "
            f"{num(r['delay_ms'], '{:.0f} ms')} | {num(r['force_n'], '{:.0f} N')} | "
            f"{num(None if r['toe_share'] is None else 100 * r['toe_share'], '{:.0f} %')} | "
            f"{gaits(r['gait'])} | {gaits(r['gait_without_scuffs'])} |")
    return "\n".join(lines) + (
        "\n\nA scuff: a contact of a foot of at most 30 ms (after the 20-ms chatter gap is "
        "filled) that begins and ends while the other foot is down; per step: scuffs over that "
        "foot's other touchdowns; the evaluation's episodes from EVAL_SEED, the first second "
        "skipped.")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--only", default=None, help="glob of row labels to measure again")
    args = ap.parse_args()
    if args.episodes < 1:
        ap.error("--episodes must be at least 1")
    from ferl_drake.figures import measure_block

    rows = {label: (policy, step) for label, policy, step in entries()}
    print(measure_block(CACHE, list(rows), lambda label: measure(*rows[label], args.episodes),
                        table, DOC, "swing-scuffs", only=args.only))


if __name__ == "__main__":
    main()
