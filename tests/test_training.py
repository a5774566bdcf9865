import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.training.checkpoint import load_into
from ferl_drake.training.config import ConfigError, TrainConfig, from_dict, load_config, save_config
from ferl_drake.training.export import export_checkpoint
from ferl_drake.training.train import (
    TrainError,
    build_model,
    build_venv,
    latest_checkpoint,
    resume,
    train,
)

CONFIGS = Path(__file__).parents[1] / "configs"
FERL = [sys.executable, "-m", "ferl_drake.cli"]


def tiny(case="ferl_fixed", steps=512, **more):
    """Table-1 structure at toy size: 4 envs, 2 updates of 256. The envs step in the trainer's
    process (each worker process costs seconds to start); the tests of worker processes, and
    the layout test below, ask for 2."""
    changes = {
        "case": case, "max_steps": steps, "runtime.n_envs": 4, "runtime.env_processes": 1,
        "runtime.torch_threads": 1, "runtime.checkpoint_interval": 256,
        "hyperparameters.buffer_size": 256, "hyperparameters.batch_size": 64,
        "network_settings.hidden_units": 32, "network_settings.num_layers": 2,
    }
    changes.update(more)
    return TrainConfig().replace(**changes)


# -- config -----------------------------------------------------------------------------------
@pytest.mark.parametrize("case", ["rl", "ferl_fixed", "ferl_varied"])
def test_shipped_configs_are_table_1(case):
    c = load_config(CONFIGS / f"{case}.yaml")
    h, n = c.hyperparameters, c.network_settings
    assert c.case == case and c.max_steps == 8_000_000
    assert (h.batch_size, h.buffer_size, h.learning_rate, h.beta, h.epsilon, h.lambd,
            h.num_epoch, h.gamma) == (2048, 20480, 3e-4, 0.005, 0.2, 0.95, 3, 0.99)
    assert h.learning_rate_schedule == "linear"
    assert (n.normalize, n.hidden_units, n.num_layers) == (True, 512, 3)
    assert c.n_steps * c.runtime.n_envs == 20480


def test_the_ferl_varied_config_is_the_ds0_setting_and_ferl_fixed_the_default():
    """Runs from the shipped ferl_varied config are the "ds0" setting of the policy names."""
    from ferl_drake.control.feedforward import FeedforwardParams
    from ferl_drake.resources import POLICY_SETTINGS

    varied = load_config(CONFIGS / "ferl_varied.yaml").feedforward
    assert {"feedforward.double_stance_fraction": varied.double_stance_fraction} == \
        POLICY_SETTINGS["ds0"]
    fixed = load_config(CONFIGS / "ferl_fixed.yaml").feedforward
    assert fixed.params() == FeedforwardParams()


def test_config_rejects_unknown_keys_and_bad_values(tmp_path):
    with pytest.raises(ConfigError, match="unknown config key hyperparameters.'bacth_size'"):
        from_dict({"hyperparameters": {"bacth_size": 64}})
    with pytest.raises(ConfigError, match="unknown config key 'learning_rate'"):
        from_dict({"learning_rate": 1e-3})
    with pytest.raises(ConfigError, match="max_steps must be a whole number"):
        from_dict({"max_steps": 1.5})
    with pytest.raises(ConfigError, match="network_settings.normalize must be true or false"):
        from_dict({"network_settings": {"normalize": "yes"}})
    with pytest.raises(ConfigError, match="must be a multiple of runtime.n_envs"):
        from_dict({"runtime": {"n_envs": 3}})
    with pytest.raises(ConfigError, match="case must be one of"):
        from_dict({"case": "hop"})
    bad = tmp_path / "bad.yaml"
    bad.write_text("case: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(bad)
    bad.write_text("env:\n  model: ranger_max\n  init_noise: 0.01\n  model: ranger_max_v1\n")
    with pytest.raises(ConfigError, match="duplicate key 'model'"):
        load_config(bad)
    assert from_dict({"max_steps": "8e6"}).max_steps == 8_000_000
    with pytest.raises(ConfigError, match="env.joint_scale must be a list of 4 numbers \\(or"):
        from_dict({"env": {"joint_scale": [0.3, 0.3]}})
    with pytest.raises(ConfigError, match="env.joint_scale\\[1\\] must be a number"):
        from_dict({"env": {"joint_scale": [0.3, "big", 0.3, 0.3]}})
    with pytest.raises(ConfigError, match="env.joint_scale must be 4 positive numbers"):
        from_dict({"env": {"joint_scale": [0.3, 0.0, 0.3, 0.3]}})
    with pytest.raises(ConfigError,
                       match="feedforward: double_stance_fraction must be a number in \\[0, 4\\]"):
        from_dict({"feedforward": {"double_stance_fraction": -0.1}})
    with pytest.raises(ConfigError, match="feedforward.theta_up must be a list of 3 numbers"):
        from_dict({"feedforward": {"theta_up": [0.5]}})
    with pytest.raises(ConfigError, match="env.model: no shipped robot model 'ranger_max_v9'"):
        from_dict({"env": {"model": "ranger_max_v9"}})
    c = from_dict({"feedforward": {"double_stance_fraction": 0.1}})
    assert c.feedforward.params().double_stance_fraction == 0.1
    assert from_dict(c.to_dict()) == c and TrainConfig().feedforward.params().theta_up == \
        (0.55, 1.10, 0.55)


def test_config_save_load_round_trip(tmp_path):
    c = load_config(CONFIGS / "ferl_varied.yaml")
    assert c.joint_scale == (0.3, 0.3, 0.3, 0.3)
    # Without a config, each case trains with the scale its shipped config states.
    for case in ("rl", "ferl_fixed", "ferl_varied"):
        assert TrainConfig(case=case).joint_scale == load_config(
            CONFIGS / f"{case}.yaml").joint_scale
    assert TrainConfig(case="rl").joint_scale == (0.3, 1.0, 1.0, 0.6)
    save_config(c, tmp_path / "c.yaml")
    assert load_config(tmp_path / "c.yaml") == c


@pytest.mark.parametrize("args,match", [
    (["--steps", "-5"], "positive whole number"),
    (["--steps", "many"], "must be a number"),
    (["--case", "hop"], "unknown case 'hop'"),
    (["--set", "runtime.nope=1"], "unknown config key 'runtime.nope'"),
    (["--seed", "-3"], "--seed must be"),
    (["--seed", "1.5"], "--seed must be"),
    (["--steps", "nan"], "--steps must be"),
    (["--steps", "inf"], "--steps must be"),
])
def test_cli_bad_input_is_one_line_and_nonzero(tmp_path, args, match):
    out = tmp_path / "run"
    r = subprocess.run(FERL + ["train", "--out", str(out), "--no-progress"] + args,
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert match in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists()


# -- training, checkpoints, resume ------------------------------------------------------------
@pytest.mark.parametrize("case", ["rl", "ferl_fixed", "ferl_varied"])
def test_short_run_checkpoints_and_resumes(tmp_path, case):
    run = train(tiny(case, steps=512), tmp_path / "run", progress=False)
    ckpt = latest_checkpoint(run)
    assert json.loads((ckpt / "state.json").read_text())["timesteps"] == 512
    rows = (run / "curves.csv").read_text().splitlines()
    assert rows[0].startswith("timesteps,") and [r.split(",")[0] for r in rows[1:]] == \
        ["256", "512"]
    assert (run / "policy.pt").is_file() and (run / "run.json").is_file()
    # Extend the run and resume: the step count continues from the checkpoint.
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["max_steps"] = 768
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    # As if the run had gone on past its checkpoint and been killed: the resume repeats those
    # steps, so their row must go, and wall time goes on from the row it keeps.
    with open(run / "curves.csv", "a") as f:
        f.write("640,9999.0,1.0,3,1.0,1.0,0.0\n")
    wall_512 = float(rows[-1].split(",")[1])
    resume(run, progress=False)
    assert json.loads((latest_checkpoint(run) / "state.json").read_text())["timesteps"] == 768
    rows = [r.split(",") for r in (run / "curves.csv").read_text().splitlines()[1:]]
    assert [r[0] for r in rows] == ["256", "512", "768"]
    assert wall_512 < float(rows[-1][1]) < 9999.0
    assert PolicyFile.load(run / "policy.pt").meta["timesteps"] == 768
    (resumed,) = json.loads((run / "run.json").read_text())["resumes"]
    assert resumed["timesteps"] == 512 and resumed["git_commit"] and resumed["command"]


def test_kill_and_resume_loses_at_most_one_checkpoint_interval(tmp_path):
    run = tmp_path / "run"
    cfg = tiny("ferl_fixed", steps=100_000)
    cfg_path = tmp_path / "cfg.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg.to_dict()))
    proc = subprocess.Popen(FERL + ["train", "--config", str(cfg_path), "--out", str(run),
                                    "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    pointer = run / "checkpoints" / "latest.json"
    deadline = time.time() + 120
    while time.time() < deadline:
        if pointer.exists() and json.loads(pointer.read_text())["timesteps"] >= 512:
            break
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    ckpt = latest_checkpoint(run)  # intact despite the kill
    saved = json.loads((ckpt / "state.json").read_text())
    assert saved["timesteps"] >= 512
    cfg_d = yaml.safe_load((run / "config.yaml").read_text())
    cfg_d["max_steps"] = saved["timesteps"] + 256
    (run / "config.yaml").write_text(yaml.safe_dump(cfg_d))
    r = subprocess.run(FERL + ["train", "--resume", str(run), "--no-progress"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    after = json.loads((latest_checkpoint(run) / "state.json").read_text())
    assert after["timesteps"] == saved["timesteps"] + 256
    assert after["obs_rms_count"] > saved["obs_rms_count"]  # normalization statistics went on


def test_existing_run_folder_is_never_overwritten(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "keep.txt").write_text("mine")
    with pytest.raises(TrainError, match="exists; resume it"):
        train(tiny(), run, progress=False)
    assert (run / "keep.txt").read_text() == "mine"
    with pytest.raises(TrainError, match="not a run folder"):
        resume(run, progress=False)
    (run / "config.yaml").write_text(yaml.safe_dump(tiny().to_dict()))
    with pytest.raises(TrainError, match="no intact checkpoint to resume from"):
        resume(run, progress=False)


def test_same_seed_gives_the_same_first_update_in_any_process_layout(tmp_path):
    a = train(tiny(steps=256, **{"runtime.env_processes": 2}), tmp_path / "a", progress=False)
    b = train(tiny(steps=256), tmp_path / "b", progress=False)  # every env in the trainer
    c = train(tiny(steps=256, seed=1), tmp_path / "c", progress=False)
    pa, pb, pc = (PolicyFile.load(r / "policy.pt") for r in (a, b, c))
    for k in pa.state_dict:
        np.testing.assert_array_equal(pa.state_dict[k], pb.state_dict[k])
    assert not np.array_equal(pa.state_dict["0.weight"], pc.state_dict["0.weight"])


# -- export -----------------------------------------------------------------------------------
def test_export_round_trip_matches_sb3_in_the_drake_diagram(tmp_path):
    from stable_baselines3 import PPO

    from ferl_drake.diagram import build_diagram

    scale = [0.2, 0.3, 0.4, 0.5]
    run = train(tiny("ferl_varied", steps=256, **{"env.joint_scale": scale,
                                                  "feedforward.double_stance_fraction": 0.1}),
                tmp_path / "run", progress=False)
    ckpt = latest_checkpoint(run)
    pf = export_checkpoint(ckpt, tmp_path / "p.pt")
    assert pf.action_scale["joint"] == scale and pf.model == "ranger_max_v2"
    assert pf.feedforward_params.double_stance_fraction == 0.1  # what the envs stepped with
    config = load_config(run / "config.yaml").replace(**{"runtime.fast_path": False,
                                                         "runtime.env_processes": 1})
    norm = build_venv(config, 0)
    model = build_model(config, norm)
    load_into(ckpt, model, norm)
    norm.close()
    assert isinstance(model, PPO)
    # the std training acted with travels in the file (analysis/action_noise.py reads it)
    np.testing.assert_allclose(pf.meta["action_std"],
                               model.policy.log_std.exp().detach().numpy(), rtol=1e-6)
    assert PolicyFile.load(tmp_path / "p.pt").meta["action_std"] == pf.meta["action_std"]

    fd = build_diagram("ferl_varied", feedback=tmp_path / "p.pt")
    assert fd.action_scale.joint == tuple(scale)  # the scale it was trained with
    assert fd.feedforward.params.double_stance_fraction == 0.1
    ctx = fd.create_context()
    sim = fd.simulator(ctx)
    sim.Initialize()
    policy_ctx = fd.feedback.GetMyContextFromRoot(ctx)
    worst = 0.0
    for k in range(1, 60):
        obs = fd.feedback.observation(policy_ctx)
        drake_action = fd.feedback.get_output_port().Eval(policy_ctx)
        sb3_action, _ = model.predict(norm.normalize_obs(obs[None]), deterministic=True)
        worst = max(worst, np.abs(np.clip(sb3_action[0], -1, 1) - drake_action).max())
        sim.AdvanceTo(k * 0.01)
    assert worst < 1e-5


def test_export_errors_name_the_problem(tmp_path):
    with pytest.raises(PolicyFileError, match="checkpoint not found"):
        export_checkpoint(tmp_path / "nothing", tmp_path / "p.pt")
    ck = tmp_path / "checkpoints" / "step_000000256"
    ck.mkdir(parents=True)
    with pytest.raises(PolicyFileError, match="state.json is missing"):
        export_checkpoint(ck, tmp_path / "p.pt")
    (ck / "model.zip").write_bytes(b"garbage")  # an SB3 checkpoint of the old format
    (ck / "state.json").write_text('{"timesteps": 256}')
    with pytest.raises(PolicyFileError, match="SB3 zip of an older ferl_drake"):
        export_checkpoint(ck, tmp_path / "p.pt")
    assert not (tmp_path / "p.pt").exists()


# -- evaluation -------------------------------------------------------------------------------
def test_evaluation_of_the_feedforward_alone_counts_its_fall_and_steps():
    """A policy that outputs zero is the feedforward alone: it falls at ~1.6 s (docs/model.md)
    after lifting its feet alternately."""
    from conftest import random_policy

    from ferl_drake.evaluation.evaluate import evaluate

    pf = random_policy(act_dim=8, case="ferl_fixed")
    pf.state_dict = {k: np.zeros_like(v) for k, v in pf.state_dict.items()}
    ev = evaluate(pf, episodes=2)
    assert ev.fall_rate == 1.0
    assert 140 <= ev.mean_length <= 180
    assert ev.mean_t_step == pytest.approx(0.4)
    assert ev.alternation == 1.0 and min(ev.touchdowns_per_s) > 0
    assert 0 < ev.touchdowns_per_stride < 2  # lifts alternate: no foot lands twice a stride
    assert ev.mean_return == pytest.approx(ev.mean_length, rel=0.5)  # ~1 per step upright
    # deterministic (assert_equal: NaN equals NaN, as the steady speed of falls is)
    np.testing.assert_equal(evaluate(pf, episodes=2).to_dict(), ev.to_dict())


def test_train_case_means_the_shipped_config_of_the_case(monkeypatch, tmp_path):
    """`ferl train --case ferl_varied` trains configs/ferl_varied.yaml (one-tick double stance),
    not the dataclass defaults, also where the checkout's configs/ is absent (an installed
    package: ferl_drake.configs)."""
    from ferl_drake import cli, resources
    from ferl_drake.training.config import load_config

    shipped = load_config(resources.configs_dir() / "ferl_varied.yaml")
    assert shipped.feedforward.double_stance_fraction == 0.0
    assert shipped.feedforward != TrainConfig(case="ferl_varied").feedforward
    args = cli._parser().parse_args(["train", "--case", "ferl_varied", "--steps", "1",
                                     "--out", str(tmp_path / "run")])
    config = cli.train_config(args)
    assert config.feedforward == shipped.feedforward and config.max_steps == 1
    monkeypatch.setattr(resources, "_CONFIGS", tmp_path / "no_checkout")
    assert resources.configs_dir() != tmp_path / "no_checkout"
    assert cli.train_config(args).feedforward == shipped.feedforward
    for case in ("rl", "ferl_fixed"):
        args.case = case
        assert cli.train_config(args).case == case


def test_the_plant_step_travels_from_the_config_to_the_envs_and_the_policy_file(tmp_path):
    """env.plant_step (the robust candidate G): the training envs step the plant at it while
    the control period stays 0.01 s, the exported file makes the env and the diagram do the
    same, and a step that does not divide the control period is refused."""
    from ferl_drake.diagram import build_diagram
    from ferl_drake.env import RangerMaxEnv

    config = tiny("ferl_fixed", steps=256, **{"env.plant_step": 0.0025,
                                             "runtime.fast_path": False})
    norm = build_venv(config, 0)
    env = norm.venv.local.envs[0].unwrapped
    assert env.fd.plant.time_step() == 0.0025
    norm.close()

    run = train(config, tmp_path / "run", progress=False)
    pf = export_checkpoint(latest_checkpoint(run), tmp_path / "p.pt")
    assert pf.plant_options.time_step == 0.0025
    assert pf.trained_setting.plant.time_step == 0.0025
    assert pf.trained_setting.control_period == 0.01
    assert build_diagram("ferl_fixed", feedback=tmp_path / "p.pt").plant.time_step() == 0.0025

    def rollout(env):
        obs, _ = env.reset(seed=0)
        for _ in range(50):
            obs, *_ = env.step(env.policy_action(obs))
        return obs, env.context.get_time()

    fine, t = rollout(RangerMaxEnv(policy=PolicyFile.load(tmp_path / "p.pt")))
    assert t == pytest.approx(0.5)  # 50 control steps of 0.01 s, 200 plant steps
    coarse, _ = rollout(RangerMaxEnv(policy=pf, plant_options=dataclasses.replace(
        pf.plant_options, time_step=0.01)))
    assert np.abs(fine - coarse).max() > 1e-4  # the finer plant is other physics

    for bad, match in ((0.003, "divide the control period"), (0.02, "divide the control"),
                       (0.0, "positive"), (1e-320, "positive"),
                       (float("nan"), "finite")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**{"env.plant_step": bad})


def test_plant_steps_are_dealt_over_the_training_envs_and_the_file_keeps_plant_step(tmp_path):
    """env.plant_steps (the robust candidate I): env i steps its plant at plant_steps[i mod
    len], while the exported file keeps env.plant_step, the plant it is judged in."""
    config = tiny("ferl_fixed", steps=256, **{"env.plant_steps": [0.01, 0.005, 0.0025],
                                             "runtime.n_envs": 4, "runtime.fast_path": False})
    norm = build_venv(config, 0)
    steps = [e.unwrapped.fd.plant.time_step() for e in norm.venv.local.envs]
    norm.close()
    assert steps == [0.01, 0.005, 0.0025, 0.01]
    run = train(config, tmp_path / "run", progress=False)
    pf = export_checkpoint(latest_checkpoint(run), tmp_path / "p.pt")
    assert pf.plant_options.time_step == 0.01 == pf.trained_setting.plant.time_step
    assert TrainConfig().env_plant_options() == [TrainConfig().plant_options()] * 16
    for bad, match in (([0.01, 0.003], "plant_steps must be steps that divide"),
                       ([0.02], "plant_steps must be steps that divide"),
                       ([0.0], "plant_steps must be steps that divide"),
                       ([0.01] * 17, "17 steps for 16 envs"), (["x"], "must be a number")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**{"env.plant_steps": bad})


def test_env_first_lift_reaches_every_training_env_and_bad_values_are_named():
    """env.first_lift (the robust candidate J): each training env starts its episodes with
    either lift; "left" (the default) is the paper's; anything else is one line naming it."""
    config = tiny("ferl_varied", steps=256, **{"env.first_lift": "random", "runtime.n_envs": 2,
                                              "runtime.fast_path": False})
    norm = build_venv(config, 0)
    envs = [e.unwrapped for e in norm.venv.local.envs]
    norm.close()
    assert [e.first_lift for e in envs] == ["random", "random"]
    assert TrainConfig().env.first_lift == "left"
    for case, changes, match in (
            ("ferl_varied", {"env.first_lift": "both"}, "env.first_lift must be left, right or"),
            ("ferl_varied", {"env.first_lift": 3}, "first_lift"),
            ("rl", {"env.first_lift": "random"}, "rl case has no feedforward"),
            ("ferl_varied", {"env.first_lift": "right", "env.robot": "quadruped"},
             "Ranger Max's")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig(case=case).replace(**changes)


def test_the_ramp_and_the_plant_steps_combine_in_every_training_env():
    """The combination D + I (configs/ferl_varied_robust_ramp_plants.yaml): each env keeps its
    own plant step and every one ramps T_step; neither change overrides the other."""
    config = tiny("ferl_varied", steps=256, **{"env.plant_steps": [0.01, 0.005],
                                              "env.t_step_ramp": 2.0, "runtime.n_envs": 2,
                                              "runtime.fast_path": False})
    norm = build_venv(config, 0)
    envs = [e.unwrapped for e in norm.venv.local.envs]
    norm.close()
    assert [e.fd.plant.time_step() for e in envs] == [0.01, 0.005]
    assert [e.fd.action_scale.t_step_ramp for e in envs] == [2.0, 2.0]


def test_frictions_are_dealt_over_the_training_envs_and_the_file_keeps_the_nominal_plant(
        tmp_path):
    """env.frictions (the robust candidate K): env i's soles meet the ground at
    frictions[i mod len] (the μ the plant's contact solve combines from sole and ground),
    while the exported file keeps the nominal plant it is judged in."""
    from conftest import felt_friction

    config = tiny("ferl_fixed", steps=256, **{"env.frictions": [0.5, 1.8, 1.0],
                                             "runtime.n_envs": 4, "runtime.fast_path": False})
    assert [p.time_step for p in config.env_plant_options()] == [0.01] * 4
    norm = build_venv(config, 0)
    felt = [round(felt_friction(e.unwrapped.fd), 9) for e in norm.venv.local.envs]
    norm.close()
    assert felt == [0.5, 1.8, 1.0, 0.5]
    run = train(config, tmp_path / "run", progress=False)
    pf = export_checkpoint(latest_checkpoint(run), tmp_path / "p.pt")
    assert pf.plant_options.effective_friction is None
    assert pf.trained_setting.plant == TrainConfig().plant_options()
    for bad, match in (([0.0], "frictions must be foot–ground μ in"),
                       ([2.0], "frictions must be foot–ground μ in"),
                       ([float("nan")], r"frictions\[0\] must be finite"),
                       ([1.0] * 17, "17 values for 16 envs"), (["x"], "must be a number")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**{"env.frictions": bad})
    with pytest.raises(ConfigError, match="frictions is Ranger Max's"):
        TrainConfig().replace(**{"env.robot": "quadruped", "env.frictions": [0.6]})


def test_a_speed_cap_reaches_every_training_env_and_bad_ones_are_named():
    """env.speed_cap (candidate L) is each training env's reward cap, Ranger Max's and a spec
    robot's; 0 is the paper's uncapped reward."""
    for extra in ({}, {"env.robot": "quadruped"}):
        config = tiny("ferl_fixed", **{"env.speed_cap": 2.5, "runtime.fast_path": False,
                                       **extra})
        norm = build_venv(config, 0)
        caps = [e.unwrapped.speed_cap for e in norm.venv.local.envs]
        norm.close()
        assert caps == [2.5] * 4
    assert TrainConfig().env.speed_cap == 0
    for bad, match in ((-1.0, "speed_cap must be 0"), (21.0, "speed_cap must be 0"),
                       (float("inf"), "speed_cap"), ("x", "must be a number")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**{"env.speed_cap": bad})


def test_the_annealed_action_noise_follows_its_schedule_and_is_not_learned(tmp_path):
    """hyperparameters.action_std_final (candidate M): the std is init_action_std until the
    decay starts, then log-linear to the final value at max_steps, set before each rollout
    and never moved by the updates; 0 leaves SB3's learned std alone."""
    from ferl_drake.training.checkpoint import read_checkpoint

    config = tiny("ferl_fixed", steps=768, **{"hyperparameters.action_std_final": 0.1,
                                             "hyperparameters.action_std_decay_start": 256})
    init = config.network_settings.init_action_std
    assert config.action_std(0) == config.action_std(256) == pytest.approx(init)
    assert config.action_std(512) == pytest.approx(init * (0.1 / init) ** 0.5)
    assert config.action_std(768) == config.action_std(10**6) == pytest.approx(0.1)
    assert TrainConfig().action_std(0) is None  # off by default: Table 1's learned std
    run = train(config, tmp_path / "run", progress=False)
    stds = {}
    for folder in sorted((run / "checkpoints").glob("step_*")):
        _, payload, _ = read_checkpoint(folder)
        stds[int(folder.name.split("_")[1])] = payload["policy"]["log_std"].exp().numpy()
    # a checkpoint at step t holds the std of the rollout that started at t (or before it)
    np.testing.assert_allclose(stds[768], config.action_std(512), rtol=1e-6)
    np.testing.assert_allclose(stds[512], config.action_std(512), rtol=1e-6)
    for bad, match in (({"hyperparameters.action_std_final": 0.5}, "action_std_final must be"),
                       ({"hyperparameters.action_std_final": -0.1}, "action_std_final must be"),
                       ({"hyperparameters.action_std_decay_start": 8_000_000},
                        "action_std_decay_start must be in")):
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**{"hyperparameters.action_std_final": 0.1, **bad})


def test_the_drifting_quaternion_is_a_training_setting_its_file_records(tmp_path):
    """env.unit_quaternion: false trains in the physics before the mend (Drake #14800, the
    seed-spread diagnostic): every env's simulator leaves the quaternion's norm alone, and
    the exported file records it, so it runs as trained and never counts as trained mended."""
    config = tiny("ferl_varied", steps=256, **{"env.unit_quaternion": False,
                                              "runtime.n_envs": 2, "runtime.fast_path": False})
    assert [p.unit_quaternion for p in config.env_plant_options()] == [False, False]
    norm = build_venv(config, 0)
    fds = [e.unwrapped.fd for e in norm.venv.local.envs]
    norm.close()
    assert [fd.simulator(fd.create_context()).renormalizes for fd in fds] == [False, False]
    run = train(config, tmp_path / "run", progress=False)
    pf = export_checkpoint(latest_checkpoint(run), tmp_path / "p.pt")
    assert pf.plant_options.unit_quaternion is False and not pf.trained_mended
    assert TrainConfig().plant_options().unit_quaternion is True  # the default: mended
    with pytest.raises(ConfigError, match="unit_quaternion"):
        TrainConfig().replace(**{"env.unit_quaternion": "no"})
