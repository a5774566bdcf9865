"""Ships a finished training run into models/policies, or carries an unfinished one in git.

    python analysis/ship_run.py RUN NAME            # a finished run (RUN/policy.pt exists)
    python analysis/ship_run.py RUN NAME --replace  # … over a shipped run of that name
    python analysis/ship_run.py RUN NAME --carry    # an unfinished run, for the next session

Shipping exports the 2.4 M milestone checkpoint as ``NAME_2.4M.pt``, copies the final policy
as ``NAME_8M.pt`` (the milestone named from its step count), the run's config, record and
curves as ``NAME.config.yaml``, ``NAME.run.json``, ``NAME_curves.csv``, rewrites the manifest
(analysis/policy_manifest.py) and removes ``models/resume/NAME`` (the carry is no longer
needed; it stays in history).

Carrying copies into ``models/resume/NAME`` what a resume needs and no more: the config, run
record, curves and the newest intact checkpoint; the 2.4 M milestone, once passed, travels as
its exported policy file (``milestone_2.4M.pt``, shipped from there). A finished run that
waits to be shipped (e.g. beside its other seeds) travels as its ``policy.pt`` instead of a
checkpoint. The next
session resumes (or ships) with::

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
    finished = (run / "policy.pt").is_file()
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for f in ("config.yaml", "run.json", "curves.csv"):
        shutil.copy2(run / f, tmp / f)
    if finished:  # waits to be shipped (e.g. beside its other seeds): its policy, no optimizer
        shutil.copy2(run / "policy.pt", tmp / "policy.pt")
    else:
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
    print(f"carried {run} at {Path(newest).name} to {dest}")
    return dest


def _head() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()


def ship(run: Path, name: str, replace: bool = False, manifest: bool = True) -> None:
    """Ships `run` as `name`; with `replace`, over a shipped run of that name (its files stay
    in git history: the new run record names them, ``replaces``), else such a run is refused.
    Everything is checked before the first file is written."""
    import json

    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.manifest import sha256_of
    from ferl_drake.training.export import export_checkpoint

    final = run / "policy.pt"
    if not final.is_file():
        raise SystemExit(f"{run}: no policy.pt (the run has not finished); use --carry")
    milestone = run / "checkpoints" / f"step_{MILESTONE:09d}"
    if not (milestone.is_dir() or (run / MILESTONE_POLICY).is_file()):
        raise SystemExit(f"{run}: no milestone checkpoint {milestone.name} nor "
                         f"{MILESTONE_POLICY}")
    for f in ("config.yaml", "run.json", "curves.csv"):
        if not (run / f).is_file():
            raise SystemExit(f"{run}: no {f}")
    steps = int(PolicyFile.load(final).meta.get("timesteps", 0))
    targets = {"milestone": POLICIES / f"{name}_2.4M.pt",
               "final": POLICIES / f"{name}_{_milestone_name(round(steps, -6))}.pt",
               "config.yaml": POLICIES / f"{name}.config.yaml",
               "run.json": POLICIES / f"{name}.run.json",
               "curves.csv": POLICIES / f"{name}_curves.csv"}
    old = sorted(POLICIES.glob(f"{name}_*.pt"))
    there = [p.name for p in old] + [targets[k].name for k in ("config.yaml", "run.json",
                                                              "curves.csv") if targets[k].is_file()]
    if there and not replace:
        raise SystemExit(f"{name} is shipped already ({', '.join(there)}); --replace ships "
                         f"over it (its files stay in git history)")
    replaced = {p.name: sha256_of(p) for p in old}
    if replaced:
        head = _head()
        for p in old:
            p.unlink()  # a milestone the new run lacks must not stay beside it
    if milestone.is_dir():
        export_checkpoint(milestone, targets["milestone"])
    else:  # exported when the run was carried
        shutil.copy2(run / MILESTONE_POLICY, targets["milestone"])
    shutil.copy2(final, targets["final"])
    shutil.copy2(run / "config.yaml", targets["config.yaml"])
    record = json.loads((run / "run.json").read_text())
    if replaced:
        record["replaces"] = {"commit": head, "sha256": replaced}
    from ferl_drake import atomic

    atomic.write_text(targets["run.json"], json.dumps(record, indent=2) + "\n")
    shutil.copy2(run / "curves.csv", targets["curves.csv"])
    if manifest:
        subprocess.run([sys.executable, str(ROOT / "analysis" / "policy_manifest.py")],
                       check=True)
    shutil.rmtree(RESUME / name, ignore_errors=True)
    print(f"shipped {run} as {name}" + (
        f", replacing {', '.join(replaced)} (in commit {head[:7]}); re-run the analysis "
        f"scripts' caches for it: --only '{name}_*'" if replaced else ""))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("name")
    ap.add_argument("--carry", action="store_true", help="carry an unfinished run in git")
    ap.add_argument("--replace", action="store_true",
                    help="ship over a shipped run of the same name (e.g. a mended retraining)")
    args = ap.parse_args()
    if args.carry:
        carry(args.run, args.name)
    else:
        ship(args.run, args.name, replace=args.replace)


if __name__ == "__main__":
    main()
