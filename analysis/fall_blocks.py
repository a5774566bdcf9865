"""Falls over disjoint blocks of evaluation seeds, with a test of their agreement.

    python analysis/fall_blocks.py [--only GLOB] [--processes 1]

Each current 8 M policy of the three cases (the manifest's) runs BLOCKS × 100 deterministic
10-s episodes from rest, the blocks on disjoint seeds (10,000–10,099, 20,000–20,099,
30,000–30,099; the protocol's 50 are the first half of the first). Per block: falls with the
Wilson 95 % interval; pooled over the blocks: the rate and its interval; agreement: Pearson's
χ² test of homogeneity of the blocks × (fell, stood) table (df = blocks − 1), its p-value
(p < 0.05: the blocks disagree beyond chance). A policy whose pooled rate meets the robust
goal (≤ 2 %, upper bound ≤ 5 %) also runs the goal's 100 sixty-second episodes (seeds
40,000+). Cached in docs/figures/fall_blocks.json (blocks analysis/robust.py has run for the
same policy are taken from its cache, not run twice); the block ``fall-blocks`` in
docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import math
from pathlib import Path

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "fall_blocks.json"
DOC = ROOT / "docs" / "evaluation.md"
BLOCKS = (10_000, 20_000, 30_000)
EPISODES = 100
# The robust goal's second part (docs/evaluation.md#the-robust-setting…), run for a policy
# whose pooled rate meets the first: 100 sixty-second episodes on seeds 40,000+.
LONG_SEED, LONG_EPISODES, LONG_SECONDS = 40_000, 100, 60.0
LONG_CHUNK = 25  # episodes a saved part of the 60-s run (a G policy's takes ~10 min here)


def chi2_sf(x: float, df: int) -> float:
    """P(χ²_df ≥ x): the regularized upper incomplete gamma Q(df/2, x/2) (series and
    continued fraction, Numerical Recipes §6.2)."""
    a, z = df / 2.0, x / 2.0
    if z <= 0:
        return 1.0
    if z < a + 1:  # series for P, Q = 1 − P
        term = total = 1.0 / a
        n = a
        for _ in range(1000):
            n += 1
            term *= z / n
            total += term
            if abs(term) < abs(total) * 1e-15:
                break
        return max(0.0, 1.0 - total * math.exp(-z + a * math.log(z) - math.lgamma(a)))
    b, c, d = z + 1 - a, 1e300, 1 / (z + 1 - a)  # Lentz's continued fraction for Q
    h = d
    for i in range(1, 1000):
        an = -i * (i - a)
        b += 2
        d = an * d + b
        d = 1e-300 if abs(d) < 1e-300 else d
        c = b + an / c
        c = 1e-300 if abs(c) < 1e-300 else c
        d = 1 / d
        delta = d * c
        h *= delta
        if abs(delta - 1) < 1e-15:
            break
    return math.exp(-z + a * math.log(z) - math.lgamma(a)) * h


def homogeneity(falls: list[int], n: list[int]) -> tuple[float, int, float]:
    """Pearson's χ² of a blocks × (fell, stood) table: (χ², df, p). All or no falls: (0, df,
    1): nothing to disagree on."""
    total, N = sum(falls), sum(n)
    df = len(falls) - 1
    if total in (0, N):
        return 0.0, df, 1.0
    chi2 = 0.0
    for k, m in zip(falls, n):
        for observed, share in ((k, total / N), (m - k, 1 - total / N)):
            expected = m * share
            chi2 += (observed - expected) ** 2 / expected
    return chi2, df, chi2_sf(chi2, df)


def policies() -> list[str]:
    from ferl_drake.manifest import current

    return sorted(e.name for e in current(milestone="8M")
                  if e.group in ("v2", "v2 ds0") and not e.name.startswith("ferl_fixed_v2_ds0"))


def policy_file(name: str) -> Path:
    """A shipped policy by its manifest name, or a policy file by its path (a run not shipped
    yet, e.g. a carried one)."""
    from ferl_drake.resources import shipped_policy

    path = ROOT / name  # a relative path is the checkout's (an absolute one stays itself)
    return path if name.endswith(".pt") and path.is_file() else shipped_policy(name)


def run(name: str, done: list[dict] | None = None, save=None, workers: int = 1) -> dict:
    """The policy's BLOCKS × EPISODES ten-second episodes: per block its falls, gait shares
    and steady speed. `done`: blocks already run (kept, not run again); `save(blocks)` after
    each block, so a judge cut off loses at most one; `workers`: processes per evaluation."""
    from ferl_drake.evaluation.evaluate import evaluate

    blocks = [b for b in done or [] if b.get("seed") in BLOCKS]
    for seed in BLOCKS:
        if any(b["seed"] == seed for b in blocks):
            continue
        ev = evaluate(policy_file(name), EPISODES, seed, workers=workers)
        blocks.append({"seed": seed, "episodes": ev.episodes,
                       "falls": int(round(ev.fall_rate * ev.episodes)),
                       "sim_errors": ev.sim_errors, "gaits": ev.gait_share,
                       "steady_vx": ev.steady_vx})
        if save is not None:
            save(list(blocks))
    return {"blocks": sorted(blocks, key=lambda b: BLOCKS.index(b["seed"]))}


def reusable(measured: dict | None) -> dict | None:
    """The blocks (and 60-s episodes) of analysis/robust.py's measurement of the same policy,
    where they are these blocks (the same seeds, gait shares kept): not run twice."""
    blocks = (measured or {}).get("blocks")
    if not blocks or [b.get("seed") for b in blocks] != list(BLOCKS) or not all(
            "gaits" in b and b.get("episodes") == EPISODES for b in blocks):
        return None
    return {k: measured[k] for k in ("blocks", "long") if k in measured}


def run_long(name: str, done: list[dict] | None = None, save=None, workers: int = 1) -> dict:
    """The goal's LONG_EPISODES sixty-second episodes, in chunks of LONG_CHUNK (`done`: the
    chunks already run; `save(chunks)` after each). Episodes carry nothing between them, so
    the chunks are the one run's episodes."""
    import collections

    from ferl_drake.evaluation.evaluate import evaluate

    chunks = [c for c in done or [] if c.get("seconds") == LONG_SECONDS]
    for seed in range(LONG_SEED, LONG_SEED + LONG_EPISODES, LONG_CHUNK):
        if any(c["seed"] == seed for c in chunks):
            continue
        n = min(LONG_CHUNK, LONG_SEED + LONG_EPISODES - seed)
        ev = evaluate(policy_file(name), n, seed, seconds=LONG_SECONDS, workers=workers)
        chunks.append({"seed": seed, "episodes": ev.episodes, "seconds": LONG_SECONDS,
                       "falls": int(round(ev.fall_rate * ev.episodes)),
                       "gaits": ev.gait_share, "fall_times": list(ev.fall_times)})
        if save is not None:
            save(list(chunks))
    chunks.sort(key=lambda c: c["seed"])
    gaits = collections.Counter()
    for c in chunks:
        for g, share in c["gaits"].items():
            gaits[g] += share * c["episodes"]
    return {"seed": LONG_SEED, "episodes": sum(c["episodes"] for c in chunks),
            "seconds": LONG_SECONDS, "falls": sum(c["falls"] for c in chunks),
            "main_gait": max(gaits, key=gaits.get) if gaits else "none",
            # s into each falling episode: when they fall
            "fall_times": [t for c in chunks for t in c["fall_times"]]}


def meets_rate_goal(r: dict) -> bool:
    from ferl_drake.evaluation.evaluate import wilson

    k = sum(b["falls"] for b in r["blocks"])
    n = sum(b["episodes"] for b in r["blocks"])
    return k / n <= 0.02 and wilson(k, n)[1] <= 0.05


def table(results: dict) -> str:
    from ferl_drake.evaluation.evaluate import wilson

    head = " | ".join(f"seeds {b:,}–{b + EPISODES - 1:,}" for b in BLOCKS)
    rows = [f"| policy | {head} | pooled | χ² (df), p | blocks agree |",
            "|---|" + "---|" * len(BLOCKS) + "---|---|---|"]
    disagree, pooled = [], {}
    for name, r in sorted(results.items()):
        cells = []
        for b in r["blocks"]:
            lo, hi = wilson(b["falls"], b["episodes"])
            cells.append(f"{100 * b['falls'] / b['episodes']:.0f} % ({100 * lo:.0f}–"
                         f"{100 * hi:.0f})")
        k = sum(b["falls"] for b in r["blocks"])
        n = sum(b["episodes"] for b in r["blocks"])
        lo, hi = wilson(k, n)
        chi2, df, p = homogeneity([b["falls"] for b in r["blocks"]],
                                  [b["episodes"] for b in r["blocks"]])
        rows.append(f"| {name} | {' | '.join(cells)} | {100 * k / n:.1f} % ({100 * lo:.1f}–"
                    f"{100 * hi:.1f}) | {chi2:.2f} ({df}), p = {p:.2f} | "
                    f"{'yes' if p >= 0.05 else '**no**'} |")
        pooled[name] = (k / n, hi)
        if p < 0.05:
            disagree.append(name)
    best = min(pooled, key=lambda x: pooled[x][1])
    goal = [x for x, (rate, hi) in pooled.items() if rate <= 0.02 and hi <= 0.05]
    rows += ["", f"{len(results) - len(disagree)} of {len(results)} policies have blocks that "
             f"agree" + (f"; {', '.join(disagree)} differ beyond chance (their pooled rate is "
                         f"the figure to quote)" if disagree else "") + ". The robust goal "
             "(≤ 2 %, upper bound ≤ 5 %, pooled): " + (", ".join(goal) if goal else
             f"met by none; the nearest, {best}, pools to {100 * pooled[best][0]:.1f} % "
             f"(upper bound {100 * pooled[best][1]:.1f} %)") + "."]
    for name in goal:
        long = results[name].get("long")
        if long is not None:
            rows.append(f"{name} over {long['episodes']} episodes of {long['seconds']:g} s "
                        f"(seeds {long['seed']:,}+): {long['episodes'] - long['falls']} without "
                        f"a fall (goal ≥ 95), main gait {long['main_gait']}.")
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="glob of policy names to (re)run; default: those not cached")
    ap.add_argument("--table-only", action="store_true", help="run nothing: the block from the "
                                                              "cache")
    args = ap.parse_args()
    cached = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    names = policies()
    results = {n: cached[n] for n in names if n in cached}
    todo = [] if args.table_only else [n for n in names if (
        fnmatch.fnmatch(n, args.only) if args.only else n not in results)]
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks

    robust = ROOT / "docs" / "figures" / "robust.json"  # analysis/robust.py runs these too
    robust = json.loads(robust.read_text()) if robust.is_file() else {}
    for name in todo:
        same = None if args.only else reusable(robust.get(name))
        results[name] = same if same is not None else run(name)
        print(name, results[name], flush=True)
        atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")  # resumable
        write_doc_blocks(DOC, {"fall-blocks": table(results)})  # the block follows the cache
    for name in [] if args.table_only else sorted(results):
        if meets_rate_goal(results[name]) and "long" not in results[name]:
            results[name]["long"] = run_long(name)
            print(name, results[name]["long"], flush=True)
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")
    if results:
        write_doc_blocks(DOC, {"fall-blocks": table(results)})
        print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
