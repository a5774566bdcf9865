"""(Re)writes models/policies/index.json from the policy files in the tree.

    python analysis/policy_manifest.py [--supersede GLOB ...]

Every .pt file in models/policies becomes a "current" entry (case, versioned model, setting
and seed from the file and its name, steps from its meta, SHA-256 and size). Entries already
superseded stay. `--supersede GLOB` marks the matching current policies superseded with this
checkout's HEAD commit (the commit that last holds them) and deletes their files (and their
runs' configs, records and curves, once no current policy of that run is left).
"""

from __future__ import annotations

import argparse
import fnmatch
import subprocess
from pathlib import Path

ROOT = Path(__file__).parents[1]
FOLDER = ROOT / "models" / "policies"
# What the file field `model` meant before models were versioned (2026-12-16).
LEGACY_MODEL = {"ranger_max": "ranger_max_v2"}


def entry_of(path: Path):
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.manifest import Entry, sha256_of
    from ferl_drake.resources import parse_policy_name

    pf = PolicyFile.load(path)
    info = parse_policy_name(path.stem)
    # a spec robot's model is its spec's (the Ranger Max fields of its file stay default)
    model = pf.robot_spec.model if pf.robot else LEGACY_MODEL.get(pf.model, pf.model)
    return Entry(name=path.stem, case=pf.default_case, model=model,
                 setting=info["setting"] or "paper", seed=info["seed"],
                 milestone=info["milestone"], steps=int(pf.meta.get("timesteps", 0)),
                 sha256=sha256_of(path), size=path.stat().st_size, status="current",
                 group=info["group"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--supersede", nargs="*", default=[], metavar="GLOB")
    args = ap.parse_args()
    import dataclasses

    from ferl_drake.manifest import ManifestError, load_manifest, write_manifest

    index = FOLDER / "index.json"  # this checkout's, whichever ferl_drake is imported
    try:
        old = load_manifest(index)
    except ManifestError:
        old = {}
    entries = {n: e for n, e in old.items() if e.status == "superseded"}
    for path in sorted(FOLDER.glob("*.pt")):
        entries[path.stem] = entry_of(path)
    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.strip()
    gone = []
    for name, e in list(entries.items()):
        if e.status == "current" and any(fnmatch.fnmatch(name, g) for g in args.supersede):
            entries[name] = dataclasses.replace(e, status="superseded", commit=head)
            (FOLDER / e.file).unlink()
            gone.append(name)
    # A run's small files go with its last current policy.
    runs = {p.name.split(".")[0] for p in FOLDER.glob("*.config.yaml")}
    for run in runs:
        if not any(e.status == "current" and e.name.startswith(run + "_")
                   and e.name[len(run) + 1:] == e.milestone for e in entries.values()):
            for suffix in (".config.yaml", ".run.json", "_curves.csv"):
                (FOLDER / f"{run}{suffix}").unlink(missing_ok=True)
    write_manifest(entries, index)
    print(f"{index}: {sum(e.status == 'current' for e in entries.values())} current, "
          f"{sum(e.status == 'superseded' for e in entries.values())} superseded"
          + (f"; superseded now: {gone}" if gone else ""))


if __name__ == "__main__":
    main()
