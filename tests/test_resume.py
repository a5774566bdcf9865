"""Nothing is lost (docs/reliability.md): a kill at any point of a checkpoint's commit resumes to
the right step, a damaged checkpoint is skipped, one writer per run, and the commit's write
order checked directly. Split from test_reliability.py so the two run on both workers."""

import csv
import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_training import tiny

from ferl_drake.control.policy import PolicyFile
from ferl_drake.training.checkpoint import FAULT_POINTS, find_checkpoint
from ferl_drake.training.config import TrainConfig
from ferl_drake.training.train import resume, run_lock, train

FERL = [sys.executable, "-m", "ferl_drake.cli"]


def _steps_of_curves(run: Path) -> list[int]:
    with open(run / "curves.csv", newline="") as f:
        return [int(r["timesteps"]) for r in csv.DictReader(f)]


# -- the checkpoint commit protocol -----------------------------------------------------------
def _cli_train(cfg: TrainConfig, run: Path, tmp_path: Path, fault: str | None = None,
               resume: bool = False):
    env = dict(os.environ)
    env.pop("FERL_FAULT", None)
    if fault:
        env["FERL_FAULT"] = fault
    if resume:
        args = ["train", "--resume", str(run), "--no-progress"]
    else:
        cfg_path = tmp_path / "cfg.yaml"
        cfg_path.write_text(yaml.safe_dump(cfg.to_dict()))
        args = ["train", "--config", str(cfg_path), "--out", str(run), "--no-progress"]
    return subprocess.run(FERL + args, capture_output=True, text=True, env=env, timeout=300)


@pytest.mark.parametrize("point", FAULT_POINTS)
def test_a_kill_at_each_commit_point_resumes_to_the_right_step(tmp_path, point, capsys):
    """Killed while committing the 512-step checkpoint (keep 1, so pruning runs too); the
    resume (in this process: only the killed runs need one of their own) must end at 768 steps
    with one curve row per update, nothing left over."""
    cfg = tiny(steps=768, **{"runtime.keep_checkpoints": 1, "runtime.keep_every": 0})
    run = tmp_path / "run"
    if point == "old_moved":
        # A save meets an existing folder of its step only on a resume that repeats it: the
        # newest folder is damaged, the resume starts from 256 and reaches 512 again.
        r = _cli_train(cfg, run, tmp_path, fault="renamed@512")
        assert r.returncode == 137, r.stderr[-2000:]
        (run / "checkpoints" / "step_000000512" / "model.pt").write_bytes(b"torn")
        r = _cli_train(cfg, run, tmp_path, fault="old_moved@512", resume=True)
    else:
        r = _cli_train(cfg, run, tmp_path, fault=f"{point}@512")
    assert r.returncode == 137, r.stderr[-2000:]
    capsys.readouterr()
    resume(run, progress=False)
    resumed_from = 256 if point in ("files_written", "old_moved") else 512
    assert f"({resumed_from} steps)" in capsys.readouterr().out
    ckpt, state, skipped = find_checkpoint(run)
    assert state["timesteps"] == 768 and not skipped
    assert json.loads((run / "checkpoints" / "latest.json").read_text())["timesteps"] == 768
    assert _steps_of_curves(run) == [256, 512, 768]
    assert PolicyFile.load(run / "policy.pt").meta["timesteps"] == 768
    left = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert left == ["latest.json", "step_000000768"], left


def test_resume_falls_back_from_a_damaged_newest_checkpoint(tmp_path):
    run = train(tiny(steps=512, **{"runtime.keep_checkpoints": 3}), tmp_path / "run",
                progress=False)
    newest, _, _ = find_checkpoint(run)
    assert newest.name == "step_000000512"
    data = (newest / "model.pt").read_bytes()
    (newest / "model.pt").write_bytes(data[: len(data) // 2])  # a torn copy
    (run / "checkpoints" / ".tmp_stale").mkdir()  # a kill's leftover
    ckpt, state, skipped = find_checkpoint(run)
    assert ckpt.name == "step_000000256" and "truncated or altered" in skipped[0]
    assert json.loads((run / "checkpoints" / "latest.json").read_text())["timesteps"] == 256
    (run / "checkpoints" / "latest.json").unlink()  # the pointer is not needed at all
    assert find_checkpoint(run)[0].name == "step_000000256"


def test_two_writers_of_one_run_cannot_both_run(tmp_path):
    run = train(tiny(steps=256), tmp_path / "run", progress=False)
    with run_lock(run):
        r = subprocess.run(FERL + ["train", "--resume", str(run), "--no-progress"],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 2
        assert f"being trained by pid {os.getpid()}" in r.stderr
        assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    # A lock file left by a dead process is no lock: the OS released it.
    (run / ".lock").write_text("999999")
    with run_lock(run):
        with open(run / ".lock") as f:
            with pytest.raises(BlockingIOError):
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)


def test_a_checkpoint_commits_in_order_with_every_fsync(tmp_path, monkeypatch):
    """The write order the kill tests rely on, checked directly: each data file fsynced before
    state.json names its hash; state.json and the folder fsynced before the rename; the rename
    made durable (the parent fsynced) before latest.json points at it."""
    import types

    from ferl_drake import atomic
    from ferl_drake.training import checkpoint

    events = []
    real_fsync, real_rename, real_write_json = os.fsync, os.rename, atomic.write_json
    real_fsync_dir = atomic.fsync_dir

    def fsync(fd):
        events.append(("fsync", os.path.basename(os.readlink(f"/proc/self/fd/{fd}"))))
        return real_fsync(fd)

    def fsync_dir(path):
        events.append(("fsync_dir", Path(path).name))
        return real_fsync_dir(path)

    def rename(a, b):
        events.append(("rename", Path(b).name))
        return real_rename(a, b)

    def write_json(path, data):
        events.append(("write_json", Path(path).name))
        return real_write_json(path, data)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "rename", rename)
    monkeypatch.setattr(atomic, "write_json", write_json)
    monkeypatch.setattr(atomic, "fsync_dir", fsync_dir)
    net = torch.nn.Linear(2, 2)
    policy = types.SimpleNamespace(state_dict=net.state_dict,
                                   optimizer=torch.optim.Adam(net.parameters()))
    model = types.SimpleNamespace(policy=policy, num_timesteps=512, _n_updates=2)
    rms = types.SimpleNamespace(mean=np.zeros(2), var=np.ones(2), count=3.0)
    checkpoint.save_checkpoint(tmp_path / "run", model, types.SimpleNamespace(obs_rms=rms), 3)

    def at(event):
        return events.index(event)

    state = at(("write_json", "state.json"))
    assert at(("fsync", "model.pt")) < state and at(("fsync", "normalization.npz")) < state
    renamed = at(("rename", "step_000000512"))
    assert state < renamed
    assert any(e == ("fsync_dir", "checkpoints") for e in events[renamed:at(
        ("write_json", "latest.json"))])
    assert renamed < at(("write_json", "latest.json"))


def test_pruning_keeps_each_cases_milestones_whatever_its_keep_every(tmp_path):
    """The milestones are the claims' stages (checkpoint.milestone_steps), not keep_every's
    multiples: the quadruped's rl config sets no keep_every (2,457,600 by default), and its
    3.6 M checkpoint was pruned before this rule (its "3.6M" file was the 2.4 M one)."""
    from ferl_drake.training.checkpoint import milestone_steps, prune, step_folder
    from ferl_drake.training.config import load_config
    from ferl_drake.training.train import _keeping

    root = Path(__file__).parents[1]
    for name, case, label, step in (("quadruped_rl", "rl", "3.6M", 3_686_400),
                                    ("rl", "rl", "3.6M", 3_686_400),
                                    ("quadruped_ferl_varied", "ferl_varied", "2.4M", 2_457_600)):
        cfg = load_config(root / "configs" / f"{name}.yaml")
        assert milestone_steps(case, cfg.runtime.checkpoint_interval) == {label: step}
        assert _keeping(cfg)["milestones"] == (step,)
    ckpts = tmp_path / "checkpoints"
    steps = [409_600 * k for k in range(1, 13)]  # up to 4.9 M, one checkpoint per interval
    for s in steps:
        step_folder(ckpts, s).mkdir(parents=True)
    prune(ckpts, keep=2, keep_every=2_457_600, interval=409_600, milestones=(3_686_400,))
    assert sorted(int(p.name[5:]) for p in ckpts.iterdir()) == \
        [2_457_600, 3_686_400, 4_505_600, 4_915_200]
