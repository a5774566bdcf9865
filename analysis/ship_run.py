"""Ships a finished training run into models/policies, or carries an unfinished one in git.

    python analysis/ship_run.py RUN NAME            # a finished run (RUN/policy.pt exists)
    python analysis/ship_run.py RUN NAME --replace  # … over a shipped run of that name
    python analysis/ship_run.py RUN NAME --carry    # an unfinished run, for the next session

Shipping exports the milestone checkpoints as ``NAME_<milestone>.pt`` — the stages the paper's
claims name for the run's case (ferl_drake/evaluation/claims.py: 2.4 M for the FERL cases,
3.6 M for rl; 2.4 M for a case without claims), each the checkpoint nearest to it that
training keeps (``training.checkpoint.milestone_steps``) — copies the final policy
as ``NAME_8M.pt`` (the milestone named from its step count), the run's config, record and
curves as ``NAME.config.yaml``, ``NAME.run.json``, ``NAME_curves.csv``, rewrites the manifest
(analysis/policy_manifest.py) and removes ``models/resume/NAME`` (the carry is no longer
needed; it stays in history). The analysis caches (docs/figures/*.json, keyed by policy name,
``NAME|variant``, or a policy file's path) follow the files: a result measured on a file
before it shipped (keyed by its path; matched by the SHA-256 it records, else the file's)
takes the shipped name; a replaced policy's results
move to docs/figures/replaced.json under its name with the replaced file's SHA-256 and commit
— they describe a file that is gone, so no table may show them as the new one's, and each
analysis script recomputes the name by default (it is missing from its cache); the docs'
blocks are rewritten from the caches at once (analysis/doc_blocks.py).

Carrying copies into ``models/resume/NAME`` what a resume needs and no more: the config, run
record, curves and the newest intact checkpoint; each milestone, once passed, travels as its
exported policy file (``milestone_2.4M.pt``, ``milestone_3.6M.pt``, shipped from there). A
finished run that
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
FIGURES = ROOT / "docs" / "figures"  # the analysis scripts' per-policy caches
ARCHIVE = "replaced.json"  # replaced policies' results, by name


def _milestone_name(steps: int) -> str:
    return f"{steps / 1e6:.1f}".rstrip("0").rstrip(".") + "M"


def milestones(run: Path) -> dict[str, Path]:
    """Milestone label → its checkpoint folder in the run (training's ``milestone_steps`` and
    ``milestone_folder``: the folder may be gone, e.g. after a carry)."""
    from ferl_drake.training.checkpoint import milestone_folder, milestone_steps
    from ferl_drake.training.config import load_config

    cfg = load_config(run / "config.yaml")
    interval = cfg.runtime.checkpoint_interval
    return {label: milestone_folder(run / "checkpoints", step, interval)
            for label, step in milestone_steps(cfg.case, interval).items()}


def _carried(label: str) -> str:
    return f"milestone_{label}.pt"  # a carry's exported milestone


def carry(run: Path, name: str, blocks: bool = True) -> Path:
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
    for label, milestone in milestones(run).items():
        if milestone.is_dir() and milestone.name != Path(newest).name:
            # a milestone travels as its policy file, not as a checkpoint with optimizer
            from ferl_drake.training.export import export_checkpoint

            export_checkpoint(milestone, tmp / _carried(label))
        elif (run / _carried(label)).is_file():  # a carried run carried again
            shutil.copy2(run / _carried(label), tmp / _carried(label))
    shutil.rmtree(dest, ignore_errors=True)
    tmp.rename(dest)
    print(f"carried {run} at {Path(newest).name} to {dest}")
    if blocks:  # the robust queue's block says what is carried
        subprocess.run([sys.executable, str(ROOT / "analysis" / "doc_blocks.py")], check=True)
    return dest


def _head() -> str:
    return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()


def _caches() -> tuple[dict[Path, tuple[str, dict]], dict]:
    """Every per-policy cache in FIGURES — JSON objects keyed by policy, and the rows of
    analysis/results.py (by their ``policy`` file) — and the archive, all checked before
    anything is written."""
    import json

    out, archive = {}, {}
    for path in sorted(FIGURES.glob("*.json")) + [FIGURES / "results" / "results.json"]:
        if not path.is_file():
            continue
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise SystemExit(f"{path}: not readable JSON ({e}); mend it before shipping") from None
        if path.name == ARCHIVE:
            if not isinstance(data, dict):
                raise SystemExit(f"{path}: not a JSON object; mend it before shipping")
            archive = data
        elif isinstance(data, list):  # analysis/results.py's rows, one per policy file
            if not all(isinstance(r, dict) and isinstance(r.get("policy"), str) for r in data):
                raise SystemExit(f"{path}: a row without its policy; mend it before shipping")
            out[path] = ("rows", {r["policy"].removesuffix(".pt"): r for r in data})
        elif isinstance(data, dict):
            out[path] = ("keys", data)
    return out, archive


def _file_sha(path: str, entry) -> str | None:
    """The SHA-256 of the policy file a path-keyed result was measured on: recorded in the
    entry (``policy_sha256``: the file may be gone, e.g. a run folder of an earlier session),
    else the file's, if it is there."""
    from ferl_drake.manifest import sha256_of

    if isinstance(entry, dict) and isinstance(entry.get("policy_sha256"), str):
        return entry["policy_sha256"]
    return sha256_of(ROOT / path) if (ROOT / path).is_file() else None


def _follow(caches: dict[Path, tuple[str, dict]], archive: dict, replaced: dict[str, str],
            shipped: dict[str, Path], commit: str) -> None:
    """Moves the replaced stems' cache entries to the archive and renames path-keyed entries
    whose file is byte for byte a shipped one (a run measured before it shipped)."""
    from ferl_drake import atomic
    from ferl_drake.manifest import sha256_of

    new_sha = {sha256_of(p): stem for stem, p in shipped.items()}
    archive_path = FIGURES / ARCHIVE
    moved_any, changed = False, {}
    for path, (kind, data) in caches.items():
        out = {}
        for key, entry in data.items():
            stem = key.split("|", 1)[0]  # a key is NAME, NAME|variant or a file's path
            if stem in replaced:
                record = archive.setdefault(stem, {}).setdefault(replaced[stem], {
                    "commit": commit, "caches": {}})
                record["caches"].setdefault(str(path.relative_to(FIGURES)), {})[key] = entry
                moved_any = True
                continue
            base, sep, variant = key.partition("|")
            sha = _file_sha(base, entry) if kind == "keys" and base.endswith(".pt") else None
            if sha in new_sha:
                out[new_sha[sha] + sep + variant] = entry
                continue
            out[key] = entry
        if out != data:
            changed[path] = out if kind == "keys" else list(out.values())
    if moved_any:  # the archive first: a kill between the writes duplicates, never loses
        atomic.write_json(archive_path, dict(sorted(archive.items())))
    for path, data in changed.items():
        atomic.write_json(path, data)
        print(f"{path.relative_to(FIGURES)}: results follow the shipped files")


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
    for f in ("config.yaml", "run.json", "curves.csv"):
        if not (run / f).is_file():
            raise SystemExit(f"{run}: no {f}")
    stages = milestones(run)
    for label, milestone in stages.items():
        if not (milestone.is_dir() or (run / _carried(label)).is_file()):
            raise SystemExit(f"{run}: no {label} milestone (checkpoint {milestone.name} nor "
                             f"{_carried(label)})")
    steps = int(PolicyFile.load(final).meta.get("timesteps", 0))
    targets = {**{label: POLICIES / f"{name}_{label}.pt" for label in stages},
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
    caches, archive = _caches()
    if replaced:
        head = _head()
        for p in old:
            p.unlink()  # a milestone the new run lacks must not stay beside it
    for label, milestone in stages.items():
        if milestone.is_dir():
            export_checkpoint(milestone, targets[label])
        else:  # exported when the run was carried
            shutil.copy2(run / _carried(label), targets[label])
    shutil.copy2(final, targets["final"])
    shutil.copy2(run / "config.yaml", targets["config.yaml"])
    record = json.loads((run / "run.json").read_text())
    if replaced:
        record["replaces"] = {"commit": head, "sha256": replaced}
    from ferl_drake import atomic

    atomic.write_text(targets["run.json"], json.dumps(record, indent=2) + "\n")
    shutil.copy2(run / "curves.csv", targets["curves.csv"])
    _follow(caches, archive, {Path(n).stem: sha for n, sha in replaced.items()},
            {targets[k].stem: targets[k] for k in (*stages, "final")},
            head if replaced else "")
    if manifest:  # then the docs' blocks from the caches as they now are
        for step in ("policy_manifest.py", "doc_blocks.py"):
            subprocess.run([sys.executable, str(ROOT / "analysis" / step)], check=True)
    shutil.rmtree(RESUME / name, ignore_errors=True)
    print(f"shipped {run} as {name}" + (
        f", replacing {', '.join(replaced)} (in commit {head[:7]}); re-run the analysis "
        f"scripts for it (its results moved to docs/figures/{ARCHIVE})" if replaced else ""))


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
