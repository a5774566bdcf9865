"""Bad input gets one line naming the problem and exit code 2, before anything is written."""

import io
import math
import subprocess
import sys
import zipfile

import numpy as np
import pytest
import torch
from conftest import random_policy

from ferl_drake import cli
from ferl_drake.control.policy import MAX_FILE_BYTES, PolicyFile, PolicyFileError
from ferl_drake.training.config import ConfigError, TrainConfig, load_config, parse_yaml


def run(argv, capsys) -> tuple[int, list[str]]:
    """rc and the stderr lines of `ferl ARGV` run in this process."""
    try:
        rc = cli.main(argv)
    except SystemExit as e:  # argparse's own exit
        rc = e.code
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    return rc, err


@pytest.fixture
def good_policy(tmp_path):
    path = tmp_path / "good.pt"
    random_policy().save(path)
    return path


def _tampered(path, tmp_path, name, **fields):
    """A copy of a policy file's payload with fields replaced, saved as-is (no validation)."""
    payload = torch.load(path, weights_only=True)
    payload.update(fields)
    out = tmp_path / name
    torch.save(payload, out)
    return out


@pytest.mark.parametrize("argv, match", [
    (["evaluate", "{p}", "--episodes", "0"], "--episodes must be a positive whole number"),
    (["evaluate", "{p}", "--episodes", "1.5"], "--episodes must be a positive whole number"),
    (["evaluate", "{p}", "--seed", "-1"], "--seed must be a non-negative whole number"),
    (["analyze", "{p}", "--out", "{out}", "--seconds", "-1"], r"--seconds must be in \(0"),
    (["analyze", "{p}", "--out", "{out}", "--seconds", "nan"], r"--seconds must be in \(0"),
    (["demo", "--out", "{out}", "--seconds", "0"], r"--seconds must be in \(0"),
    (["analyze", "{p}_missing.pt", "--out", "{out}"], "policy file not found"),
    (["demo", "--out", "{out}", "--policy", "no_such_policy_8M"], "policy file not found"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set", "foo.bar=1"],
     "unknown config key 'foo.bar'"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set", "case.e=1"],
     "unknown config key 'case.e'"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set", "runtim.n_envs=4"],
     "unknown config key 'runtim.n_envs'"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set", "runtime=1"],
     "is a section"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set",
      "seed=!!python/object/apply:os.system ['true']"], "not valid YAML"),
    (["train", "--case", "ferl_fixed", "--out", "{out}", "--set", "seed=*a"], "not valid YAML"),
    (["train", "--case", "nope", "--out", "{out}"], "unknown case 'nope'"),
    (["sweep", "--out", "{out}", "--configs", "{out}_missing"], "has no rl.yaml"),
])
def test_cli_bad_values_are_one_line_and_rc_2(argv, match, good_policy, tmp_path, capsys):
    out = tmp_path / "out"
    argv = [a.format(p=good_policy, out=out) for a in argv]
    rc, err = run(argv, capsys)
    assert rc == 2 and len(err) == 1, err
    assert __import__("re").search(match, err[0]), err[0]
    assert not out.exists()  # nothing written


@pytest.mark.parametrize("fields, match", [
    ({"feedforward": {"theta_up": [0.55, 1.1, float("nan")]}}, "theta_up"),
    ({"feedforward": {"theta_up": [0.55, 1.1, float("inf")]}}, "theta_up"),
    ({"feedforward": {"theta_up": [0.55, 1.1, 1e9]}}, "theta_up"),
    ({"feedforward": {"theta_down": ["a", "b", "c"]}}, "theta_down"),
    ({"feedforward": {"double_stance_fraction": "0.25"}}, "double_stance_fraction"),
    ({"feedforward": "x"}, "feedforward must be a mapping"),
    ({"action_scale": "big"}, "action_scale"),
    ({"action_scale": {"joint": ["1", 1, 1, 1]}}, "action_scale"),
    ({"clip_obs": "5"}, "clip_obs must be a number"),
    ({"hidden": [30000, 30000]}, "hidden must be"),
    ({"hidden": [32, 32] * 20}, "hidden must be"),
    ({"hidden": [64, 64]}, "weights do not fit"),
    ({"plant": {"kd": float("inf")}}, "plant options"),
    ({"plant": {"unit_quaternion": "yes"}}, "plant options"),
    ({"meta": [1, 2]}, "meta must be a mapping"),
    ({"meta": {"action_std": [0.3, 0.3]}}, "meta.action_std must be"),  # not one per action
    ({"meta": {"action_std": [-0.3] * 9}}, "meta.action_std must be"),
    ({"meta": {"action_std": ["0.3"] * 9}}, "meta.action_std must be"),
])
def test_bad_policy_fields_refuse_to_load_and_migrate_touches_nothing(
        fields, match, good_policy, tmp_path, capsys):
    bad = _tampered(good_policy, tmp_path, "bad.pt", **fields)
    with pytest.raises(PolicyFileError, match=match):
        PolicyFile.load(bad)
    before = good_policy.read_bytes(), bad.read_bytes()
    rc, err = run(["migrate", str(good_policy), str(bad)], capsys)
    assert rc == 2 and len(err) == 1 and match.split()[0] in err[0], err
    assert (good_policy.read_bytes(), bad.read_bytes()) == before  # neither rewritten
    rc, err = run(["evaluate", str(bad), "--episodes", "1"], capsys)
    assert rc == 2 and len(err) == 1


def test_a_small_file_that_inflates_past_the_limit_is_refused_unread(good_policy, tmp_path):
    """A deflated archive whose members hold more than MAX_FILE_BYTES is refused from the zip
    directory alone (the file on disk is a few hundred kB)."""
    payload = torch.load(good_policy, weights_only=True)
    payload["meta"] = {"pad": torch.zeros(MAX_FILE_BYTES // 4 + 1024, dtype=torch.float32)}
    buf = io.BytesIO()
    torch.save(payload, buf)
    raw = zipfile.ZipFile(io.BytesIO(buf.getvalue()))
    bomb = tmp_path / "bomb.pt"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as z:
        for info in raw.infolist():
            z.writestr(info.filename, raw.read(info.filename))
    del buf, raw, payload
    assert bomb.stat().st_size < MAX_FILE_BYTES / 50
    with pytest.raises(PolicyFileError, match="uncompressed"):
        PolicyFile.load(bomb)


@pytest.mark.parametrize("text, match", [
    ("a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
     "network_settings:\n  hidden_units: [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n", "aliases"),
    ("x: " + "[" * 100_000 + "]" * 100_000 + "\n", "nested deeper"),
    ("? [1, 2]\n: 3\n", "a key must be a plain name"),
    ("case: rl\ncase: ferl_fixed\n", "duplicate key"),
    ("seed: !!python/name:os.system\n", "not valid YAML"),
    ("1: 2\nfoo: 3\n", "unknown config key"),
])
def test_hostile_yaml_is_one_config_error_quickly(text, match, tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=match) as e:
        load_config(path)
    assert "\n" not in str(e.value) and len(str(e.value)) < 500


def test_a_bad_training_flag_is_answered_before_torch_loads(tmp_path):
    """`ferl train` validates its config before it imports the trainer (torch, SB3): the
    one line comes without the seconds those imports take."""
    code = ("import sys\nfrom ferl_drake import cli\nrc = cli.main(sys.argv[1:])\n"
            "print(rc, 'torch' in sys.modules, 'stable_baselines3' in sys.modules)")
    for flag in ("foo.bar=1", "hyperparameters.batch_size=-1"):
        p = subprocess.run([sys.executable, "-c", code, "train", "--case", "ferl_fixed",
                            "--out", str(tmp_path / "out"), "--set", flag],
                           capture_output=True, text=True, timeout=120)
        assert p.stdout.split() == ["2", "False", "False"], (p.stdout, p.stderr)
        assert len(p.stderr.strip().splitlines()) == 1, p.stderr
    assert not (tmp_path / "out").exists()


def test_set_values_take_the_same_strict_yaml():
    assert parse_yaml("[0.3, 0.3]", "--set x") == [0.3, 0.3]
    with pytest.raises(ConfigError, match="--set x"):
        parse_yaml("&a [*a]", "--set x")
    with pytest.raises(ConfigError, match="unknown config key"):
        TrainConfig().replace(**{"hyperparameters.learning_rate.x": 1})


def test_bad_reset_options_and_plant_options_are_value_errors():
    import gymnasium as gym

    import ferl_drake
    from ferl_drake.model import PlantOptions

    env = gym.make(ferl_drake.ENV_ID, case="ferl_fixed", disable_env_checker=True)
    for options, match in [
            ({"domain": {"push": {"force": 5}}}, "Push.force"),
            ({"domain": {"push": {"force": [1, 0, 0], "strat": 1}}}, "a push takes"),
            ({"domain": {"push": {"start": 1}}}, "force required"),
            ([1, 2], "reset options must be a mapping"),
            ({"domain": {"push": {"force": [1, 0, "x"]}}}, "Push.force")]:
        with pytest.raises(ValueError, match=match):
            env.reset(options=options)
    for kw in ({"kd": math.inf}, {"kp": math.nan}, {"ground_friction": math.inf},
               {"time_step": 1.0}, {"effective_friction": math.inf}, {"kd": "50"}):
        with pytest.raises(ValueError, match="PlantOptions"):
            PlantOptions(**kw)
    env.reset(seed=0)  # still usable after the refused resets
    obs, *_ = env.step(np.zeros(8))
    assert np.all(np.isfinite(obs))


def test_the_run_lock_refuses_a_symlink_and_its_target_is_untouched(tmp_path):
    from ferl_drake.training.train import TrainError, run_lock

    run = tmp_path / "run"
    run.mkdir()
    outside = tmp_path / "precious.txt"
    outside.write_text("keep me")
    (run / ".lock").symlink_to(outside)
    with pytest.raises(TrainError, match="symbolic link"):
        with run_lock(run):
            pass
    assert outside.read_text() == "keep me"


def test_a_killed_exports_temporary_is_removed_when_the_run_is_locked_again(tmp_path):
    from ferl_drake.training.train import run_lock

    run = tmp_path / "run"
    run.mkdir()
    stale = run / ".policy.pt.abc123.tmp"
    stale.write_bytes(b"half a file")
    keep = run / "policy.pt"
    keep.write_bytes(b"x")
    with run_lock(run):
        assert not stale.exists() and keep.exists()


def test_state_json_is_under_its_digest(tmp_path):
    import json

    from ferl_drake.training.checkpoint import CheckpointError, check_intact, state_digest

    folder = tmp_path / "step_000000256"
    folder.mkdir()
    (folder / "model.pt").write_bytes(b"m")
    (folder / "normalization.npz").write_bytes(b"n")
    from ferl_drake.training.checkpoint import FILES, _sha256

    state = {"format": "ferl_drake.checkpoint.v2", "timesteps": 256, "n_updates": 1,
             "sha256": {n: _sha256(folder / n) for n in FILES}, "config": {}}
    from ferl_drake.training import checkpoint

    state["format"] = checkpoint.CHECKPOINT_FORMAT
    state["digest"] = state_digest(state)
    (folder / "state.json").write_text(json.dumps(state))
    assert check_intact(folder)["timesteps"] == 256
    forged = dict(state, n_updates=10**9)
    (folder / "state.json").write_text(json.dumps(forged))
    with pytest.raises(CheckpointError, match="altered"):
        check_intact(folder)
    huge = tmp_path / "step_900000000000000000000"
    folder.rename(huge)
    big = dict(state, timesteps=9 * 10**20)
    big["digest"] = state_digest(big)
    (huge / "state.json").write_text(json.dumps(big))
    with pytest.raises(CheckpointError, match="steps"):
        check_intact(huge)


def test_sweep_seeds_must_be_whole_and_steps_at_least_one_rollout(tmp_path):
    from ferl_drake.training.sweep import SweepError, SweepSpec, sweep

    with pytest.raises(SweepError, match="seeds must be whole numbers"):
        SweepSpec.from_dict({"schema": "ferl_drake.sweep.v1", "cases": ["rl"],
                             "seeds": [0.5, 0.7]})
    with pytest.raises(SweepError, match="less than one PPO rollout"):
        sweep(SweepSpec(("rl",), (0,), {"max_steps": 2048}), tmp_path / "sw")
    assert not (tmp_path / "sw").exists()


def test_a_full_disk_is_one_line_for_export_and_migrate(good_policy, tmp_path, capsys,
                                                         monkeypatch):
    import shutil

    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1000))
    rc, err = run(["export", str(good_policy), str(tmp_path / "p.pt2"), "--format", "pt2"],
                  capsys)
    assert rc == 2 and len(err) == 1 and "bytes free" in err[0]
    assert not list(tmp_path.glob("p.pt2*")) and not list(tmp_path.glob(".p.pt2*"))
    monkeypatch.undo()

    def full(*a, **k):
        raise RuntimeError("PytorchStreamWriter failed writing file data/0: file write failed")

    before = good_policy.read_bytes()
    monkeypatch.setattr(torch, "save", full)
    rc, err = run(["migrate", str(good_policy)], capsys)
    assert rc == 2 and len(err) == 1 and "the file is unchanged" in err[0]
    assert good_policy.read_bytes() == before
