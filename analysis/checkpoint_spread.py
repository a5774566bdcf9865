"""Falls between the last checkpoints of one run → docs/falls.md#falls-between-checkpoints….

    python analysis/checkpoint_spread.py [RUN_DIR ...] [--table-only]

A run's last three checkpoints (`LAST`, 20 updates apart), each exported as a policy file,
run `EPISODES` ten-second episodes from rest in their own plant on validation seeds from
`VALIDATION_SEED` (disjoint from training, from the protocol's blocks and from the one-minute
episodes); per run, Pearson's χ² test of the checkpoints' falls. The rule written before the
run (docs/falls.md) is `verdict`. Run folders do not outlast a session, so each run's results
are cached in docs/figures/checkpoint_spread.json by its folder's name, and the block
``checkpoint-spread`` in docs/falls.md is written from the cache.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

from ferl_drake.resources import checkout_script

ROOT = Path(__file__).parents[1]
CACHE = ROOT / "docs" / "figures" / "checkpoint_spread.json"
DOC = ROOT / "docs" / "falls.md"
VALIDATION_SEED, EPISODES, LAST = 50_000, 100, 3
# the rule: H is registered if at least DIFFER of the first FIRST runs measured differ
FIRST, DIFFER, ALPHA = 3, 2, 0.05


def last_checkpoints(run: Path, last: int = LAST) -> list[Path]:
    """The run's `last` checkpoint folders with the most steps, oldest first."""
    from ferl_drake.training.checkpoint import step_of

    ckpts = Path(run) / "checkpoints"
    folders = sorted((s, p) for p in ckpts.iterdir() if (s := step_of(p)) is not None) \
        if ckpts.is_dir() else []
    if len(folders) < last:
        raise SystemExit(f"{run}: needs {last} checkpoints in {ckpts}, has {len(folders)}")
    return [p for _, p in folders[-last:]]


def measure(checkpoint: Path, episodes: int = EPISODES, seed: int = VALIDATION_SEED,
            workers: int = 1) -> dict:
    """One checkpoint's validation episodes: falls, gaits, steady speed and its plant step."""
    from ferl_drake.evaluation.evaluate import evaluate
    from ferl_drake.training.export import export_checkpoint

    with tempfile.TemporaryDirectory() as tmp:
        pf = export_checkpoint(checkpoint, Path(tmp) / "policy.pt")
        ev = evaluate(pf, episodes, seed, workers=workers)
    return {"timesteps": int(pf.meta["timesteps"]), "episodes": ev.episodes, "seed": seed,
            "falls": int(round(ev.fall_rate * ev.episodes)), "sim_errors": ev.sim_errors,
            "gaits": ev.gait_share, "steady_vx": ev.steady_vx,
            "plant_step": ev.plant.get("time_step")}


def spread(checkpoints: list[dict]) -> tuple[float, int, float]:
    """χ² (df, p) of the checkpoints' falls (analysis/fall_blocks.py's homogeneity test)."""
    fb = checkout_script("analysis/fall_blocks.py")
    return fb.homogeneity([c["falls"] for c in checkpoints],
                          [c["episodes"] for c in checkpoints])


def verdict(results: dict) -> str:
    """The rule written before the run, over the first `FIRST` runs measured (in the order
    they were: `measured` numbers them)."""
    runs = [r for r in sorted(results.values(), key=lambda r: r["measured"])
            if len(r["checkpoints"]) == LAST][:FIRST]
    differ = sum(spread(r["checkpoints"])[2] < ALPHA for r in runs)
    if differ >= DIFFER:
        return (f"{differ} of the first {len(runs)} runs' checkpoints differ beyond chance: "
                "the rule registers candidate H (the policy chosen among the last three "
                "checkpoints by its validation falls)")
    if differ + (FIRST - len(runs)) < DIFFER:
        return (f"{differ} of the first {len(runs)} runs' checkpoints differ beyond chance: "
                "by the rule, selection among checkpoints is not pursued")
    return (f"open: {differ} of {len(runs)} runs measured differ beyond chance; decided at "
            f"{DIFFER} of the first {FIRST} (or when too few can)")


def table(results: dict) -> str:
    from ferl_drake.evaluation.evaluate import wilson

    rows = ["| run | checkpoint (steps) | falls from rest (Wilson 95 %) | main gait | steady "
            "speed | χ² (df), p | checkpoints differ |", "|---|---|---|---|---|---|---|"]
    for name, r in sorted(results.items(), key=lambda kv: kv[1]["measured"]):
        whole = len(r["checkpoints"]) == LAST
        chi2, df, p = spread(r["checkpoints"]) if whole else (0.0, 0, 1.0)
        for i, c in enumerate(r["checkpoints"]):
            lo, hi = wilson(c["falls"], c["episodes"])
            gait, share = max(c["gaits"].items(), key=lambda kv: kv[1]) if c["gaits"] \
                else ("—", 0.0)
            tail = " | " if i else (f"{chi2:.2f} ({df}), p = {p:.2f} | "
                                    f"{'**yes**' if p < ALPHA else 'no'}" if whole
                                    else f"measuring ({len(r['checkpoints'])} of {LAST}) | ")
            rows.append(f"| {name if i == 0 else ''} | {c['timesteps']:,} | "
                        f"{100 * c['falls'] / c['episodes']:.0f} % ({100 * lo:.0f}–"
                        f"{100 * hi:.0f}) | {gait} {100 * share:.0f} % | "
                        f"{c['steady_vx']:.2f} m/s | {tail} |")
    if not results:
        rows.append("| (no run measured yet) | | | | | | |")
    c = next((r["checkpoints"][0] for r in results.values()), None)
    where = (f"{c['episodes']} ten-second episodes from rest per checkpoint, validation "
             f"seeds {c['seed']:,}–{c['seed'] + c['episodes'] - 1:,}, each in its own plant"
             if c else "")
    return "\n".join(rows + ["", where, "", f"By the rule: {verdict(results)}."
                             if results else ""]).rstrip() + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path, help="run folders (runs/NAME)")
    ap.add_argument("--table-only", action="store_true")
    ap.add_argument("--workers", type=int, default=1, help="processes per checkpoint's "
                    "episodes (default 1; the figures are the same)")
    args = ap.parse_args()
    from ferl_drake import atomic
    from ferl_drake.figures import write_doc_blocks
    from ferl_drake.training.checkpoint import step_of

    todo = [] if args.table_only else [(run, last_checkpoints(run)) for run in args.runs]
    results = json.loads(CACHE.read_text()) if CACHE.is_file() else {}
    for run, folders in todo:  # every run's folders checked above, before anything runs
        name = run.resolve().name
        entry = results.setdefault(name, {"measured": len(results), "checkpoints": []})
        done = {c["timesteps"]: c for c in entry["checkpoints"]}
        steps = {step_of(f): f for f in folders}
        entry["checkpoints"] = [done[s] for s in steps if s in done]
        for s in (s for s in steps if s not in done):
            entry["checkpoints"].append(measure(steps[s], workers=args.workers))
            entry["checkpoints"].sort(key=lambda c: c["timesteps"])
            print(name, entry["checkpoints"][-1], flush=True)
            atomic.write_text(CACHE, json.dumps(results, indent=1) + "\n")  # resumable
    block = table(results)
    write_doc_blocks(DOC, {"checkpoint-spread": block})
    print(block)


if __name__ == "__main__":
    main()
