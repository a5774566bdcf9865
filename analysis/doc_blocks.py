"""Every regenerated block of README.md and docs/, made from the analysis caches alone.

    python analysis/doc_blocks.py [--check]

Each analysis script writes its blocks when it runs. When a cache changes otherwise — e.g.
analysis/ship_run.py moving a replaced policy's results to docs/figures/replaced.json — this
rewrites every block from the caches without running anything (the figures wait for their
scripts). `--check` writes nothing and names the stale blocks (exit 1). tests/test_docs.py
asserts the same registry, so a block has one definition of "up to date".
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]


def script(name: str):
    """An analysis script as a module."""
    return checkout_script(f"analysis/{name}.py")


def _cache(m) -> dict | None:
    return json.loads(m.CACHE.read_text()) if m.CACHE.is_file() else None


def expected() -> dict[str, dict[str, str]]:
    """Doc (relative to the checkout) -> block key -> the body its script makes of its cache;
    a script without a cache yet makes none."""
    out: dict[str, dict[str, str]] = {}

    def put(doc: str, blocks: dict[str, str]) -> None:
        out.setdefault(doc, {}).update(blocks)

    ev = script("evaluation_table").cached_blocks()
    put("docs/evaluation.md", {k: ev[k] for k in ("evaluation-table", "verdicts", "over-seeds",
                                                  "sim-to-sim", "mend", "ablation")})
    put("docs/results.md", {k: ev[k] for k in ("verdicts", "over-seeds", "sim-to-sim",
                                               "ablation")})
    put("README.md", {"readme-verdicts": ev["readme-verdicts"]})
    m = script("gait_dynamics")
    if (c := _cache(m)) is not None:
        put("docs/gait.md", {"gait-dynamics": m.table(c, m.gaits_to_analyse()),
                             "chaos-and-falls": m.chaos_and_falls(c)})
    m = script("stride_stability")
    if (c := _cache(m)) is not None:
        put("docs/gait.md", {"stride-stability": m.block(c)})
    for name, doc, key in (("contact_threshold", "docs/evaluation.md", "contact-threshold"),
                           ("swing_scuffs", "docs/evaluation.md", "swing-scuffs"),
                           ("fall_blocks", "docs/evaluation.md", "fall-blocks"),
                           ("hop_or_skip", "docs/evaluation.md", "hop-or-skip"),
                           ("quadruped", "docs/evaluation.md", "quadruped"),
                           ("quadruped", "docs/results.md", "quadruped"),
                           ("quadruped_dynamics", "docs/gait.md", "quadruped-dynamics"),
                           ("quadruped_dynamics", "docs/results.md", "quadruped-dynamics"),
                           ("byo_robot", "docs/robots.md", "byo-robot"),
                           ("plant_step", "docs/falls.md", "plant-step"),
                           ("friction", "docs/falls.md", "friction"),
                           ("mirror_check", "docs/falls.md", "mirror-check"),
                           ("policy_sensitivity", "docs/falls.md", "policy-sensitivity"),
                           ("first_lift", "docs/falls.md", "first-lift"),
                           ("speed_cap", "docs/evaluation.md", "speed-cap"),
                           ("action_noise", "docs/falls.md", "action-noise"),
                           ("action_bounds", "docs/falls.md", "action-bounds"),
                           ("adam_regime", "docs/training.md", "adam-regime")):
        m = script(name)
        if (c := _cache(m)) is not None:
            put(doc, {key: m.table(c)})
    put("docs/evaluation.md", {"robust-queue": script("robust_queue").table()})
    m = script("seed_spread")  # its block reads the robust judge's cache too
    if (c := _cache(m)) is not None:
        put("docs/evaluation.md", {"seed-spread": m.table(c)})
    m = script("falls")
    if (c := _cache(m)) is not None:
        put("docs/falls.md", {"falls": m.table(dict(sorted(c.items()))),
                              "rock-and-falls": m.rock_and_falls(dict(sorted(c.items())))})
    put("docs/falls.md", {"over-a-minute": m.over_a_minute(_cache(script("robust")) or {})})
    m = script("humanlike")
    if (c := _cache(m)) is not None:
        put("docs/humanlike.md", m.blocks(c))
    m = script("checkpoint_spread")  # its runs come from now on: the block waits for them
    put("docs/falls.md", {"checkpoint-spread": m.table(_cache(m) or {})})
    m = script("robust")
    robust = m.table(_cache(m) or {})
    for doc in m.DOCS:
        put(str(doc.relative_to(m.ROOT)), {"robust": robust})
    m = script("results")
    if (c := _cache(m)) is not None:
        put("docs/results.md", {"results": m.table(c)})
    m = script("training_runs")
    put("docs/results.md", {"training-runs": m.table(m.runs())})
    return out


def blocks_in(path: Path) -> dict[str, str]:
    """The bodies between a doc's ``<!-- KEY:begin -->`` and ``<!-- KEY:end -->`` markers."""
    text = path.read_text()
    return {m.group(1): m.group(2).strip("\n")
            for m in re.finditer(r"<!-- ([\w-]+):begin -->\n(.*?)<!-- \1:end -->", text, re.S)}


def stale(want: dict[str, dict[str, str]] | None = None) -> list[tuple[str, str]]:
    """(doc, key) of every block whose text differs from what its cache gives."""
    want = expected() if want is None else want
    out = []
    for doc, blocks in want.items():
        have = blocks_in(ROOT / doc)
        out += [(doc, k) for k, body in blocks.items()
                if have.get(k, "").strip() != body.strip()]
    return out


# Docs whose blocks other scripts write from their own runs (no cache to rebuild them from):
# the benchmarks and the stance-bounce study.
OTHER_WRITERS = {"docs/PERFORMANCE.md": "bench/*.py",
                 "docs/stance_bounce.md": "analysis/stance_bounce.py"}


def unregistered(want: dict[str, dict[str, str]] | None = None) -> list[tuple[str, str]]:
    """(doc, key) of every block in README.md and docs/ that no script rewrites: neither in
    the registry nor in a doc of OTHER_WRITERS (e.g. a block written into the wrong doc,
    which would go stale unseen)."""
    want = expected() if want is None else want
    out = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]:
        doc = str(path.relative_to(ROOT))
        if doc not in OTHER_WRITERS:
            out += [(doc, k) for k in blocks_in(path) if k not in want.get(doc, {})]
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; list stale blocks")
    args = ap.parse_args()
    want = expected()
    old = stale(want)
    if args.check:
        for doc, key in old:
            print(f"{doc}: block {key} is stale")
        orphans = unregistered(want)
        for doc, key in orphans:
            print(f"{doc}: block {key} is written by no script")
        sys.exit(1 if old or orphans else 0)
    from ferl_drake.figures import write_doc_blocks

    for doc in sorted({d for d, _ in old}):
        write_doc_blocks(ROOT / doc, {k: want[doc][k] for d, k in old if d == doc})
    print(f"rewrote {len(old)} block(s)" + (": " + ", ".join(f"{d}#{k}" for d, k in old)
                                             if old else ""))


if __name__ == "__main__":
    main()
