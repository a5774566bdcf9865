"""The bring-your-own-robot study: the example's small biped trained on 3 seeds, its block in
docs/robots.md.

    python analysis/byo_robot.py --run      # trains and evaluates (~30 min on 2 cores)
    python analysis/byo_robot.py            # only rewrites the block from the JSON

--run calls examples/bring_your_own_robot.py (300,000 steps, seeds 0 1 2, 50 episodes of
10 s each on seeds from 10,000, the feedforward alone as the peer) and keeps its result as
docs/figures/byo_robot.json; the block judges the criteria docs/robots.md wrote before the run.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "byo_robot.json"
DOC = ROOT / "docs" / "robots.md"
FORWARD = 0.05  # m/s: criterion (b)


def _example():
    return checkout_script("examples/bring_your_own_robot.py")


def _row(label: str, r: dict) -> str:
    lo, hi = r["falls_ci"]
    n = r["episodes"]
    gaits = ", ".join(f"{g} {k}" for g, k in sorted(r["gaits"].items(), key=lambda x: -x[1]))
    return (f"| {label} | {r['falls']}/{n} ({100 * r['falls'] / n:.0f} %, "
            f"{100 * lo:.0f}–{100 * hi:.0f} %) | {r['mean_vx']:.2f} | {gaits} |")


def table(result: dict) -> str:
    peer = result["feedforward_alone"]
    rows = ["| policy | falls (95 % CI) | mean v_x (m/s) | gaits (episodes) |",
            "|---|---|---|---|", _row("feedforward alone", peer)]
    ok = []
    for seed, r in result["trained"].items():
        rows.append(_row(f"{result['case']} seed {seed}, {result['steps']:,} steps", r))
        ok.append((r["falls"] < peer["falls"], r["mean_vx"] > FORWARD))
    a, b = all(x for x, _ in ok), all(y for _, y in ok)
    verdict = ("holds" if a and b and len(ok) >= 3 else
               "open (fewer than 3 seeds)" if len(ok) < 3 else "does not hold")
    rows += ["", f"{result['trained'] and len(ok)} seeds, {peer['episodes']} episodes of "
             f"{peer['seconds']:.0f} s each. (a) fewer falls than the feedforward alone: "
             f"{sum(x for x, _ in ok)}/{len(ok)} seeds; (b) mean v_x > {FORWARD} m/s: "
             f"{sum(y for _, y in ok)}/{len(ok)} seeds. Claim \"FERL learns on a robot it was "
             f"not written for\": **{verdict}**."]
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true")
    ap.add_argument("--steps", type=int, default=300_000)
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "byo")
    args = ap.parse_args()
    if args.run:
        _example().main(["--out", str(args.out), "--steps", str(args.steps), "--seeds", "0",
                         "1", "2", "--episodes", "50", "--seconds", "10"])
        CACHE.parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(args.out / "result.json", CACHE)
    from ferl_drake.figures import write_doc_blocks

    write_doc_blocks(DOC, {"byo-robot": table(json.loads(CACHE.read_text()))})
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
