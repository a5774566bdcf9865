"""How the gait classes move with a contact-force threshold → docs/evaluation.md.

    python analysis/contact_threshold.py [--episodes 20] [--only GLOB]

The evaluation's contact flags count a foot as down when any contact pair involves it, however
small its force. Here each policy's episodes (the evaluation's seeds) are classified again with
a foot down only while its normal force exceeds 0, 5 N and 25 N, beside the evaluation's rule
(any contact pair that involves the foot, whatever its force), the same 20 ms
gap rule (chatter debounced) applied after the threshold; and by the force-aware gap rule
(`gait.metrics.loaded_contact`: down from a force above 25 N until the foot's last contact
pair, so a load break inside a stance is no lift-off). Cached in
docs/figures/contact_threshold.json; the table between the markers of docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import collections
from pathlib import Path

import numpy as np

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "contact_threshold.json"
THRESHOLDS = (0.0, 5.0, 25.0)  # N
LOADED = "loaded 25 N"  # the force-aware gap rule's key, touching down at 25 N
# the runners, rl's boundary case, and the robust candidate G's runner, whose swing foot
# scuffs the ground (docs/evaluation.md#the-contact-force-threshold)
DEFAULT = ("ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M", "ferl_varied_v2_ds0_s2_8M",
           "rl_v2_s1_8M", "ferl_varied_v2_robust_step_s0_8M")


def measure(name: str, episodes: int) -> dict:
    from ferl_drake.control.feedforward import CONTROL_PERIOD
    from ferl_drake.evaluation.episodes import run_episodes
    from ferl_drake.evaluation.evaluate import EVAL_SEED, SKIP
    from ferl_drake.gait.metrics import gait_metrics, loaded_contact

    rows = []

    def on_step(env, obs, r, info):
        plant, pc = env.fd.plant, env.plant_context
        feet = [plant.GetBodyByName(n) for n in ("left_foot", "right_foot")]
        rows.append((*env.contacts.forces(pc), info["vx"],
                     *[plant.EvalBodyPoseInWorld(pc, f).translation()[0] for f in feet],
                     plant.GetPositions(pc)[4], info["left_contact"], info["right_contact"]))

    rules = ("pairs", *THRESHOLDS, LOADED)
    counts = {t: collections.Counter() for t in rules}
    for e in run_episodes(name, range(EVAL_SEED, EVAL_SEED + episodes), on_step=on_step,
                          on_reset=lambda env, obs, info: rows.clear()):
        a = np.array(rows)
        k = min(int(SKIP / CONTROL_PERIOD), max(0, len(a) - 20))
        pairs = a[k:, 6:8] > 0.5
        for t in rules:
            down = (pairs if t == "pairs" else loaded_contact(pairs, a[k:, :2], 25.0)
                    if t == LOADED else a[k:, :2] > t)
            m = gait_metrics(down, CONTROL_PERIOD, a[k:, 2], a[k:, 3:5],
                             fell=e.terminated, body_x=a[k:, 5])
            counts[t][m.gait_before_fall] += 1
    return {str(t): {g: c / episodes for g, c in counts[t].most_common()}
            for t in rules} | {"episodes": episodes}


def table(results: dict) -> str:
    lines = ["| policy | episodes | any contact pair (the evaluation's flags) | "
             + " | ".join(f"force > {t:g} N" for t in THRESHOLDS)
             + " | force-aware gaps: down from > 25 N until the last pair |",
             "|---|---|---|" + "---|" * (len(THRESHOLDS) + 1)]
    for name, r in sorted(results.items()):
        cells = [", ".join(f"{g} {s:.0%}" for g, s in r[str(t)].items())
                 for t in ("pairs", *THRESHOLDS, LOADED)]
        lines.append(f"| {name} | {r['episodes']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--only", default=None)
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import cached_results, write_doc_blocks

    results, todo = cached_results(CACHE, list(DEFAULT), only=args.only,
                                   valid=lambda r: LOADED in r)  # older entries lack the rule
    for name in todo:
        results[name] = measure(name, args.episodes)
        atomic.write_json(CACHE, results)
        print(name, results[name], flush=True)
    write_doc_blocks(ROOT / "docs" / "evaluation.md", {"contact-threshold": table(results)})
    print(table(results))


if __name__ == "__main__":
    main()
