from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from conftest import closed_loop_observations, env_observations, random_policy

import ferl_drake
from ferl_drake.control.feedforward import FeedforwardParams
from ferl_drake.control.policy import NeuralPolicy, PolicyFile, PolicyFileError
from ferl_drake.diagram import ActionScale, build_diagram


def test_save_load_round_trip(tmp_path):
    pf = random_policy()
    path = tmp_path / "p.pt"
    pf.save(path)
    back = PolicyFile.load(path)
    obs = np.random.default_rng(0).normal(size=28)
    np.testing.assert_array_equal(NeuralPolicy(pf).act(obs), NeuralPolicy(back).act(obs))
    assert not list(tmp_path.glob("*.tmp"))  # atomic write leaves no temp file


def test_policy_system_is_normalize_mlp_clip():
    pf = random_policy(act_dim=8, case="ferl_fixed")
    obs = np.random.default_rng(1).normal(size=28) * 3
    n = np.clip((obs - pf.obs_mean) / np.sqrt(pf.obs_var + pf.epsilon), -10, 10)
    x = torch.as_tensor(n, dtype=torch.float64)
    sd = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in pf.state_dict.items()}
    h = torch.tanh(sd["0.weight"] @ x + sd["0.bias"])
    h = torch.tanh(sd["2.weight"] @ h + sd["2.bias"])
    expected = np.clip((sd["4.weight"] @ h + sd["4.bias"]).numpy(), -1, 1)
    np.testing.assert_allclose(NeuralPolicy(pf).act(obs), expected, atol=1e-12)


def test_closed_loop_diagram_reproduces_the_env():
    """The policy inside the Drake diagram and the policy driving the Gymnasium env see the
    same observations and take the same actions."""
    pf = random_policy(seed=3)
    env = gym.make(ferl_drake.ENV_ID, case="ferl_varied").unwrapped
    env_obs = env_observations(env, pf, 80)

    _, diag_obs = closed_loop_observations("ferl_varied", pf, env._q_start, 80)
    np.testing.assert_allclose(diag_obs, env_obs, atol=1e-9)


def test_policy_file_carries_the_action_scale_it_was_trained_with(tmp_path):
    scale = ActionScale(joint=(0.1, 0.2, 0.3, 0.4))
    pf = random_policy(seed=3)
    pf.action_scale = scale.to_dict()
    pf.save(tmp_path / "p.pt")
    pf = PolicyFile.load(tmp_path / "p.pt")
    fd = build_diagram("ferl_varied", feedback=pf)
    assert fd.action_scale == scale
    D = fd.diagram.GetSubsystemByName("action_scale").D()
    np.testing.assert_array_equal(np.diag(D)[:8], np.tile(scale.joint, 2))
    with pytest.raises(ValueError, match="differs from the"):
        build_diagram("ferl_varied", feedback=pf, action_scale=ActionScale())

    # The env given the file's scale follows the diagram; the default scale does not.
    def rollout(env_scale):
        env = gym.make(ferl_drake.ENV_ID, case="ferl_varied", action_scale=env_scale).unwrapped
        obs, _ = env.reset(seed=0, options={"init_noise": 0.0})
        policy = NeuralPolicy(pf)
        for _ in range(30):
            obs, *_ = env.step(policy.act(obs))
        return obs
    ctx = fd.diagram.CreateDefaultContext()
    fd.plant.SetPositions(fd.plant.GetMyMutableContextFromRoot(ctx), fd.start_positions())
    sim = fd.simulator(ctx)
    sim.Initialize()
    sim.AdvanceTo(0.3)
    diag = fd.diagram.GetOutputPort("observation").Eval(ctx)
    np.testing.assert_allclose(rollout(pf.action_scale), diag, atol=1e-9)
    assert np.abs(rollout(None) - diag).max() > 1e-3


def test_action_scale_mapping_errors_name_the_problem():
    assert ActionScale.from_dict(ActionScale(joint=(1, 2, 3, 4)).to_dict()).joint == (1, 2, 3, 4)
    assert ActionScale.from_dict({}) == ActionScale()
    with pytest.raises(ValueError, match="unknown action scale keys \\['jiont'\\]"):
        ActionScale.from_dict({"jiont": [1, 1, 1, 1]})
    for bad in ({"joint": [0.3, 0.3, 0.3]}, {"joint": [0.3, -0.3, 0.3, 0.3]},
                {"joint": [0.3, 0.3, 0.3, 1e9]}, {"t_step_range": [0.6, 0.2]},
                {"fixed_t_step": float("inf")}):
        with pytest.raises(ValueError, match="4 joint scales, a fixed_t_step"):
            ActionScale.from_dict(bad)
    for bad in ({"joint": "0.3"}, {"joint": ["a", 1, 1, 1]}, {"fixed_t_step": "0.4"},
                {"joint": [True, 1, 1, 1]}, "joint"):
        with pytest.raises(ValueError, match="action scale"):
            ActionScale.from_dict(bad)


def test_missing_corrupt_and_mismatched_policy_files(tmp_path):
    with pytest.raises(PolicyFileError, match="not found"):
        PolicyFile.load(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a torch file")
    with pytest.raises(PolicyFileError, match="not readable"):
        PolicyFile.load(bad)
    other = tmp_path / "other.pt"
    torch.save({"weights": 1}, other)
    with pytest.raises(PolicyFileError, match="is not a ferl_drake.policy.v2 file"):
        PolicyFile.load(other)
    nan_weights = random_policy()
    nan_weights.state_dict["0.weight"][0, 0] = np.nan
    with pytest.raises(PolicyFileError, match="weights contain NaN"):
        nan_weights.save(tmp_path / "nan.pt")  # checked before anything is written
    assert not (tmp_path / "nan.pt").exists()
    wrong_case = random_policy(act_dim=8)
    wrong_case.case = "ferl_varied"
    with pytest.raises(PolicyFileError, match="case 'ferl_varied' does not have 8 actions"):
        wrong_case.validate()
    negative_var = random_policy()
    negative_var.obs_var = -np.ones(28)
    with pytest.raises(PolicyFileError, match="variances >= 0"):
        negative_var.validate()

    wrong_obs = random_policy()
    wrong_obs.obs_dim = 30
    with pytest.raises(PolicyFileError, match="observation size 30 does not match"):
        wrong_obs.validate()
    wrong_stats = random_policy()
    wrong_stats.obs_mean = np.zeros(27)
    with pytest.raises(PolicyFileError, match="normalization statistics"):
        wrong_stats.validate()
    wrong_weights = random_policy()
    wrong_weights.hidden = (64, 64)
    with pytest.raises(PolicyFileError, match="weights do not fit"):
        wrong_weights.validate()
    with pytest.raises(ValueError, match="policy outputs 9 actions but case 'ferl_fixed'"):
        build_diagram("ferl_fixed", feedback=random_policy(act_dim=9, case=""))
    with pytest.raises(ValueError, match="trained for case 'ferl_fixed', not 'rl'"):
        build_diagram("rl", feedback=random_policy(act_dim=8, case="ferl_fixed"))


def test_torch_export_program_matches_the_policy_file(tmp_path):
    import json
    import subprocess
    import sys

    from ferl_drake.control.policy import NeuralPolicy

    shipped = Path(__file__).parents[1] / "models" / "policies" / "ferl_varied_v2_ds0_s2_8M.pt"
    out = tmp_path / "policy.pt2"
    r = subprocess.run([sys.executable, "-m", "ferl_drake.cli", "export", str(shipped),
                        str(out), "--format", "pt2"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    extra = {"ferl_drake.json": ""}
    module = torch.export.load(str(out), extra_files=extra).module()
    info = json.loads(extra["ferl_drake.json"])
    assert info["case"] == "ferl_varied" and info["act_dim"] == 9
    assert info["setting"]["model"] == "ranger_max_v2"  # what a runtime needs travels with it
    assert info["setting"]["feedforward"]["double_stance_fraction"] == 0.0
    import zipfile

    names = zipfile.ZipFile(out).namelist()
    assert names and all(n.startswith("policy/") and ".tmp" not in n for n in names), names[:3]
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporaries
    pf = PolicyFile.load(shipped)
    reference = NeuralPolicy(pf)
    rng = np.random.default_rng(0)
    obs = pf.obs_mean + rng.normal(size=(200, 28)) * np.sqrt(pf.obs_var) * 2  # some clipped
    got = module(torch.as_tensor(obs, dtype=torch.float32)).detach().numpy()
    want = np.stack([reference.act(o) for o in obs])
    assert np.abs(got - want).max() < 1e-5


def _sole_stiffness(fd) -> float:
    inspector = fd.scene_graph.model_inspector()
    foot = fd.plant.GetBodyByName("left_foot")
    (g, *_) = fd.plant.GetCollisionGeometriesForBody(foot)
    return inspector.GetProximityProperties(g).GetProperty("material", "point_contact_stiffness")


def test_policy_runs_on_the_robot_model_it_was_trained_on(tmp_path):
    """A file from before the model field was trained on model v1 (stiff soles); a new one
    names its model; env and diagram build that robot unless told otherwise."""
    pf = random_policy(seed=4)
    assert pf.model == "ranger_max_v2"
    old = tmp_path / "old.pt"
    pf.save(old)
    payload = torch.load(old, weights_only=True)
    del payload["model"]  # as written before the field existed
    torch.save(payload, old)
    loaded = PolicyFile.load(old)
    assert loaded.model == "ranger_max_v1" and loaded.model_path.name == "ranger_max_v1.sdf"
    env_old = gym.make(ferl_drake.ENV_ID, policy=loaded).unwrapped
    env_new = gym.make(ferl_drake.ENV_ID, policy=pf).unwrapped
    assert _sole_stiffness(env_old.fd) == pytest.approx(2e5)
    assert _sole_stiffness(env_new.fd) == pytest.approx(2e4)
    assert _sole_stiffness(build_diagram("ferl_varied", feedback=old)) == pytest.approx(2e5)
    told = gym.make(ferl_drake.ENV_ID, policy=loaded, model_path=pf.model_path).unwrapped
    assert _sole_stiffness(told.fd) == pytest.approx(2e4)
    loaded.save(tmp_path / "again.pt")  # the model is written explicitly from now on
    assert torch.load(tmp_path / "again.pt", weights_only=True)["model"] == "ranger_max_v1"
    pf.model = "ranger_max_v7"
    with pytest.raises(PolicyFileError, match="no shipped robot model 'ranger_max_v7'"):
        pf.save(tmp_path / "bad.pt")
    pf.model = "../../etc/passwd"
    with pytest.raises(PolicyFileError, match="letters, digits and _"):
        pf.validate()


def test_policy_steps_with_the_feedforward_it_was_trained_with(tmp_path):
    from ferl_drake.control.feedforward import FeedforwardParams, state_duration

    pf = random_policy(seed=5)
    assert pf.feedforward == {} and pf.feedforward_params == FeedforwardParams()
    pf.feedforward = {"double_stance_fraction": 0.1, "theta_up": [0.6, 1.2, 0.5]}
    pf.save(tmp_path / "ff.pt")
    loaded = PolicyFile.load(tmp_path / "ff.pt")
    params = loaded.feedforward_params
    assert params.double_stance_fraction == 0.1 and params.theta_up == (0.6, 1.2, 0.5)
    env = gym.make(ferl_drake.ENV_ID, policy=loaded).unwrapped
    assert env.fd.feedforward.params == params
    assert build_diagram("ferl_varied", feedback=loaded).feedforward.params == params
    # The machine really holds double stance for 0.1 T_step: k_p 0 → 1 → 2 in T_step·1.1.
    env.reset(seed=0)
    ks = []
    for _ in range(80):
        _, _, term, _, info = env.step(np.zeros(9, np.float32))  # T_step mid-range: 0.35 s
        ks.append(info["k_p"])
    t_step = env.fd.action_scale.t_step_range
    T = 0.5 * (t_step[0] + t_step[1])
    first_2 = ks.index(2)
    assert first_2 * 0.01 == pytest.approx(T + state_duration(1, T, params) - 0.01, abs=0.011)
    loaded.feedforward = {"double_stance_fraction": -1.0}
    with pytest.raises(PolicyFileError, match="feedforward: double_stance_fraction must be"):
        loaded.validate()
    loaded.feedforward = {"bogus": 1}
    with pytest.raises(PolicyFileError, match="the policy's feedforward"):
        loaded.validate()


def test_policy_names_parse_and_every_shipped_name_tells_its_file_truly():
    """The shipped naming (resources.parse_policy_name), and for each shipped policy file:
    its model and its setting tag are what the file steps, and untagged files step the
    shipped feedforward."""
    from ferl_drake.resources import (
        POLICY_SETTINGS,
        data_dir,
        in_shipped_group,
        parse_policy_name,
        policy_run_name,
    )

    assert parse_policy_name("ferl_varied_8M") == {
        "robot": None, "case": "ferl_varied", "model": "v1", "setting": None, "group": "v1",
        "seed": 0, "milestone": "8M", "steps": 8e6}
    q = parse_policy_name("quadruped_ferl_fixed_s2_8M")  # a shipped robot spec's policy
    assert (q["robot"], q["case"], q["group"], q["seed"]) == ("quadruped", "ferl_fixed",
                                                               "quadruped v1", 2)
    assert not in_shipped_group("quadruped_ferl_fixed_s2_8M")  # not the paper's robot
    with pytest.raises(ValueError, match="not a shipped policy name"):
        parse_policy_name("hexapod_rl_s0_8M")  # no such robot spec ships
    info = parse_policy_name("ferl_varied_v2_ds0_s1_2.4M")
    assert (info["group"], info["seed"], info["steps"]) == ("v2 ds0", 1, 2.4e6)
    assert parse_policy_name("rl_v2_s1_curves".removesuffix("_curves"))["milestone"] is None
    with pytest.raises(ValueError, match="not a shipped policy name"):
        parse_policy_name("ferl_varied_v2_dsx_s1_8M")
    # a policy's run: the stem its config, curves and record ship under
    assert policy_run_name("ferl_varied_v2_ds0_s1_8M") == "ferl_varied_v2_ds0_s1"
    assert policy_run_name("ferl_fixed_v2_s2_2.4M") == "ferl_fixed_v2_s2"
    assert policy_run_name("quadruped_rl_s2_8M") == "quadruped_rl_s2"
    with pytest.raises(ValueError, match="names a run, not a policy"):
        policy_run_name("ferl_varied_v2_ds0_s1")
    with pytest.raises(ValueError, match="not a shipped policy name"):
        policy_run_name("runs/ferl_varied_v2_ds0_s1/policy_8M")
    assert in_shipped_group("ferl_varied_v2_ds0_s2_8M") and in_shipped_group("rl_v2_s1_3.6M")
    assert not in_shipped_group("ferl_varied_v2_s0_8M") and not in_shipped_group("rl_8M")
    default = FeedforwardParams()
    shipped = sorted((data_dir() / "policies").glob("*.pt"))
    assert shipped
    for path in shipped:
        info, pf = parse_policy_name(path.stem), PolicyFile.load(path)
        if info["robot"]:  # a spec robot's file carries its spec, named as the file is
            assert pf.robot_spec.name == info["robot"], path
            continue
        assert pf.model == {"v1": "ranger_max_v1", "v2": "ranger_max_v2"}[info["model"]], path
        changes = POLICY_SETTINGS.get(info["setting"], {})
        for field in ("double_stance_fraction", "theta_down", "theta_up"):
            want = changes.get(f"feedforward.{field}", getattr(default, field))
            assert getattr(pf.feedforward_params, field) == pytest.approx(want), (path, field)


def test_the_diagram_holds_the_policy_action_over_a_control_period_of_finer_plant_steps():
    """A policy trained in a plant finer than the control period (env.plant_step) acts once a
    control tick in the env; its NeuralPolicy in the diagram holds its action as long, so the
    closed loops agree. Acting at every plant step instead is other control."""
    import dataclasses

    from ferl_drake.model import PlantOptions

    pf = random_policy(seed=3)
    pf.plant = dataclasses.asdict(PlantOptions(time_step=0.0025))
    env = gym.make(ferl_drake.ENV_ID, case="ferl_varied", plant_options=pf.plant_options).unwrapped
    assert env.fd.plant.time_step() == 0.0025
    env_obs = env_observations(env, pf, 60)
    fd, diag_obs = closed_loop_observations("ferl_varied", pf, env._q_start, 60)
    assert fd.plant.time_step() == 0.0025
    np.testing.assert_allclose(diag_obs, env_obs, atol=1e-9)

    policy = fd.diagram.GetSubsystemByName(fd.feedback.get_name())
    assert policy.period == pytest.approx(0.01)
    every_step = NeuralPolicy(pf)  # the PolicyFile's plain system acts at every plant step
    assert every_step.period is None
