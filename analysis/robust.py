"""The robust setting's judge: its criteria (docs/evaluation.md#the-robust-setting…, written
before any run) as code, over the candidates' shipped policies.

    python analysis/robust.py [--only GLOB] [--policy PATH ...]

Screening: each candidate's policies of seeds 0 and 1 (`ferl_varied_v2_robust_<name>_s<N>_8M`
from `configs/ferl_varied_robust_<name>.yaml`; ferl_fixed's
`ferl_fixed_v2_robust_fixed_<name>_s<N>_8M` from `configs/ferl_fixed_robust_<name>.yaml`)
pooled, against its case's own setting's seeds 0 and 1 trained in the mended physics (the
runner: the one-tick double stance; ferl_fixed: the paper setting) pooled, all on the three
disjoint blocks of 100 ten-second episodes (analysis/fall_blocks.py's seeds, whose cached
blocks are reused). A candidate is kept when its pooled falls are lower with non-overlapping
Wilson intervals, the peers' main gait stays its main gait (≥ 50 % of the episodes) and its
steady speed is within 10 % of the peers'. (Screening was on seed 0 alone until the
runner's seed 1 fell 20 times as often as its seed 0: one seed cannot tell a candidate from
the seed spread, so A and D, screened that way, wait for their seed 1.) The goal, for a
recipe's 3 seeds: pooled falls ≤ 2 % with the upper bound ≤ 5 % and the blocks agreeing
(χ² p ≥ 0.05), ≥ 95 % of 100 sixty-second episodes (seeds 40,000+) without a fall, and ≤ 10 %
falls under every sim-to-sim variant. The cases' own settings (SETTINGS) are judged as
recipes too, on their seeds trained in the mended physics. Their 60-s and sim-to-sim parts
run only for a seed whose falls from rest meet the goal; `--policy PATH` measures a
seed's file before it ships (its results follow it, analysis/ship_run.py). Cached in
docs/figures/robust.json; the block ``robust`` in docs/evaluation.md and its figure,
docs/figures/robust.png.
"""

from __future__ import annotations

import argparse
import fnmatch
import functools
import json
from pathlib import Path

from ferl_drake.resources import checkout_script, policy_run_name

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "robust.json"
FIGURE = ROOT / "docs" / "figures" / "robust.png"
DOC = ROOT / "docs" / "evaluation.md"
# The docs that show the block: the readings' page and the results page (the issue asks both).
DOCS = (DOC, ROOT / "docs" / "results.md")
# configs/ferl_varied_robust_<suffix>.yaml; the manifest's settings robust_<suffix>
# (D+I, C+K and D+L: combinations of kept changes; J: either lift first; K: across
# frictions; L: a speed cap in the reward; M: the action noise annealed; registered
# 2026-12-24, D+L 2026-12-25, before their runs; N: ML-Agents' PPO loss and schedules, the
# paper's trainer, 2026-12-25 before its runs; O: N with ML-Agents' Adam, 2026-12-25 before
# its runs.)
CANDIDATES = {"A": "pushes", "B": "long", "C": "starts", "D": "ramp", "E": "horizon",
              "F": "mirror", "G": "step", "I": "plants", "D+I": "ramp_plants", "J": "lifts",
              "K": "frictions", "L": "capped", "C+K": "starts_frictions", "M": "noise",
              "D+L": "ramp_capped", "N": "mlagents", "O": "mlagents_adam"}
# A candidate registered for one case only: its rows appear in that case's part alone.
ONE_CASE = {"C+K": "ferl_fixed", "D+L": "ferl_varied"}
# The seeds a shipped run's name may carry (_s0 … _s9).
NAMED_SEEDS = range(10)
# Seeds a candidate and its peers are screened on (pooled): see the docstring for why 2.
SCREEN_SEEDS = 2
# Each case's own setting judged as a recipe, over its seeds trained mended: (label, name).
SETTINGS = {"ferl_varied": ("ds0, the shipped run setting", "ferl_varied_v2_ds0_s{}_8M"),
            "ferl_fixed": ("paper", "ferl_fixed_v2_s{}_8M")}
FALL_BLOCKS = ROOT / "docs" / "figures" / "fall_blocks.json"
GOAL_RATE, GOAL_UPPER, GOAL_LONG, GOAL_VARIANT = 0.02, 0.05, 0.95, 0.10
SPEED_TOLERANCE = 0.10  # the screening's steady speed: within 10 % of the peer's, either way


@functools.cache  # loading a script runs it: once per process, not once per pooled count
def _blocks_module():
    return checkout_script("analysis/fall_blocks.py")


def policy_name(candidate: str, seed: int, case: str = "ferl_varied") -> str:
    """The runner's candidates: setting robust_<name> (the one-tick double stance of its
    shipped config included); ferl_fixed's: robust_fixed_<name> (the paper's double stance)."""
    setting = f"robust_{CANDIDATES[candidate]}" if case == "ferl_varied" else \
        f"robust_fixed_{CANDIDATES[candidate]}"
    return f"{case}_v2_{setting}_s{seed}_8M"


def candidate_names(candidate: str, case: str = "ferl_varied") -> list[str]:
    """A candidate's 8 M policy names, seed s at index s (shipped or not)."""
    return [policy_name(candidate, s, case) for s in NAMED_SEEDS]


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


def _averaged(parts: list[tuple[int, dict, float]]) -> dict:
    """Gait shares and steady speed of (episodes, gaits, steady_vx) parts — the blocks of one
    seed, or several seeds — averaged over their episodes."""
    total = sum(k for k, _, _ in parts)
    gaits: dict[str, float] = {}
    for k, shares, _ in parts:
        for g, share in shares.items():
            gaits[g] = gaits.get(g, 0.0) + share * k / total
    return {"gaits": gaits, "steady_vx": sum(vx * k for k, _, vx in parts) / total}


def pool(ms: list[dict]) -> dict:
    """Several seeds' measurements as one: their blocks together, main gait shares and steady
    speed averaged over their episodes."""
    return {"blocks": [b for m in ms for b in m["blocks"]],
            **_averaged([(sum(b["episodes"] for b in m["blocks"]), m["gaits"], m["steady_vx"])
                         for m in ms])}


def falls_lower(candidate: dict, peer: dict) -> bool:
    """The screening rule's first test: the candidate's pooled falls lower than the peer's,
    the Wilson intervals not overlapping."""
    rate, _, hi, _ = pooled(candidate)
    peer_rate, peer_lo, _, _ = pooled(peer)
    return rate < peer_rate and hi < peer_lo


def kept(candidate: dict, peer: dict) -> tuple[bool, str]:
    """The screening rule on (pooled) measurements: (kept, why)."""
    if not falls_lower(candidate, peer):
        return False, "falls not lower beyond their intervals"
    main = max(peer["gaits"], key=peer["gaits"].get)
    if candidate["gaits"].get(main, 0.0) < 0.5:
        return False, f"{main} (the peer's) is not its main gait"
    if abs(candidate["steady_vx"] / peer["steady_vx"] - 1) > SPEED_TOLERANCE:
        return False, f"steady speed more than {100 * SPEED_TOLERANCE:.0f} % from the peer's"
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
            blocks_only: bool = False, save=None, workers: int = 1) -> dict:
    """The policy's screening and goal measurements, each part run only where `have` (its
    cached ones) and analysis/fall_blocks.py's cache lack it: 3 × 100 ten-second episodes
    (gaits and steady speed pooled), the goal's 100 sixty-second episodes and every
    sim-to-sim variant's falls (50 episodes); without `full`, the last two only when the
    falls from rest meet the goal; `blocks_only`: the blocks alone (saved before the rest).
    A part's pieces (a block, a chunk of 60-s episodes, a variant) go to `save(out)` as they
    finish, under ``partial``, so a judge cut off goes on where it stopped; `workers`: the
    processes each evaluation's episodes are shared among (the figures the same)."""
    from ferl_drake.evaluation.evaluate import SIM_TO_SIM, evaluate_variant

    fb = _blocks_module()
    out = dict(have or {})
    partial = dict(out.pop("partial", {}))

    def keep(key, value):
        partial[key] = value
        if save is not None:
            save(dict(out, partial=partial))

    if "blocks" not in out:
        out.update({k: v for k, v in _fall_blocks_cached(name).items() if k not in out})
    if "blocks" not in out:
        _progress(name, "3 blocks of 100 ten-second episodes")
        # the blocks of analysis/fall_blocks.py, as there
        out.update(fb.run(name, done=partial.get("blocks"),
                          save=lambda b: keep("blocks", b), workers=workers))
    partial.pop("blocks", None)  # whole now: its pieces are not kept beside it
    if "gaits" not in out:
        out.update(_averaged([(b["episodes"], b["gaits"], b["steady_vx"])
                              for b in out["blocks"]]))
    if blocks_only or not (full or meets_rate(out)):
        return dict(out, partial=partial) if partial else out
    if "long" not in out:
        _progress(name, "100 sixty-second episodes")
        # the goal's 100 sixty-second episodes, as there
        out["long"] = fb.run_long(name, done=partial.get("long"),
                                  save=lambda c: keep("long", c), workers=workers)
    partial.pop("long", None)
    if "variants" not in out:
        done = _evaluated_variants(name)  # analysis/evaluation_table.py's, the same episodes
        done.update(partial.get("variants", {}))
        pf = fb.policy_file(name)
        todo = [v for v in SIM_TO_SIM if not v.startswith("nominal") and v not in done]
        if todo:
            _progress(name, f"sim-to-sim, 50 episodes under each of {', '.join(todo)}")
        for v in todo:
            done[v] = evaluate_variant(pf, v, 50, workers=workers).fall_rate
            keep("variants", {k: done[k] for k in SIM_TO_SIM if k in done})
        out["variants"] = {v: done[v] for v in SIM_TO_SIM if not v.startswith("nominal")}
    return out


def _progress(name: str, part: str) -> None:
    """One line a part (each takes minutes), so a log shows where a long judge stands."""
    import sys
    import time

    print(f"{time.strftime('%H:%M:%S')} {name}: {part}", file=sys.stderr, flush=True)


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
    if policy.endswith(".pt"):  # a policy file: its run's carry in git first (what a clone has)
        carry = ROOT / "models" / "resume" / Path(policy).parent.name / "curves.csv"
        curves = carry if carry.is_file() else (ROOT / policy).parent / "curves.csv"
    else:
        curves = ROOT / "models" / "policies" / f"{run}_curves.csv"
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
    """Seed -> measurement, for the names of seeds 0, 1, … that are measured (a judge cut
    off before its blocks have all run has only ``partial`` ones: not measured yet)."""
    return {s: results[n] for s, n in enumerate(names) if "blocks" in results.get(n, {})}


def setting_seeds(results: dict, case: str) -> dict[int, tuple[str, str, dict]]:
    """Seed -> (label, cache key, measurement) of a case's own setting, its seeds trained
    mended only: shipped, or a policy file measured before it ships (--policy; labelled so)."""
    out = {}
    for s in NAMED_SEEDS:
        name = setting_name(case, s)
        if "blocks" in results.get(name, {}) and results[name].get("trained_mended"):
            out[s] = (name, name, results[name])
            continue
        run = policy_run_name(name)
        waiting = [k for k in results if k.endswith(".pt") and f"/{run}/" in f"/{k}"
                   and results[k].get("trained_mended") and "blocks" in results[k]]
        if waiting:
            out[s] = (f"{run} (not shipped yet)", waiting[0], results[waiting[0]])
    return out


def falls_to_keep(mine: list[dict], peer: dict) -> tuple[int, int]:
    """(k, n): the most falls in n episodes (as many as a measured seed's) that one more seed
    may have for the pool of `mine` and it to pass the rule's first test against the pooled
    `peer` (−1 where none does). The test reads the pooled count alone, so where in the
    seed's blocks the falls land does not matter."""
    blocks = mine[0]["blocks"]
    n = sum(b["episodes"] for b in blocks)
    most = -1
    for k in range(n + 1):  # the pooled rate and its upper bound only grow with k
        seed = {"blocks": [dict(blocks[0], falls=k, episodes=n)], "gaits": {}, "steady_vx": 0.0}
        if not falls_lower(pool(mine + [seed]), peer):
            break
        most = k
    return most, n


def speed_to_keep(mine: list[dict], peer: dict) -> tuple[float, float]:
    """(lo, hi): the steady speeds one more seed (with as many episodes as a measured seed)
    may have for the pool of `mine` and it to pass the rule's speed test against the pooled
    `peer` (the pool averages speed over episodes, so the range is exact; hi < lo where no
    speed does)."""
    n = sum(b["episodes"] for b in mine[0]["blocks"])
    counts = [sum(b["episodes"] for b in x["blocks"]) for x in mine]
    total = sum(c * x["steady_vx"] for c, x in zip(counts, mine))
    bound = [(f * peer["steady_vx"] * (sum(counts) + n) - total) / n
             for f in (1 - SPEED_TOLERANCE, 1 + SPEED_TOLERANCE)]
    return max(bound[0], 0.0), bound[1]


def screening(results: dict, case: str, candidate: str,
              setting: dict[int, tuple[str, str, dict]] | None = None) -> tuple[bool | None, str]:
    """A candidate's screening on SCREEN_SEEDS seeds against its case's setting on as many:
    (kept; None while a seed of either is not measured, why). `setting`: the case's
    `setting_seeds`, where the caller has them."""
    mine = _seeds(results, [policy_name(candidate, s, case) for s in range(SCREEN_SEEDS)])
    setting = setting_seeds(results, case) if setting is None else setting
    peers = {s: m for s, (*_, m) in setting.items() if s < SCREEN_SEEDS}
    peer = pool(list(peers.values())) if len(peers) == SCREEN_SEEDS else None  # pooled once
    if mine and len(peers) == SCREEN_SEEDS and len(mine) < SCREEN_SEEDS:
        # Settled before its other seeds where even fall-free ones (as many episodes as a
        # measured seed) cannot pool its falls below the peers' beyond the intervals: the
        # rule's first test, whatever the missing seeds give.
        blocks = next(iter(mine.values()))["blocks"]
        best = pool(list(mine.values()) + [
            {"blocks": [dict(b, falls=0) for b in blocks], "gaits": {}, "steady_vx": 0.0}
        ] * (SCREEN_SEEDS - len(mine)))
        if not falls_lower(best, peer):
            rate, _, hi, _ = pooled(best)
            return False, (f"falls not lower beyond their intervals whatever its other seed "
                           f"gives ({len(mine)} of {SCREEN_SEEDS} seeds; fall-free, it would "
                           f"pool to {100 * rate:.1f} %, upper bound {100 * hi:.1f} %)")
    if len(mine) < SCREEN_SEEDS or len(peers) < SCREEN_SEEDS:
        why = (f"open ({len(mine)} of {SCREEN_SEEDS} seeds; the setting's peers: "
               f"{len(peers)} of {SCREEN_SEEDS})")
        if mine and len(peers) == SCREEN_SEEDS and SCREEN_SEEDS - len(mine) == 1:
            most, n = falls_to_keep(list(mine.values()), peer)
            why += f"; its falls pass only if its other seed falls in ≤ {most} of {n} episodes"
            lo, hi = speed_to_keep(list(mine.values()), peer)
            why += (f", its speed only if that seed's steady speed is {lo:.2f}–{hi:.2f} m/s"
                    if lo <= hi else ", and no steady speed of that seed passes its speed test")
        return None, why
    return kept(pool(list(mine.values())), peer)


def table(results: dict) -> str:
    """The block: the screening (each case's peers and candidates, a row per seed), each case's
    own setting over its seeds trained mended, and the goal line."""
    rows = ["| candidate | policy | pooled falls (95 % CI), blocks agree | main gait | steady "
            "m/s | 60-s episodes without a fall | sim-to-sim: worst falls | cost: steps, wall "
            "time; gait at 2.4 M | screening (seeds 0–1 pooled) |",
            "|---|---|---|---|---|---|---|---|---|"]
    recipes, screened = [], {}
    by_case = {case: setting_seeds(results, case) for case in SETTINGS}
    for case, (label, _) in SETTINGS.items():
        prefix = "" if case == "ferl_varied" else "ferl_fixed "
        peers = by_case[case]
        for s in range(SCREEN_SEEDS):
            if s in peers:
                shown, key, m = peers[s]
                rows.append(f"| {prefix}peer: {label}, seed {s} | {shown} | " +
                            " | ".join(_cells(m)) + f" | {cost(key)} | — |")
        for c in CANDIDATES:
            if ONE_CASE.get(c, case) != case:
                continue
            names = candidate_names(c, case)
            seeds = _seeds(results, names)
            if case != "ferl_varied" and not seeds and c not in ONE_CASE:
                continue  # ferl_fixed's candidates appear once one is measured
            screened[case, c] = screening(results, case, c, peers)
            if not seeds:
                # a combination is trained only once each of its parts is kept
                dropped = [part for part in (c.split("+") if "+" in c else [])
                           if screened.get((case, part), (None,))[0] is False]
                status = f"not trained: {', '.join(dropped)} not kept" if dropped else "open"
                rows.append(f"| {prefix}{c}: {CANDIDATES[c]} | {names[0]} | not measured | | | | | "
                            f"{cost(names[0])} | {status} |")
            for s, m in sorted(seeds.items()):
                why = screened[case, c][1] if s == min(seeds) else "(pooled above)"
                rows.append(f"| {prefix}{c}: {CANDIDATES[c]} | {names[s]} | " +
                            " | ".join(_cells(m)) + f" | {cost(names[s])} | {why} |")
            long = {s: m for s, m in seeds.items() if "long" in m}
            if screened[case, c][0] is False:
                recipes.append(f"{prefix}{c}: not kept in screening, no more seeds")
            elif long:
                recipes.append(f"{prefix}{c}: {recipe_verdict(long)}")
    settings = ["", "Each case's own setting as a recipe, over its seeds trained in the mended "
                "physics (the 60-s and sim-to-sim parts run where the falls from rest meet the "
                "goal):", "", "| setting | policy | pooled falls (95 % CI), blocks agree | "
                "main gait | steady m/s | 60-s episodes without a fall | sim-to-sim: worst "
                "falls | this seed against the goal |", "|---|---|---|---|---|---|---|---|"]
    before = checkout_script("analysis/evaluation_table.py").replaced_results()
    for case, (label, _) in SETTINGS.items():
        seeds = by_case[case]
        for s, (shown, _, m) in sorted(seeds.items()):
            settings.append(f"| {case} {label} | {shown} | " +
                            " | ".join(_cells(m)) + f" | {meets_goal(m)[1]} |")
        for s in sorted(seeds):  # the same seed's file from before the mend, where replaced
            name = setting_name(case, s)
            for r in before.get(name, {}).values():
                old = r["caches"].get("fall_blocks.json", {}).get(name)
                if old and "blocks" in old:
                    rate, lo, hi, p = pooled(old)
                    settings.append(
                        f"| {case} {label}, trained before the mend | {name} (the file "
                        f"replaced at {r['commit'][:7]}) | {100 * rate:.1f} % ({100 * lo:.1f}–"
                        f"{100 * hi:.1f}), {'yes' if p >= 0.05 else 'no'} | | | | | "
                        "no evidence for the recipe (the drifting quaternion) |")
        if seeds:
            recipes.append(f"{case} {label}: "
                           f"{recipe_verdict({s: m for s, (*_, m) in seeds.items()})}")
    if len(settings) == 5:
        settings.append("| — | no seed trained mended measured yet | | | | | | |")
    rows += settings
    rows += ["", "The goal (3 seeds, pooled ≤ 2 % with upper bound ≤ 5 %, 60-s episodes, "
             "sim-to-sim): " + ("; ".join(recipes) if recipes else "no recipe has its 3 seeds "
                                "measured yet") + "."]
    return "\n".join(rows)


def figure_rows(results: dict) -> list[tuple[str, str, dict, bool | str | None]]:
    """The figure's rows, top to bottom: (case, label, measurement, status) for each case's
    own setting's seeds trained mended (status "peer") and each measured candidate seed
    (status: its screening's kept, None while open)."""
    rows = []
    for case in SETTINGS:
        peers = setting_seeds(results, case)
        for s, (*_, m) in sorted(peers.items()):
            rows.append((case, f"{SETTINGS[case][0].split(',')[0]} s{s}", m, "peer"))
        for c in CANDIDATES:
            seeds = _seeds(results, candidate_names(c, case))
            kept_ = screening(results, case, c, peers)[0] if seeds else None
            rows += [(case, f"{c}: {CANDIDATES[c]} s{s}", m, kept_)
                     for s, m in sorted(seeds.items())]
    return rows


def figure(results: dict, path: Path) -> list[str]:
    """docs/figures/robust.png: per measured seed, its pooled falls from rest (95 % interval),
    its 60-s episodes without a fall and its worst sim-to-sim falls, each beside the goal's
    line; coloured by the screening. Returns the row labels."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    from ferl_drake.figures import save_figure

    rows = figure_rows(results)
    colour = {"peer": "0.25", None: "tab:blue", True: "tab:green", False: "tab:red"}
    fig, axes = plt.subplots(1, 3, figsize=(12, 0.32 * len(rows) + 2.0), sharey=True,
                             gridspec_kw={"width_ratios": [2, 1, 1]})
    y = list(range(len(rows)))[::-1]
    for yi, (case, label, m, kept_) in zip(y, rows):
        rate, lo, hi, _ = pooled(m)
        axes[0].errorbar([100 * rate], [yi], xerr=[[100 * (rate - lo)], [100 * (hi - rate)]],
                         fmt="o" if max(m["gaits"], key=m["gaits"].get) == "run" else "s",
                         color=colour[kept_], capsize=2, ms=5)
        bars = [(axes[1], 100 * (1 - m["long"]["falls"] / m["long"]["episodes"]))
                if m.get("long") else None,
                (axes[2], 100 * max(m["variants"].values())) if m.get("variants") else None]
        for ax, v in filter(None, bars):  # its value beside it: a bar of 0 shows nothing
            ax.barh(yi, v, color=colour[kept_], height=0.6)
            ax.text(min(v, 88) + 1.5, yi, f"{v:.0f}", va="center", fontsize=7)
    for x in (100 * GOAL_RATE, 100 * GOAL_UPPER):
        axes[0].axvline(x, color="k", lw=0.8, ls="--" if x > 100 * GOAL_RATE else "-")
    axes[1].axvline(100 * GOAL_LONG, color="k", lw=0.8)
    axes[2].axvline(100 * GOAL_VARIANT, color="k", lw=0.8)
    axes[0].set_xscale("symlog", linthresh=1.0)
    axes[0].set_xlim(0, 100)
    ticks = [0, 1, 2, 5, 10, 20, 50, 100]
    axes[0].set_xticks(ticks, [str(t) for t in ticks])
    axes[0].set_xlabel("falls from rest, 300 × 10 s (%)\ngoal ≤ 2 (line), upper bound ≤ 5 (dashes)")
    axes[1].set_xlabel("60-s episodes without a fall (%)\ngoal ≥ 95")
    axes[2].set_xlabel("worst sim-to-sim falls (%)\ngoal ≤ 10")
    axes[1].set_xlim(0, 100)
    axes[2].set_xlim(0, 100)
    axes[0].set_yticks(y, [f"{'fixed ' if case == 'ferl_fixed' else ''}{label}"
                           for case, label, *_ in rows])
    for i in range(1, len(rows)):  # a line between the cases
        if rows[i][0] != rows[i - 1][0]:
            for ax in axes:
                ax.axhline(y[i] + 0.5, color="0.7", lw=0.8)
    handles = [Line2D([], [], color=colour[k], marker="o", ls="", label=t) for k, t in
               (("peer", "a case's own setting"), (True, "candidate kept"),
                (False, "candidate not kept"), (None, "candidate open"))]
    handles += [Line2D([], [], color="0.25", marker=mk, ls="", mfc="none", label=t)
                for mk, t in (("o", "main gait run"), ("s", "another main gait"))]
    fig.legend(handles=handles, loc="lower center", ncol=6, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    save_figure(fig, path, dpi=90)
    return [label for _, label, *_ in rows]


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
    ap.add_argument("--workers", type=int, default=1, help="processes each evaluation's "
                    "episodes are shared among (default 1; the figures are the same)")
    ap.add_argument("--policy", nargs="+", default=[], metavar="PATH",
                    help="also measure these policy files, not shipped yet (a setting's seed "
                         "waiting for its others): cached by path with their SHA-256, so the "
                         "results follow the file when analysis/ship_run.py ships it")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.manifest import current

    shipped = {e.name for e in current(milestone="8M")}
    wanted = [(n, True) for case in SETTINGS for c in CANDIDATES
              for n in candidate_names(c, case) if n in shipped]
    wanted += [(n, False) for case in SETTINGS for s in NAMED_SEEDS
               if (n := setting_name(case, s)) in shipped]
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
            def save(part, name=name, mended=mended):  # each piece: a cut-off judge resumes
                results[name] = _stamped(name, part, mended)
                atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")

            if "blocks" not in have:  # saved first: the long parts may outlast a session
                have = results[name] = _stamped(name, measure(name, have, full,
                                                              blocks_only=True, save=save,
                                                              workers=args.workers), mended)
                atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")
            results[name] = measure(name, have, full, save=save, workers=args.workers)
            print(name, results[name], flush=True)
        stamped = _stamped(name, results[name], mended)
        changed = changed or stamped != results[name]
        results[name] = stamped
        if changed:
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")  # resumable
    block = table(results)
    for doc in DOCS:
        write_doc_blocks(doc, {"robust": block})
    figure(results, FIGURE)
    print(block)


if __name__ == "__main__":
    main()
