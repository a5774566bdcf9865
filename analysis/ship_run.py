"""Ships a finished training run into models/policies, or carries an unfinished one in git.

    python analysis/ship_run.py RUN NAME            # a finished run (RUN/policy.pt exists)
    python analysis/ship_run.py RUN NAME --carry    # an unfinished run, for the next session

Shipping exports the 2.4 M milestone checkpoint as ``NAME_2.4M.pt``, copies the final policy
as ``NAME_8M.pt`` (the milestone named from its step count), the run's config, record and
curves as ``NAME.config.yaml``, ``NAME.run.json``, ``NAME_curves.csv``, rewrites the manifest
(analysis/policy_manifest.py) and removes ``models/resume/NAME`` (the carry is no longer
needed; it stays in history).

Carrying copies into ``models/resume/NAME`` what a resume needs and no more: the config, run
record, curves and the newest intact checkpoint; the 2.4 M milestone, once passed, travels as
its exported policy file (``milestone_2.4M.pt``, shipped from there). The next session resumes
with::

    cp -r models/resume/NAME runs/NAME && ferl train --resume runs/NAME
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]
POLICIES = ROOT / "models" / "policies"
RESUME = ROOT / "models" / "resume"
MILESTONE = 2_457_600  # runtime.keep_every: the paper's 2.4 M
MILESTONE_POLICY = "milestone_2.4M.pt"  # a carry's exported milestone


def _milestone_name(steps: int) -> str:
    return f"{steps / 1e6:.1f}".rstrip("0").rstrip(".") + "M"


def carry(run: Path, name: str) -> Path:
    from ferl_drake.training.checkpoint import CheckpointError, find_checkpoint

    try:
        newest = find_checkpoint(run, repair=False)[0]
    except CheckpointError as e:
        raise SystemExit(f"{run}: no intact checkpoint to carry ({e})") from None
    dest = RESUME / name
    tmp = RESUME / f".{name}.tmp"
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "checkpoints").mkdir(parents=True)
    for f in ("config.yaml", "run.json", "curves.csv"):
        shutil.copy2(run / f, tmp / f)
    shutil.copytree(newest, tmp / "checkpoints" / Path(newest).name)
    milestone = run / "checkpoints" / f"step_{MILESTONE:09d}"
    if milestone.is_dir() and milestone.name != Path(newest).name:
        # the 2.4 M milestone travels as its policy file, not as a checkpoint with optimizer
        from ferl_drake.training.export import export_checkpoint

        export_checkpoint(milestone, tmp / MILESTONE_POLICY)
    elif (run / MILESTONE_POLICY).is_file():  # a carried run carried again
        shutil.copy2(run / MILESTONE_POLICY, tmp / MILESTONE_POLICY)
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    print(f"carried {run} at {Path(newest).name} to {dest.relative_to(ROOT)}")
    return dest


def ship(run: Path, name: str) -> None:
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.training.export import export_checkpoint

    final = run / "policy.pt"
    if not final.is_file():
        raise SystemExit(f"{run}: no policy.pt (the run has not finished); use --carry")
    milestone = run / "checkpoints" / f"step_{MILESTONE:09d}"
    if milestone.is_dir():
        export_checkpoint(milestone, POLICIES / f"{name}_2.4M.pt")
    elif (run / MILESTONE_POLICY).is_file():  # exported when the run was carried
        shutil.copy2(run / MILESTONE_POLICY, POLICIES / f"{name}_2.4M.pt")
    else:
        raise SystemExit(f"{run}: no milestone checkpoint {milestone.name} nor "
                         f"{MILESTONE_POLICY}")
    steps = int(PolicyFile.load(final).meta.get("timesteps", 0))
    shutil.copy2(final, POLICIES / f"{name}_{_milestone_name(round(steps, -6))}.pt")
    shutil.copy2(run / "config.yaml", POLICIES / f"{name}.config.yaml")
    shutil.copy2(run / "run.json", POLICIES / f"{name}.run.json")
    shutil.copy2(run / "curves.csv", POLICIES / f"{name}_curves.csv")
    subprocess.run([sys.executable, str(ROOT / "analysis" / "policy_manifest.py")], check=True)
    shutil.rmtree(RESUME / name, ignore_errors=True)
    print(f"shipped {run} as {name}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("name")
    ap.add_argument("--carry", action="store_true", help="carry an unfinished run in git")
    args = ap.parse_args()
    (carry if args.carry else ship)(args.run, args.name)


if __name__ == "__main__":
    main()
