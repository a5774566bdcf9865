"""Did a change make training slower? `bench/train_throughput.py` of two commits, interleaved.

    python bench/fast_path_ab.py [--before REV] [--rounds 2] [--iterations 3] [--case ferl_fixed]

The commit before the change is checked out in a temporary git worktree; each round runs
train_throughput.py once in it and once in this checkout (the order alternating between
rounds), each in its own process with its own code on the path. Each run reports the fast
path's and SB3's end-to-end env steps/s divided by one bare env measured just before and after
it in the same process — the same-run ratio, so a machine that is slower for a while slows
both sides' ratio peers too. The block gives every round and the medians.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from env_throughput import write_section

ROOT = Path(__file__).parents[1]
# The last commit before the shared actor module and the typed worker messages (issue 24's
# fast-path rewrite): the change whose cost this benchmark was written to measure.
BEFORE = "58c4341"


def run_side(tree: Path, case: str, iterations: int) -> dict[str, float]:
    """train_throughput.py of `tree` on its own code: {path label: ratio to the bare env}."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    out = subprocess.run([sys.executable, "bench/train_throughput.py", "--iterations",
                          str(iterations), "--cases", case, "--no-write"], cwd=tree, env=env,
                         capture_output=True, text=True, check=True).stdout
    ratios = {}
    for line in out.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) > 4 and cells[0] == case and not cells[1].startswith("one bare"):
            ratios.setdefault("fast" if cells[1].startswith("fast") else "sb3", float(cells[4]))
    if set(ratios) != {"fast", "sb3"}:
        raise RuntimeError(f"no fast and SB3 rows in {tree}'s output:\n{out[-2000:]}")
    return ratios


def table(before: str, rounds: list[dict]) -> str:
    rows = [f"| round | order | fast path ÷ bare env: {before} | now | SB3 loop ÷ bare env: "
            f"{before} | now |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(rounds, 1):
        rows.append(f"| {i} | {r['order']} | {r['before']['fast']:.2f} | {r['now']['fast']:.2f} "
                    f"| {r['before']['sb3']:.2f} | {r['now']['sb3']:.2f} |")
    med = {side: {p: statistics.median(r[side][p] for r in rounds) for p in ("fast", "sb3")}
           for side in ("before", "now")}
    rows.append(f"| median | | {med['before']['fast']:.2f} | {med['now']['fast']:.2f} | "
                f"{med['before']['sb3']:.2f} | {med['now']['sb3']:.2f} |")
    ratio = med["now"]["fast"] / med["before"]["fast"]
    rows += ["", f"Fast path now ÷ before (medians of the same-run ratios): **{ratio:.2f}**."]
    return "\n".join(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default=BEFORE, help="the commit before the change")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--iterations", type=int, default=3)
    ap.add_argument("--case", default="ferl_fixed")
    ap.add_argument("--out", default="docs/PERFORMANCE.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args()
    if args.rounds < 1 or args.iterations < 2:
        ap.error("--rounds must be >= 1 and --iterations >= 2 (the first warms up)")
    rounds = []
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "before"
        subprocess.run(["git", "worktree", "add", "--detach", str(old), args.before], cwd=ROOT,
                       check=True, capture_output=True)
        try:
            for i in range(args.rounds):
                order = ("before", "now") if i % 2 == 0 else ("now", "before")
                r = {"order": " → ".join(order)}
                for side in order:
                    r[side] = run_side(old if side == "before" else ROOT, args.case,
                                       args.iterations)
                    print(f"round {i + 1} {side}: {r[side]}", flush=True)
                rounds.append(r)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(old)], cwd=ROOT,
                           check=False, capture_output=True)
    text = table(args.before, rounds)
    print(text)
    if not args.no_write:
        write_section(Path(args.out), "fast-path-ab", text, args,
                      command=f"python bench/fast_path_ab.py --before {args.before} --rounds "
                              f"{args.rounds} --iterations {args.iterations} --case {args.case}",
                      cores="both used; the bare env on one",
                      method="each side's train_throughput.py in its own process, the sides "
                             "alternating; ratios against the bare env around each path")


if __name__ == "__main__":
    main()
