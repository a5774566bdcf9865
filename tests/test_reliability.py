"""Hostile and careless input (docs/reliability.md): no code from files, everything checked
before anything is written, interrupted runs stop cleanly, resources released (kills at the
checkpoint's commit points and resumes: test_resume.py)."""

import json
import os
import pickle
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from test_resume import FERL, _steps_of_curves
from test_training import tiny

from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.training.checkpoint import (
    CheckpointError,
    find_checkpoint,
    read_checkpoint,
)
from ferl_drake.training.config import ConfigError, TrainConfig
from ferl_drake.training.train import TrainError, train


class Exploit:
    """Unpickling this runs a shell command: what a hostile file would hold."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


# -- safe formats -----------------------------------------------------------------------------
@pytest.mark.parametrize("fmt", ["ferl_drake.policy.v2", "ferl_drake.policy.v1"])
def test_a_malicious_policy_file_runs_no_code(tmp_path, fmt):
    marker = tmp_path / "pwned"
    evil = tmp_path / "evil.pt"
    torch.save({"format": fmt, "state_dict": {"0.weight": Exploit(marker)}}, evil)
    with pytest.raises(PolicyFileError, match="never loaded"):
        PolicyFile.load(evil)
    assert not marker.exists()
    # A plain pickle (not a torch archive) is refused as well.
    evil.write_bytes(pickle.dumps(Exploit(marker)))
    with pytest.raises(PolicyFileError):
        PolicyFile.load(evil)
    assert not marker.exists()


def test_shipped_policies_are_v2_and_v1_still_loads_safely(tmp_path):
    from conftest import random_policy

    shipped = sorted((Path(__file__).parents[1] / "models" / "policies").glob("*.pt"))
    assert shipped
    for path in shipped:
        raw = torch.load(path, map_location="cpu", weights_only=True)  # no numpy inside
        assert raw["format"] == "ferl_drake.policy.v2", path
    # A v1 file (numpy arrays) loads through numpy's array constructors only.
    pf = random_policy(act_dim=9, case="ferl_varied")
    v1 = {"format": "ferl_drake.policy.v1", **{k: getattr(pf, k) for k in (
        "state_dict", "hidden", "obs_dim", "act_dim", "obs_mean", "obs_var", "clip_obs",
        "epsilon", "activation", "case", "action_scale", "meta")}}
    torch.save(v1, tmp_path / "v1.pt")
    back = PolicyFile.load(tmp_path / "v1.pt")
    np.testing.assert_array_equal(back.state_dict["0.weight"], pf.state_dict["0.weight"])
    r = subprocess.run(FERL + ["migrate", str(tmp_path / "v1.pt")], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    assert torch.load(tmp_path / "v1.pt", weights_only=True)["format"] == "ferl_drake.policy.v2"


def test_a_malicious_checkpoint_runs_no_code(tmp_path):
    import hashlib

    marker = tmp_path / "pwned"
    run = train(tiny(steps=256), tmp_path / "run", progress=False)
    ckpt, state, _ = find_checkpoint(run)
    torch.save({"format": "ferl_drake.checkpoint.v2", "policy": {"x": Exploit(marker)}},
               ckpt / "model.pt")
    # The attacker fixes the hashes too (the digest is no signature): the format, not the
    # hash, is what keeps code out.
    from ferl_drake.training.checkpoint import state_digest

    state["sha256"]["model.pt"] = hashlib.sha256((ckpt / "model.pt").read_bytes()).hexdigest()
    state["digest"] = state_digest(state)
    (ckpt / "state.json").write_text(json.dumps(state))
    with pytest.raises(CheckpointError, match="model.pt does not load"):
        read_checkpoint(ckpt)
    np.save(ckpt / "x.npy", np.array([Exploit(marker)], dtype=object), allow_pickle=True)
    os.replace(ckpt / "x.npy", ckpt / "normalization.npz")
    state["sha256"]["normalization.npz"] = hashlib.sha256(
        (ckpt / "normalization.npz").read_bytes()).hexdigest()
    state["digest"] = state_digest(state)
    (ckpt / "state.json").write_text(json.dumps(state))
    with pytest.raises(CheckpointError):
        read_checkpoint(ckpt)
    assert not marker.exists()


def test_rollout_files_refuse_pickles(tmp_path):
    from ferl_drake.gait.record import Rollout

    marker = tmp_path / "pwned"
    np.savez(tmp_path / "r.npz", time=np.array([Exploit(marker)], dtype=object))
    with pytest.raises(ValueError):
        Rollout.load(tmp_path / "r.npz")
    assert not marker.exists()


# -- checked before written -------------------------------------------------------------------
@pytest.mark.parametrize("key,value,match", [
    ("runtime.n_envs", 0, "runtime.n_envs must be >= 1"),
    ("runtime.env_processes", 0, "runtime.env_processes must be in 1..n_envs"),
    ("runtime.checkpoint_interval", -1, "checkpoint_interval"),
    ("hyperparameters.batch_size", 0, "batch_size"),
    ("hyperparameters.learning_rate", float("nan"), "must be finite"),
    ("env.max_episode_steps", 0, "env.max_episode_steps must be >= 1"),
    ("env.init_noise", -0.1, "env.init_noise must be in"),
    ("seed", -1, "seed must be"),
])
def test_bad_config_values_are_one_line_errors_and_write_nothing(tmp_path, key, value, match):
    with pytest.raises(ConfigError, match=match):
        TrainConfig().replace(**{key: value})
    out = tmp_path / "run"
    r = subprocess.run(FERL + ["train", "--out", str(out), "--no-progress", "--set",
                               f"{key}={value}"], capture_output=True, text=True)
    assert r.returncode == 2 and match.split(" ")[0] in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_an_unwritable_output_folder_is_refused_before_anything(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(TrainError, match="not a writable folder"):
        train(tiny(), blocker / "run", progress=False)
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if not os.access(ro, os.W_OK):  # root may write anywhere
            with pytest.raises(TrainError, match="not a writable folder"):
                train(tiny(), ro / "run", progress=False)
    finally:
        ro.chmod(0o700)


# -- resources --------------------------------------------------------------------------------
def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _start_training(tmp_path, steps=1_000_000):
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(tiny(steps=steps, **{"runtime.env_processes": 2})
                                       .to_dict()))  # worker processes to be killed with it
    run = tmp_path / "run"
    proc = subprocess.Popen(FERL + ["train", "--config", str(cfg_path), "--out", str(run),
                                    "--no-progress"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    pointer = run / "checkpoints" / "latest.json"
    deadline = time.time() + 120
    while time.time() < deadline and not pointer.exists():
        time.sleep(0.2)
    assert pointer.exists(), "training did not reach its first checkpoint"
    return proc, run


def test_workers_exit_when_the_trainer_is_killed(tmp_path):
    proc, _ = _start_training(tmp_path)
    workers = _children(proc.pid)
    assert workers  # the env processes
    proc.kill()
    proc.wait()
    deadline = time.time() + 10
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers)


def test_ctrl_c_stops_with_a_checkpoint_and_one_line(tmp_path):
    proc, run = _start_training(tmp_path)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    assert "interrupted" in err and "Traceback" not in err
    assert err.strip().count("\n") <= 2  # drake's own warnings aside: one line of ours
    ckpt, state, _ = find_checkpoint(run)
    assert state["timesteps"] % 256 == 0  # at an update boundary: no half-learned rollout
    assert _steps_of_curves(run)[-1] >= state["timesteps"] - 256


def test_no_memory_growth_over_many_env_builds():
    import gc

    import gymnasium as gym

    import ferl_drake

    def rss_mb():
        return int(Path("/proc/self/statm").read_text().split()[1]) * os.sysconf(
            "SC_PAGE_SIZE") / 2**20

    def cycle(n):
        for _ in range(n):
            env = gym.make(ferl_drake.ENV_ID, case="ferl_varied")
            env.reset(seed=0)
            env.step(env.action_space.sample())
            env.close()
            del env
        gc.collect()

    cycle(20)  # warm-up: allocator pools, Drake's one-time caches
    before = rss_mb()
    cycle(100)
    assert rss_mb() - before < 30  # was ~1 MB per build (> 100 MB)


# -- fuzzing ----------------------------------------------------------------------------------
def test_fuzzed_actions_and_reset_options_give_only_documented_errors():
    import gymnasium as gym

    import ferl_drake

    rng = np.random.default_rng(1234)
    deadline = time.time() + 8
    for case in ("rl", "ferl_fixed", "ferl_varied"):
        env = gym.make(ferl_drake.ENV_ID, case=case).unwrapped
        env.reset(seed=0)
        n = env.action_space.shape[0]
        while time.time() < deadline:
            kind = rng.integers(6)
            if kind == 0:
                a = rng.normal(0, 10 ** rng.uniform(-3, 3), n)
            elif kind == 1:
                a = rng.choice([np.nan, np.inf, -np.inf, 1e308, -1e308, 0.0], n)
            elif kind == 2:
                a = rng.normal(size=int(rng.integers(0, 12)))
            elif kind == 3:
                opts = rng.choice([{"init_noise": float(rng.uniform(-1, 1))},
                                   {"joint_angles": rng.normal(0, 2, int(rng.integers(6, 10)))},
                                   {"bogus": 1}, {}])
                try:
                    obs, _ = env.reset(seed=int(rng.integers(1 << 30)), options=opts)
                except ValueError:
                    continue
                assert np.all(np.isfinite(obs))
                continue
            else:
                a = rng.uniform(-1, 1, n)
            try:
                obs, r, term, trunc, info = env.step(a)
            except ValueError as e:
                assert "action" in str(e)
                continue
            assert np.all(np.isfinite(obs)) and np.isfinite(r)
            if term or trunc:
                env.reset()
        env.close()
        deadline = time.time() + 6


def test_fuzzed_config_values_give_only_config_errors():
    """Every config key, set to random and adversarial values: a valid config or a
    ConfigError naming the key — never another exception."""
    import dataclasses

    rng = np.random.default_rng(7)
    base = TrainConfig().to_dict()
    keys = [f"{s}.{k}" for s, sub in base.items() if isinstance(sub, dict) for k in sub] + \
        [s for s, sub in base.items() if not isinstance(sub, dict)]
    assert len(keys) > 30 and "runtime.n_envs" in keys
    values = [0, -1, 1, 2**40, -(2**40), 0.5, -0.5, float("nan"), float("inf"), "", "x", "1e3",
              True, None, [], [1, 2], {"a": 1}, 1e-300, 64]
    for _ in range(600):
        key = keys[int(rng.integers(len(keys)))]
        value = values[int(rng.integers(len(values)))]
        try:
            config = TrainConfig().replace(**{key: value})
        except ConfigError as e:
            assert key.split(".")[-1] in str(e) or "config" in str(e) or "must" in str(e), e
            continue
        assert dataclasses.is_dataclass(config)
        assert config.n_steps * config.runtime.n_envs == config.hyperparameters.buffer_size
