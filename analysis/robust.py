"""The robust setting's judge: its criteria (docs/evaluation.md#the-robust-setting…, written
before any run) as code, over the candidates' shipped policies.

    python analysis/robust.py [--only GLOB]

Screening: each candidate's seed-0 runner (`ferl_varied_v2_robust_<name>_s0_8M`, trained from
`configs/ferl_varied_robust_<name>.yaml`) against the shipped one-tick runner of seed 0, both
on the three disjoint blocks of 100 ten-second episodes (analysis/fall_blocks.py's seeds). A
candidate is kept when its pooled falls are lower with non-overlapping Wilson intervals, "run"
stays its main gait (≥ 50 % of the episodes) and its steady speed is within 10 % of the
peer's. The goal, for a recipe's 3 seeds: pooled falls ≤ 2 % with the upper bound ≤ 5 % and the
blocks agreeing (χ² p ≥ 0.05), ≥ 95 % of 100 sixty-second episodes (seeds 40,000+) without a
fall, and ≤ 10 % falls under every sim-to-sim variant. Cached in docs/figures/robust.json;
the block ``robust`` in docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import fnmatch
import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "robust.json"
DOC = ROOT / "docs" / "evaluation.md"
# configs/ferl_varied_robust_<suffix>.yaml; the manifest's settings robust_<suffix>
CANDIDATES = {"A": "pushes", "B": "long", "C": "starts", "D": "ramp"}
PEER = "ferl_varied_v2_ds0_s0_8M"
# The peer's setting retrained in the mended physics, as every candidate is (issue 22's
# retraining; carried until its setting's three seeds replace the pre-mend files), measured
# beside the shipped peer while it is not shipped: the confound named in the docs.
MENDED_PEER = "models/resume/ferl_varied_v2_ds0_s0/policy.pt"
GOAL_RATE, GOAL_UPPER, GOAL_LONG, GOAL_VARIANT = 0.02, 0.05, 0.95, 0.10


def _blocks_module():
    spec = importlib.util.spec_from_file_location("fall_blocks", ROOT / "analysis" /
                                                  "fall_blocks.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def policy_name(candidate: str, seed: int) -> str:
    return f"ferl_varied_v2_robust_{CANDIDATES[candidate]}_s{seed}_8M"


def pooled(m: dict) -> tuple[float, float, float, float]:
    """(rate, Wilson low, Wilson high, χ² p) of a measurement's blocks."""
    from ferl_drake.evaluation.evaluate import wilson

    fb = _blocks_module()
    k = sum(b["falls"] for b in m["blocks"])
    n = sum(b["episodes"] for b in m["blocks"])
    lo, hi = wilson(k, n)
    _, _, p = fb.homogeneity([b["falls"] for b in m["blocks"]],
                             [b["episodes"] for b in m["blocks"]])
    return k / n, lo, hi, p


def kept(candidate: dict, peer: dict) -> tuple[bool, str]:
    """The screening rule: (kept, why)."""
    rate, _, hi, _ = pooled(candidate)
    peer_rate, peer_lo, _, _ = pooled(peer)
    if not (rate < peer_rate and hi < peer_lo):  # lower, the intervals not overlapping
        return False, "falls not lower beyond their intervals"
    if candidate["gaits"].get("run", 0.0) < 0.5:
        return False, "run is not its main gait"
    if abs(candidate["steady_vx"] / peer["steady_vx"] - 1) > 0.10:
        return False, "steady speed more than 10 % from the peer's"
    return True, "kept"


def meets_goal(m: dict) -> tuple[bool, str]:
    """One seed against the goal: (met, why)."""
    rate, _, hi, p = pooled(m)
    if not (rate <= GOAL_RATE and hi <= GOAL_UPPER):
        return False, "pooled falls above 2 % or its upper bound above 5 %"
    if p < 0.05:
        return False, "its seed blocks disagree"
    if m.get("long") is None:
        return False, "no 60-s episodes yet"
    if 1 - m["long"]["falls"] / m["long"]["episodes"] < GOAL_LONG:
        return False, "fewer than 95 % of the 60-s episodes without a fall"
    variants = m.get("variants")
    if not variants:
        return False, "no sim-to-sim yet"
    if any(v > GOAL_VARIANT for v in variants.values()):
        return False, "falls above 10 % under a sim-to-sim variant"
    return True, "met"


def recipe_verdict(seeds: dict[int, dict]) -> str:
    """A recipe meets the goal when 3 seeds (at least) each do."""
    if len(seeds) < 3:
        return f"open ({len(seeds)} of 3 seeds)"
    met = [s for s, m in seeds.items() if meets_goal(m)[0]]
    return "meets the goal" if len(met) == len(seeds) else \
        f"does not meet the goal ({len(met)} of {len(seeds)} seeds do)"


def measure(name: str, have: dict | None = None) -> dict:
    """The policy's screening and goal measurements, each part run only where `have` (its
    cached ones) lacks it: 3 × 100 ten-second episodes (gaits and steady speed pooled), the
    goal's 100 sixty-second episodes and every sim-to-sim variant's falls (50 episodes)."""
    from ferl_drake.evaluation.evaluate import SIM_TO_SIM, evaluate_variant

    fb = _blocks_module()
    out = dict(have or {})
    if "blocks" not in out:
        out.update(fb.run(name))  # the blocks of analysis/fall_blocks.py, as there
        n = len(out["blocks"])
        gaits = {}
        for b in out["blocks"]:
            for g, share in b["gaits"].items():
                gaits[g] = gaits.get(g, 0.0) + share / n
        out.update(gaits=gaits, steady_vx=sum(b["steady_vx"] for b in out["blocks"]) / n)
    if "long" not in out:
        out["long"] = fb.run_long(name)  # the goal's 100 sixty-second episodes, as there
    if "variants" not in out:
        pf = fb.policy_file(name)
        out["variants"] = {v: evaluate_variant(pf, v, 50).fall_rate for v in SIM_TO_SIM
                           if not v.startswith("nominal")}
    return out


def cost(policy: str) -> str:
    """What the policy's run cost, from its records (shipped, or a policy file's run folder,
    e.g. a carried run): steps and wall time (the curves' last row; the machine is shared, so
    minutes are rough) and the 2.4 M milestone's main gait in the 50-episode evaluation
    (docs/figures/evaluation.json); "—" without records."""
    import csv

    run = policy.rsplit("_", 1)[0]
    curves = (ROOT / policy).parent / "curves.csv" if policy.endswith(".pt") else \
        ROOT / "models" / "policies" / f"{run}_curves.csv"
    if not curves.is_file():
        return "—"
    with open(curves) as f:
        last = list(csv.DictReader(f))[-1]
    out = f"{int(last['timesteps']) / 1e6:.1f} M steps, {float(last['wall_time_s']) / 60:.0f} min"
    evaluation = ROOT / "docs" / "figures" / "evaluation.json"
    early = json.loads(evaluation.read_text()).get(f"{run}_2.4M|nominal") \
        if evaluation.is_file() else None
    if early and early["gait_share"]:
        out += f"; 2.4 M: {max(early['gait_share'], key=early['gait_share'].get)}"
    return out


def table(results: dict) -> str:
    peer = results.get(PEER)
    rows = ["| candidate | policy | pooled falls (95 % CI), blocks agree | main gait | steady "
            "m/s | 60-s episodes without a fall | sim-to-sim: worst falls | cost: steps, wall "
            "time; gait at 2.4 M | screening |", "|---|---|---|---|---|---|---|---|---|"]

    def cells(m):
        rate, lo, hi, p = pooled(m)
        main = max(m["gaits"], key=m["gaits"].get)
        long, variants = m.get("long"), m.get("variants")
        worst = max(variants, key=variants.get) if variants else None
        return (f"{100 * rate:.1f} % ({100 * lo:.1f}–{100 * hi:.1f}), "
                f"{'yes' if p >= 0.05 else 'no'}", f"{main} {100 * m['gaits'][main]:.0f} %",
                f"{m['steady_vx']:.2f}",
                f"{long['episodes'] - long['falls']} of {long['episodes']}" if long else "—",
                f"{100 * variants[worst]:.0f} % ({worst})" if worst else "—")

    if peer is not None:
        rows.append(f"| peer (shipped) | {PEER} | " + " | ".join(cells(peer)) +
                    f" | {cost(PEER)} | — |")
    if MENDED_PEER in results:
        rows.append("| peer retrained mended (not shipped yet) | `" + MENDED_PEER + "` | " +
                    " | ".join(cells(results[MENDED_PEER])) + f" | {cost(MENDED_PEER)} | — |")
    for c in CANDIDATES:
        name = policy_name(c, 0)
        if name not in results:
            rows.append(f"| {c}: {CANDIDATES[c]} | {name} | not measured | | | | | "
                        f"{cost(name)} | open |")
            continue
        why = kept(results[name], peer)[1] if peer is not None else "no peer measured"
        rows.append(f"| {c}: {CANDIDATES[c]} | {name} | " + " | ".join(cells(results[name]))
                    + f" | {cost(name)} | {why} |")
    recipes = []
    for c in CANDIDATES:
        seeds = {s: results[policy_name(c, s)] for s in range(10)
                 if policy_name(c, s) in results and "long" in results[policy_name(c, s)]}
        if set(seeds) == {0} and peer is not None and not kept(seeds[0], peer)[0]:
            recipes.append(f"{c}: not kept in screening, no more seeds")
        elif seeds:
            recipes.append(f"{c}: {recipe_verdict(seeds)}")
    rows += ["", "The goal (3 seeds, pooled ≤ 2 % with upper bound ≤ 5 %, 60-s episodes, "
             "sim-to-sim): " + ("; ".join(recipes) if recipes else "no recipe has its 3 seeds "
                                "measured yet") + "."]
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="glob of policy names to (re)measure; default: missing ones")
    ap.add_argument("--table-only", action="store_true", help="measure nothing: the block from "
                                                              "the cache")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.manifest import current

    shipped = {e.name for e in current(milestone="8M")}
    wanted = [PEER] + [policy_name(c, s) for c in CANDIDATES for s in range(10)
                       if policy_name(c, s) in shipped]
    if (ROOT / MENDED_PEER).is_file():
        wanted.insert(1, MENDED_PEER)
    results = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    for name in [] if args.table_only else wanted:
        again = fnmatch.fnmatch(name, args.only) if args.only else False
        have = {} if again else results.get(name, {})
        if again or not all(k in have for k in ("blocks", "long", "variants")):
            results[name] = measure(name, have)
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")  # resumable
            print(name, results[name], flush=True)
    write_doc_blocks(DOC, {"robust": table(results)})
    print(table(results))


if __name__ == "__main__":
    main()
