"""The robust setting's judge: its criteria (docs/evaluation.md#the-robust-setting…, written
before any run) as code, over the candidates' shipped policies.

    python analysis/robust.py [--only GLOB] [--policy PATH ...]

Screening: each candidate's seed-0 policy (`ferl_varied_v2_robust_<name>_s0_8M` from
`configs/ferl_varied_robust_<name>.yaml`; ferl_fixed's
`ferl_fixed_v2_robust_fixed_<name>_s0_8M` from `configs/ferl_fixed_robust_<name>.yaml`)
against its case's peer of seed 0 (the runner: the shipped one-tick runner; ferl_fixed: its
paper setting, trained in the mended physics), both on the three disjoint blocks of 100
ten-second episodes (analysis/fall_blocks.py's seeds, whose cached blocks are reused). A
candidate is kept when its pooled falls are lower with non-overlapping Wilson intervals, the
peer's main gait stays its main gait (≥ 50 % of the episodes) and its steady speed is within
10 % of the peer's. The goal, for a recipe's 3 seeds: pooled falls ≤ 2 % with the upper bound
≤ 5 % and the blocks agreeing (χ² p ≥ 0.05), ≥ 95 % of 100 sixty-second episodes (seeds
40,000+) without a fall, and ≤ 10 % falls under every sim-to-sim variant. The cases' own
settings (SETTINGS) are judged as recipes too, on their seeds trained in the mended physics:
the shipped runner's setting met the goal on seed 0 with no change. Their 60-s and sim-to-sim
parts run only for a seed whose falls from rest meet the goal; `--policy PATH` measures a
seed's file before it ships (its results follow it, analysis/ship_run.py). Cached in
docs/figures/robust.json; the block ``robust`` in docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
from pathlib import Path

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "robust.json"
DOC = ROOT / "docs" / "evaluation.md"
# configs/ferl_varied_robust_<suffix>.yaml; the manifest's settings robust_<suffix>
CANDIDATES = {"A": "pushes", "B": "long", "C": "starts", "D": "ramp"}
PEERS = {"ferl_varied": "ferl_varied_v2_ds0_s0_8M", "ferl_fixed": "ferl_fixed_v2_s0_8M"}
PEER = PEERS["ferl_varied"]
# Each case's own setting judged as a recipe, over its seeds trained mended: (label, name).
SETTINGS = {"ferl_varied": ("ds0, the shipped run setting", "ferl_varied_v2_ds0_s{}_8M"),
            "ferl_fixed": ("paper", "ferl_fixed_v2_s{}_8M")}
FALL_BLOCKS = ROOT / "docs" / "figures" / "fall_blocks.json"
# The peer's setting retrained in the mended physics, as every candidate is (issue 22's
# retraining; carried until its setting's three seeds replace the pre-mend files), measured
# beside the shipped peer while it is not shipped: the confound named in the docs.
MENDED_PEER = "models/resume/ferl_varied_v2_ds0_s0/policy.pt"
GOAL_RATE, GOAL_UPPER, GOAL_LONG, GOAL_VARIANT = 0.02, 0.05, 0.95, 0.10


def _blocks_module():
    return checkout_script("analysis/fall_blocks.py")


def policy_name(candidate: str, seed: int, case: str = "ferl_varied") -> str:
    """The runner's candidates: setting robust_<name> (the one-tick double stance of its
    shipped config included); ferl_fixed's: robust_fixed_<name> (the paper's double stance)."""
    setting = f"robust_{CANDIDATES[candidate]}" if case == "ferl_varied" else \
        f"robust_fixed_{CANDIDATES[candidate]}"
    return f"{case}_v2_{setting}_s{seed}_8M"


def setting_name(case: str, seed: int) -> str:
    return SETTINGS[case][1].format(seed)


def trained_mended(name: str) -> bool:
    """Whether the shipped policy (or policy file) was trained in the unit-quaternion physics."""
    from ferl_drake.control.policy import PolicyFile

    return PolicyFile.load(_blocks_module().policy_file(name)).trained_mended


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
    main = max(peer["gaits"], key=peer["gaits"].get)
    if candidate["gaits"].get(main, 0.0) < 0.5:
        return False, f"{main} (the peer's) is not its main gait"
    if abs(candidate["steady_vx"] / peer["steady_vx"] - 1) > 0.10:
        return False, "steady speed more than 10 % from the peer's"
    return True, "kept"


def meets_rate(m: dict) -> bool:
    """The goal's falls from rest: pooled ≤ 2 % with the Wilson upper bound ≤ 5 %."""
    rate, _, hi, _ = pooled(m)
    return rate <= GOAL_RATE and hi <= GOAL_UPPER


def meets_goal(m: dict) -> tuple[bool, str]:
    """One seed against the goal: (met, why)."""
    rate, _, hi, p = pooled(m)
    if not meets_rate(m):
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
    """A recipe meets the goal when 3 seeds (at least) each do; one seed that misses it
    settles the verdict at once (a seed still waiting for a part settles nothing)."""
    met = [s for s, m in seeds.items() if meets_goal(m)[0]]
    missed = [s for s, m in seeds.items() if not meets_goal(m)[0]
              and not meets_goal(m)[1].startswith("no ")]
    if missed:
        return (f"does not meet the goal (seed{'s' if len(missed) > 1 else ''} "
                f"{', '.join(map(str, missed))} miss{'' if len(missed) > 1 else 'es'} it; "
                f"{len(met)} of {len(seeds)} measured meet it)")
    if len(seeds) < 3:
        return f"open ({len(seeds)} of 3 seeds)"
    return "meets the goal" if len(met) == len(seeds) else \
        f"open ({len(seeds) - len(met)} of {len(seeds)} seeds wait for a part)"


def _fall_blocks_cached(name: str) -> dict:
    """analysis/fall_blocks.py's cached blocks (and 60-s episodes) of a shipped policy, where
    they are these blocks (its `reusable`, the same check in the other direction): the same
    episodes, not run twice."""
    cached = json.loads(FALL_BLOCKS.read_text()).get(name) if FALL_BLOCKS.is_file() else None
    return _blocks_module().reusable(cached) or {}


def complete(m: dict, full: bool = True) -> bool:
    """Whether a measurement has every part it needs: all of them for a candidate (`full`),
    the 60-s and sim-to-sim parts for a setting's seed only if its falls from rest meet the
    goal (otherwise its verdict is given)."""
    if "blocks" not in m:
        return False
    need_rest = full or meets_rate(m)
    return not need_rest or ("long" in m and "variants" in m)


def measure(name: str, have: dict | None = None, full: bool = True,
            blocks_only: bool = False) -> dict:
    """The policy's screening and goal measurements, each part run only where `have` (its
    cached ones) and analysis/fall_blocks.py's cache lack it: 3 × 100 ten-second episodes
    (gaits and steady speed pooled), the goal's 100 sixty-second episodes and every
    sim-to-sim variant's falls (50 episodes); without `full`, the last two only when the
    falls from rest meet the goal; `blocks_only`: the blocks alone (saved before the rest)."""
    from ferl_drake.evaluation.evaluate import SIM_TO_SIM, evaluate_variant

    fb = _blocks_module()
    out = dict(have or {})
    if "blocks" not in out:
        out.update({k: v for k, v in _fall_blocks_cached(name).items() if k not in out})
    if "blocks" not in out:
        out.update(fb.run(name))  # the blocks of analysis/fall_blocks.py, as there
    if "gaits" not in out:
        n = len(out["blocks"])
        gaits = {}
        for b in out["blocks"]:
            for g, share in b["gaits"].items():
                gaits[g] = gaits.get(g, 0.0) + share / n
        out.update(gaits=gaits, steady_vx=sum(b["steady_vx"] for b in out["blocks"]) / n)
    if blocks_only or not (full or meets_rate(out)):
        return out
    if "long" not in out:
        out["long"] = fb.run_long(name)  # the goal's 100 sixty-second episodes, as there
    if "variants" not in out:
        done = _evaluated_variants(name)  # analysis/evaluation_table.py's, the same episodes
        pf = fb.policy_file(name)
        out["variants"] = {v: done[v] if v in done else evaluate_variant(pf, v, 50).fall_rate
                           for v in SIM_TO_SIM if not v.startswith("nominal")}
    return out


def _evaluated_variants(name: str) -> dict[str, float]:
    """Variant -> fall rate of a shipped policy's sim-to-sim evaluations in
    docs/figures/evaluation.json (the mended physics; the same function, seeds and 50
    episodes as here, so they are not run twice)."""
    evaluation = ROOT / "docs" / "figures" / "evaluation.json"
    cached = json.loads(evaluation.read_text()) if evaluation.is_file() else {}
    out = {}
    for key, ev in cached.items():
        policy, _, variant = key.partition("|")
        if policy == name and variant != "nominal" and ev.get("episodes") == 50 and \
                ev.get("plant", {}).get("unit_quaternion") is True:
            out[variant] = float(ev["fall_rate"])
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


def _cells(m: dict) -> tuple[str, ...]:
    rate, lo, hi, p = pooled(m)
    main = max(m["gaits"], key=m["gaits"].get)
    long, variants = m.get("long"), m.get("variants")
    worst = max(variants, key=variants.get) if variants else None
    return (f"{100 * rate:.1f} % ({100 * lo:.1f}–{100 * hi:.1f}), "
            f"{'yes' if p >= 0.05 else 'no'}", f"{main} {100 * m['gaits'][main]:.0f} %",
            f"{m['steady_vx']:.2f}",
            f"{long['episodes'] - long['falls']} of {long['episodes']}" if long else "—",
            f"{100 * variants[worst]:.0f} % ({worst})" if worst else "—")


def _seeds(results: dict, names: list[str]) -> dict[int, dict]:
    """Seed -> measurement, for the names of seeds 0, 1, … that are measured."""
    return {s: results[n] for s, n in enumerate(names) if n in results}


def table(results: dict) -> str:
    """The block: the screening (peers and candidates per case), each case's own setting over
    its seeds trained mended, and the goal line."""
    peer = results.get(PEER)
    rows = ["| candidate | policy | pooled falls (95 % CI), blocks agree | main gait | steady "
            "m/s | 60-s episodes without a fall | sim-to-sim: worst falls | cost: steps, wall "
            "time; gait at 2.4 M | screening |", "|---|---|---|---|---|---|---|---|---|"]
    if peer is not None:
        rows.append(f"| peer (shipped) | {PEER} | " + " | ".join(_cells(peer)) +
                    f" | {cost(PEER)} | — |")
    if MENDED_PEER in results:
        rows.append("| peer retrained mended (not shipped yet) | `" + MENDED_PEER + "` | " +
                    " | ".join(_cells(results[MENDED_PEER])) + f" | {cost(MENDED_PEER)} | — |")
    for c in CANDIDATES:
        name = policy_name(c, 0)
        if name not in results:
            rows.append(f"| {c}: {CANDIDATES[c]} | {name} | not measured | | | | | "
                        f"{cost(name)} | open |")
            continue
        why = kept(results[name], peer)[1] if peer is not None else "no peer measured"
        rows.append(f"| {c}: {CANDIDATES[c]} | {name} | " + " | ".join(_cells(results[name]))
                    + f" | {cost(name)} | {why} |")
    fixed_peer = results.get(PEERS["ferl_fixed"])
    if fixed_peer is not None and not fixed_peer.get("trained_mended"):
        fixed_peer = None  # a peer trained in the drifting physics screens nothing
    if fixed_peer is not None:
        rows.append(f"| ferl_fixed peer (paper, trained mended) | {PEERS['ferl_fixed']} | " +
                    " | ".join(_cells(fixed_peer)) + f" | {cost(PEERS['ferl_fixed'])} | — |")
    for c in CANDIDATES:
        name = policy_name(c, 0, "ferl_fixed")
        if name in results:
            why = kept(results[name], fixed_peer)[1] if fixed_peer else "no mended peer yet"
            rows.append(f"| ferl_fixed {c}: {CANDIDATES[c]} | {name} | " +
                        " | ".join(_cells(results[name])) + f" | {cost(name)} | {why} |")
    recipes = []
    for case, case_peer in (("ferl_varied", peer), ("ferl_fixed", fixed_peer)):
        for c in CANDIDATES:
            names = [policy_name(c, s, case) for s in range(10)]
            seeds = {s: m for s, m in _seeds(results, names).items() if "long" in m}
            label = c if case == "ferl_varied" else f"ferl_fixed {c}"
            if set(seeds) == {0} and case_peer is not None and not kept(seeds[0], case_peer)[0]:
                recipes.append(f"{label}: not kept in screening, no more seeds")
            elif seeds:
                recipes.append(f"{label}: {recipe_verdict(seeds)}")
    settings = ["", "Each case's own setting as a recipe, over its seeds trained in the mended "
                "physics (the 60-s and sim-to-sim parts run where the falls from rest meet the "
                "goal):", "", "| setting | policy | pooled falls (95 % CI), blocks agree | "
                "main gait | steady m/s | 60-s episodes without a fall | sim-to-sim: worst "
                "falls | this seed against the goal |", "|---|---|---|---|---|---|---|---|"]
    for case, (label, _) in SETTINGS.items():
        names = [setting_name(case, s) for s in range(10)]
        seeds = {s: m for s, m in _seeds(results, names).items() if m.get("trained_mended")}
        shown = {s: setting_name(case, s) for s in seeds}
        for s, n in enumerate(names):  # a seed measured before it ships (--policy)
            run = n.rsplit("_", 1)[0]
            waiting = [k for k in results if k.endswith(".pt") and f"/{run}/" in f"/{k}"
                       and results[k].get("trained_mended")]
            if s not in seeds and waiting:
                seeds[s], shown[s] = results[waiting[0]], f"{run} (not shipped yet)"
        for s, m in sorted(seeds.items()):
            settings.append(f"| {case} {label} | {shown[s]} | " +
                            " | ".join(_cells(m)) + f" | {meets_goal(m)[1]} |")
        if seeds:
            recipes.append(f"{case} {label}: {recipe_verdict(seeds)}")
    if len(settings) == 5:
        settings.append("| — | no seed trained mended measured yet | | | | | | |")
    rows += settings
    rows += ["", "The goal (3 seeds, pooled ≤ 2 % with upper bound ≤ 5 %, 60-s episodes, "
             "sim-to-sim): " + ("; ".join(recipes) if recipes else "no recipe has its 3 seeds "
                                "measured yet") + "."]
    return "\n".join(rows)


def _stamped(name: str, m: dict, mended: bool) -> dict:
    """The measurement with what the other scripts need of it: whether its policy trained
    mended (settings count only such seeds) and, for a policy file, its SHA-256 (so
    analysis/ship_run.py can follow it to its shipped name)."""
    out = dict(m, trained_mended=mended)
    if name.endswith(".pt") and "policy_sha256" not in out:
        from ferl_drake.manifest import sha256_of

        out["policy_sha256"] = sha256_of(ROOT / name)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="glob of policy names to (re)measure; default: missing ones")
    ap.add_argument("--table-only", action="store_true", help="measure nothing: the block from "
                                                              "the cache")
    ap.add_argument("--policy", nargs="+", default=[], metavar="PATH",
                    help="also measure these policy files, not shipped yet (a setting's seed "
                         "waiting for its others): cached by path with their SHA-256, so the "
                         "results follow the file when analysis/ship_run.py ships it")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.manifest import current

    shipped = {e.name for e in current(milestone="8M")}
    wanted = [(PEER, True)] + [(policy_name(c, s, case), True) for case in PEERS
                               for c in CANDIDATES for s in range(10)
                               if policy_name(c, s, case) in shipped]
    if (ROOT / MENDED_PEER).is_file():
        wanted.insert(1, (MENDED_PEER, True))
    wanted += [(n, False) for case in SETTINGS for s in range(10)
               if (n := setting_name(case, s)) in shipped and n not in dict(wanted)]
    # (ferl_fixed's peer is its setting's seed 0: the line above adds it once it is shipped)
    for path in args.policy:
        if not Path(path).is_file():
            raise SystemExit(f"--policy {path}: no such file")
        path = Path(path).resolve()  # the checkout's files by their relative path
        wanted.append((str(path.relative_to(ROOT) if path.is_relative_to(ROOT) else path),
                       False))
    results = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    for name, full in [] if args.table_only else wanted:
        if name not in shipped and not name.endswith(".pt"):
            continue
        mended = trained_mended(name)
        if not mended and not full:
            continue  # a setting's seed trained before the mend is no evidence for a recipe
        again = fnmatch.fnmatch(name, args.only) if args.only else False
        have = {} if again else results.get(name, {})
        changed = again or not complete(have, full)
        if changed:
            if "blocks" not in have:  # saved first: the long parts may outlast a session
                have = results[name] = _stamped(name, measure(name, have, full,
                                                              blocks_only=True), mended)
                atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")
            results[name] = measure(name, have, full)
            print(name, results[name], flush=True)
        stamped = _stamped(name, results[name], mended)
        changed = changed or stamped != results[name]
        results[name] = stamped
        if changed:
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")  # resumable
    block = table(results)
    write_doc_blocks(DOC, {"robust": block})
    print(block)


if __name__ == "__main__":
    main()
