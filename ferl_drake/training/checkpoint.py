"""Training checkpoints: a safe format and a commit protocol that is correct at every kill.

A checkpoint is ``checkpoints/step_<N>/`` holding

- ``model.pt``: the policy's and the optimizer's state dicts (tensors and plain values only,
  read with ``torch.load(weights_only=True)``: loading one runs no code);
- ``normalization.npz``: the observation statistics (mean, var, count; ``allow_pickle=False``);
- ``state.json``: format tag, step count, update count, the run's config, and the SHA-256 of
  the two files above (a truncated or altered file is detected).

Commit protocol (``save_checkpoint``): stale temporaries of earlier kills are removed; the files
are written and fsynced in a fresh ``.tmp_*`` folder; an older folder of the same step is moved
aside (never a reason to skip a save); the folder is renamed to ``step_<N>`` and the directory
fsynced; ``latest.json`` is replaced atomically; old checkpoints are pruned. ``find_checkpoint``
does not trust the pointer: it takes the newest *intact* step folder and repairs the pointer.
A kill at any point therefore leaves either the new checkpoint or the previous one.
``FERL_FAULT=<point>[@<step>]`` kills the process at one point of the protocol (for the
tests; FAULT_POINTS lists them).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from ferl_drake import atomic

CHECKPOINT_FORMAT = "ferl_drake.checkpoint.v2"
FILES = ("model.pt", "normalization.npz")
FAULT_POINTS = ("files_written", "old_moved", "renamed", "pointer_written", "pruned")


class CheckpointError(RuntimeError):
    """No usable checkpoint, or one that does not fit the run (the message says which)."""


def _fault(point: str, step: int) -> None:
    """Fault injection for the tests: ``FERL_FAULT=<point>`` or ``<point>@<step>`` dies here,
    as a SIGKILL would (no cleanup, no flush), at that point of the protocol."""
    want = os.environ.get("FERL_FAULT")
    if want and want.partition("@")[0] == point and \
            (not want.partition("@")[2] or int(want.partition("@")[2]) == step):
        os._exit(137)


_sha256 = atomic.sha256_file


def _fsync_file(path: Path) -> None:
    with open(path, "rb+") as f:
        os.fsync(f.fileno())


def step_folder(ckpts: Path, step: int) -> Path:
    """The ``step_<N>`` folder of step N in a run's checkpoints folder (``step_of`` inverts it)."""
    return Path(ckpts) / f"step_{step:09d}"


def step_of(folder: Path) -> int | None:
    """N of a ``step_<N>`` folder name, else None."""
    name = folder.name
    if not name.startswith("step_") or not name[5:].isdigit():
        return None
    return int(name[5:])


def clean_stale(ckpts: Path) -> list[Path]:
    """Removes the temporaries that killed saves left behind; returns what it removed."""
    stale = [p for p in ckpts.glob(".tmp_*")] if ckpts.is_dir() else []
    for p in stale:
        shutil.rmtree(p, ignore_errors=True) if p.is_dir() else p.unlink(missing_ok=True)
    return stale


def save_checkpoint(run: Path, model, venv, keep: int, keep_every: int = 0,
                    config: dict | None = None, interval: int = 0,
                    milestones: tuple[int, ...] = ()) -> Path:
    """Commits the model and normalization at ``model.num_timesteps``; see the module doc.
    Pruning then keeps the newest ``keep`` checkpoints, multiples of ``keep_every`` and the
    ``milestones`` (target steps, each kept as the checkpoint of its ``interval``)."""
    ckpts = Path(run) / "checkpoints"
    ckpts.mkdir(parents=True, exist_ok=True)
    clean_stale(ckpts)
    step = int(model.num_timesteps)
    final = step_folder(ckpts, step)
    tmp = Path(tempfile.mkdtemp(dir=ckpts, prefix=".tmp_"))
    torch.save({"format": CHECKPOINT_FORMAT, "policy": model.policy.state_dict(),
                "optimizer": model.policy.optimizer.state_dict()}, tmp / "model.pt")
    rms = venv.obs_rms
    np.savez(tmp / "normalization.npz", mean=np.asarray(rms.mean, float),
             var=np.asarray(rms.var, float), count=np.float64(rms.count))
    for name in FILES:
        _fsync_file(tmp / name)
    state = {"format": CHECKPOINT_FORMAT, "timesteps": step, "n_updates": int(model._n_updates),
             "time": time.time(), "obs_rms_count": float(rms.count),
             "sha256": {name: _sha256(tmp / name) for name in FILES}, "config": config or {}}
    state["digest"] = state_digest(state)
    atomic.write_json(tmp / "state.json", state)
    atomic.fsync_dir(tmp)
    _fault("files_written", step)
    if final.exists():  # e.g. a resume that repeats a killed run's last steps: replace it
        aside = Path(tempfile.mkdtemp(dir=ckpts, prefix=".tmp_old_"))
        os.rename(final, aside / final.name)
        _fault("old_moved", step)
        shutil.rmtree(aside, ignore_errors=True)
    os.rename(tmp, final)
    atomic.fsync_dir(ckpts)
    _fault("renamed", step)
    atomic.write_json(ckpts / "latest.json", {"dir": final.name, "timesteps": step})
    _fault("pointer_written", step)
    prune(ckpts, keep, keep_every, interval, milestones)
    _fault("pruned", step)
    return final


def prune(ckpts: Path, keep: int, keep_every: int = 0, interval: int = 0,
          milestones: tuple[int, ...] = ()) -> None:
    """Keeps the newest ``keep`` step folders, multiples of ``keep_every`` and each milestone's
    checkpoint (``milestone_folder``)."""
    steps = sorted((s, p) for p in ckpts.iterdir() if (s := step_of(p)) is not None)
    kept = {milestone_folder(ckpts, m, interval).name for m in milestones} if interval else set()
    for s, p in steps[:-keep] if keep > 0 else steps:
        if (keep_every and s % keep_every == 0) or p.name in kept:
            continue  # a milestone (e.g. the paper's ~2.4 M policies)
        shutil.rmtree(p, ignore_errors=True)


def milestone_steps(case: str, interval: int) -> dict[str, int]:
    """Label → target step of the case's milestones before the end of a run: the stages its
    claims name (ferl_drake/evaluation/claims.py: 2.4 M for the FERL cases, 3.6 M for rl; 2.4 M
    for a case without claims), each at the multiple of ``interval`` nearest to it (2,457,600
    and 3,686,400 for the default 409,600). The one home of which checkpoints are milestones:
    training never prunes them, shipping and carrying export them (analysis/ship_run.py)."""
    from ferl_drake.evaluation.claims import CLAIMS

    labels = sorted({c.milestone for c in CLAIMS.values()
                     if c.case == case and c.milestone != "8M"}) or ["2.4M"]
    return {m: interval * max(1, round(float(m[:-1]) * 1e6 / interval)) for m in labels}


def milestone_folder(ckpts: Path, step: int, interval: int) -> Path:
    """The checkpoint of the milestone at target ``step``: the first folder in [step, step +
    interval) — a checkpoint is written at the first rollout boundary past each multiple of
    the interval — else the ``step_<N>`` folder the target names (absent)."""
    for p in sorted(Path(ckpts).glob("step_*")):
        s = step_of(p)
        if s is not None and step <= s < step + interval:
            return p
    return step_folder(ckpts, step)


MAX_TIMESTEPS = 10 ** 12  # far beyond any run; a larger count is a damaged or forged state


def state_digest(state: dict) -> str:
    """SHA-256 of state.json's own fields (all but ``digest``), canonical JSON: the state is
    under a hash like the files it names."""
    body = {k: v for k, v in state.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


def check_intact(folder: Path) -> dict:
    """The folder's state.json if every file is there and matches its hash, else raises."""
    state_path = folder / "state.json"
    try:
        state = json.loads(state_path.read_text())
    except (OSError, ValueError) as e:
        raise CheckpointError(f"{folder.name}: state.json is missing or corrupt ({e})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        old = (folder / "model.zip").exists()
        raise CheckpointError(
            f"{folder.name}: not a {CHECKPOINT_FORMAT} checkpoint" +
            (" (an SB3 zip of an older ferl_drake; its pickles are not loaded — retrain, or "
             "export its policy with that older version)" if old else ""))
    # Checkpoints from before the digest (2026-12-16) have none; any other must match.
    if "digest" in state and state["digest"] != state_digest(state):
        raise CheckpointError(f"{folder.name}: state.json was altered (its digest does not "
                              f"match its fields)")
    steps = state.get("timesteps")
    if not (isinstance(steps, int) and not isinstance(steps, bool)
            and 0 < steps <= MAX_TIMESTEPS) or steps != step_of(folder):
        raise CheckpointError(f"{folder.name}: state.json says {steps!r} steps")
    updates = state.get("n_updates", 0)
    if not (isinstance(updates, int) and 0 <= updates <= steps):
        raise CheckpointError(f"{folder.name}: state.json says {updates!r} updates")
    for name in FILES:
        path = folder / name
        if not path.is_file():
            raise CheckpointError(f"{folder.name}: {name} is missing")
        if _sha256(path) != state.get("sha256", {}).get(name):
            raise CheckpointError(f"{folder.name}: {name} is truncated or altered (hash "
                                  f"mismatch)")
    return state


def find_checkpoint(run: Path, repair: bool = True) -> tuple[Path, dict, list[str]]:
    """The newest intact checkpoint of ``run``, its state, and why newer ones were skipped.

    Whatever ``latest.json`` says: a kill between the rename and the pointer leaves a newer
    folder than the pointer names, a damaged newest folder falls back to the previous one.
    ``repair``: rewrite the pointer when it disagrees.
    """
    ckpts = Path(run) / "checkpoints"
    folders = sorted(((s, p) for p in ckpts.iterdir() if (s := step_of(p)) is not None),
                     reverse=True) if ckpts.is_dir() else []
    skipped = []
    for _, folder in folders:
        try:
            state = check_intact(folder)
        except CheckpointError as e:
            skipped.append(str(e))
            continue
        pointer = ckpts / "latest.json"
        try:
            named = json.loads(pointer.read_text()).get("dir")
        except (OSError, ValueError, AttributeError):
            named = None
        if repair and named != folder.name:
            atomic.write_json(pointer, {"dir": folder.name, "timesteps": state["timesteps"]})
        return folder, state, skipped
    why = "; ".join(skipped) if skipped else f"no step_* folder in {ckpts}"
    raise CheckpointError(f"no intact checkpoint to resume from in {run}: {why}")


def read_checkpoint(folder: Path) -> tuple[dict, dict, dict]:
    """(state, model.pt payload, normalization arrays) of an intact checkpoint; runs no code."""
    state = check_intact(folder)
    try:
        payload = torch.load(folder / "model.pt", map_location="cpu", weights_only=True)
    except Exception as e:
        raise CheckpointError(f"{folder.name}: model.pt does not load: {e}") from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT or \
            not isinstance(payload.get("policy"), dict):
        raise CheckpointError(f"{folder.name}: model.pt is not a {CHECKPOINT_FORMAT} model")
    try:
        with np.load(folder / "normalization.npz", allow_pickle=False) as z:
            norm = {k: np.asarray(z[k], float) for k in ("mean", "var", "count")}
    except Exception as e:
        raise CheckpointError(f"{folder.name}: normalization.npz does not load: {e}") from None
    return state, payload, norm


def load_into(folder: Path, model, venv) -> dict:
    """Restores an intact checkpoint into a model and VecNormalize built from its config."""
    state, payload, norm = read_checkpoint(folder)
    try:
        model.policy.load_state_dict(payload["policy"])
        if "optimizer" in payload:
            model.policy.optimizer.load_state_dict(payload["optimizer"])
    except (RuntimeError, ValueError, KeyError) as e:
        raise CheckpointError(f"{folder.name}: the saved network does not fit the run's "
                              f"config: {str(e).splitlines()[0]}") from None
    rms = venv.obs_rms
    if norm["mean"].shape != rms.mean.shape or norm["var"].shape != rms.var.shape or \
            not (np.all(np.isfinite(norm["mean"])) and np.all(norm["var"] >= 0)):
        raise CheckpointError(f"{folder.name}: normalization statistics have the wrong shape "
                              f"or are not finite")
    rms.mean, rms.var, rms.count = norm["mean"].copy(), norm["var"].copy(), float(norm["count"])
    model.num_timesteps = int(state["timesteps"])
    model._n_updates = int(state.get("n_updates", 0))
    return state
