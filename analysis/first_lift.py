"""Whose is a runner's rock, the start's or the policy's? Each runner of docs/falls.md's block
started with its right lift first → docs/falls.md.

    python analysis/first_lift.py [--only GLOB]

Every episode of training and evaluation begins with the left lift, the one asymmetry of the
robot, feedforward and start (tests/test_symmetry.py). A gait that rocks its torso once per
stride (the falls block's last column) could be one of two mirror-image gaits that the start
picks, or a policy's own. Each runner (every ferl_varied policy of the falls block, in the plant
its file names) runs the falls block's 50 evaluation episodes (seeds 10,000+, the same noisy
crouch) with the env's reset option ``first_lift: "right"``: if the rock is the start's, the
lift that leans forward changes side; if it is the policy's, it stays. The left-first columns
are the falls block's own (docs/figures/falls.json, the same episodes). Cached per policy in
docs/figures/first_lift.json; the block ``first-lift``.
"""

from __future__ import annotations

import json
from pathlib import Path

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "first_lift.json"
EPISODES = 50  # the falls block's


def _falls():
    return checkout_script("analysis/falls.py")


def runners() -> list[str]:
    """The runners of the falls block (its cache), by name."""
    from ferl_drake.resources import parse_policy_name

    cache = _falls().CACHE
    cached = json.loads(cache.read_text()) if cache.is_file() else {}
    return sorted(n for n, r in cached.items()
                  if parse_policy_name(n)["case"] == "ferl_varied" and r["episodes"] == EPISODES)


def measure(name: str) -> dict:
    """The right-first episodes: falls, when each fell (s into the episode) and the lean over
    each side's lift."""
    from ferl_drake.env import CONTROL_PERIOD
    from ferl_drake.gait.falls import lift_lean

    series = _falls().rollouts(name, EPISODES, reset_options={"first_lift": "right"})
    times = [len(r) * CONTROL_PERIOD for r, fell in series if fell]
    return {"episodes": len(series), "falls": len(times), "fall_times": times,
            "lifts": lift_lean(series, CONTROL_PERIOD)}


def forward_lift(lifts: dict) -> str | None:
    """The lift over which the torso leans forward more; None without a whole lift of each
    side to read (every episode fell before)."""
    if not (lifts["left"][2] and lifts["right"][2]):
        return None
    return "right" if lifts["right"][0] > lifts["left"][0] else "left"


def table(results: dict, falls: dict | None = None) -> str:
    """The block: each runner's two starts side by side (`falls`: the falls block's cache,
    whose episodes are the left-first ones)."""
    if falls is None:
        cache = _falls().CACHE
        falls = json.loads(cache.read_text()) if cache.is_file() else {}
    start = _falls().START
    lines = ["| runner | left lift first (the usual start): falls, lean over a left / right "
             f"lift (°) | right lift first: falls, lean over a left / right lift (°) | right "
             f"lift first: falls in the first {start:g} s | the lift that leans forward |",
             "|---|---|---|---|---|"]

    def cells(r, falls_n):
        if forward_lift(r["lifts"]) is None:
            return f"{falls_n} of {r['episodes']}, no whole lifts to read"
        return (f"{falls_n} of {r['episodes']}, " + " / ".join(
            f"{m:+.1f} ± {se:.1f}" for m, se, _ in (r["lifts"]["left"], r["lifts"]["right"])))

    for name, r in sorted(results.items()):
        if name not in falls:
            continue
        usual = falls[name]
        a, b = forward_lift(usual["lifts"]), forward_lift(r["lifts"])
        whose = ("— (nothing to compare)" if a is None or b is None else
                 f"{a} either way: the policy's" if a == b else f"{a}, then {b}: the start's")
        early = sum(t <= start for t in r["fall_times"])
        lines.append(f"| {name} | {cells(usual, len(usual['falls']))} | "
                     f"{cells(r, r['falls'])} | {early} of {r['falls']} | {whose} |")
    return "\n".join(lines)


def main():
    from ferl_drake.figures import measure_block, only_arguments

    args = only_arguments(__doc__, "runners")

    print(measure_block(CACHE, runners(), measure, table, ROOT / "docs" / "falls.md",
                        "first-lift", only=args.only, valid=lambda r: "fall_times" in r))


if __name__ == "__main__":
    main()
