"""The shipped training runs, from their own records: the table in docs/results.md.

    python analysis/training_runs.py

For every run whose policies are current in the manifest: case, model and setting, seed, the
steps it ran, the wall time and mean env steps/s over the run (the curves' last row: sessions
before a resume included), its resumes (from the run record), where it was trained (the fast
path or SB3's loop, a sweep trial) and the files shipped. Block ``training-runs``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

from ferl_drake.resources import policy_run_name

ROOT = Path(__file__).parents[1]
FOLDER = ROOT / "models" / "policies"
DOC = ROOT / "docs" / "results.md"


def runs() -> dict[str, dict]:
    """Run name → its record, last curve row and shipped policies (manifest names)."""
    from ferl_drake.manifest import current

    out: dict[str, dict] = {}
    for e in current():
        run = policy_run_name(e.name)
        out.setdefault(run, {"policies": [], "entry": e})["policies"].append(e.name)
    for run, r in out.items():
        r["record"] = json.loads((FOLDER / f"{run}.run.json").read_text())
        with open(FOLDER / f"{run}_curves.csv") as f:
            r["last"] = list(csv.DictReader(f))[-1]
    return out


def table(data: dict[str, dict]) -> str:
    rows = ["| run | case | model, setting | seed | steps | wall time | env steps/s | how | "
            "shipped |", "|---|---|---|---|---|---|---|---|---|"]
    for run, r in sorted(data.items()):
        rec, last, e = r["record"], r["last"], r["entry"]
        resumes = rec.get("resumes", [])
        how = ["fast path" if rec.get("fast_path", True) else "SB3's loop"]
        if any("sweep" in " ".join(map(str, x.get("command", []))) for x in
               [rec, *resumes]):
            how.append("`ferl sweep` trial")
        if resumes:
            how.append("resumed at " + ", ".join(f"{x['timesteps'] / 1e6:.2f} M"
                                                 for x in resumes))
        steps, wall = int(last["timesteps"]), float(last["wall_time_s"])
        shipped = ", ".join(f"`{p}`" for p in sorted(r["policies"]))
        rows.append(f"| {run} | {e.case} | {e.model}, {e.setting} | {e.seed} | {steps:,} | "
                    f"{wall / 60:.0f} min | {steps / wall:,.0f} | {'; '.join(how)} | "
                    f"{shipped} |")
    return "\n".join(rows)


def main():
    from ferl_drake.figures import write_doc_blocks

    write_doc_blocks(DOC, {"training-runs": table(runs())})
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
