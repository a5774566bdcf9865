"""Training another robot with the project's trainer: `ferl train` with env.robot, its policy
file carrying the spec, and the errors a mixed-up config or policy gets."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ferl_drake.control.policy import PolicyFile, PolicyFileError
from ferl_drake.resources import robot_spec
from ferl_drake.robot_env import RobotEnv
from ferl_drake.training.config import ConfigError, TrainConfig, load_config
from ferl_drake.training.train import train

CONFIGS = Path(__file__).parents[1] / "configs"


def tiny_robot(case="ferl_varied", **more):
    changes = {"case": case, "max_steps": 512, "env.robot": "quadruped", "env.joint_scale": [],
               "runtime.n_envs": 4, "runtime.env_processes": 2, "runtime.torch_threads": 1,
               "runtime.checkpoint_interval": 256, "hyperparameters.buffer_size": 256,
               "hyperparameters.batch_size": 64, "network_settings.hidden_units": 32,
               "network_settings.num_layers": 2}
    changes.update(more)
    return TrainConfig().replace(**changes)


@pytest.fixture(scope="module")
def quadruped_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("q") / "run"
    train(tiny_robot(), out, progress=False, quiet=True)
    return out


def test_the_quadruped_trains_and_its_policy_runs_where_it_was_trained(quadruped_run):
    pf = PolicyFile.load(quadruped_run / "policy.pt")
    spec = robot_spec("quadruped")
    assert pf.robot_spec == spec and pf.case == "ferl_varied"
    assert (pf.obs_dim, pf.act_dim) == (spec.observation_size, len(spec.joints) + 1)
    env = RobotEnv(policy=pf)
    assert env.spec_ == spec and env.case.name == "ferl_varied"
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        a = env.policy_action(obs)
        assert a.shape == (13,) and np.all(np.abs(a) <= 1)
        obs, *_ = env.step(a)
    # the file's actor is the trained network: the same action from a rebuilt MLP
    with __import__("torch").inference_mode():
        want = pf.build_mlp()(__import__("torch").from_numpy(pf.normalize(obs))).numpy()
    assert np.allclose(env.policy_action(obs), np.clip(want, -1, 1), atol=1e-6)


def test_a_quadruped_policy_is_refused_by_the_ranger_max_env(quadruped_run):
    from ferl_drake.env import RangerMaxEnv

    with pytest.raises(PolicyFileError, match="trained on the robot 'quadruped'"):
        RangerMaxEnv(policy=quadruped_run / "policy.pt")
    with pytest.raises(ValueError, match="case 'ferl_varied', not 'rl'"):
        RobotEnv(policy=quadruped_run / "policy.pt", case="rl")

@pytest.mark.parametrize("command", [["evaluate", "POLICY", "--episodes", "1", "--variant",
                                      "sap"],
                                     ["demo", "--policy", "POLICY", "--out", "OUT"]])
def test_the_ranger_max_commands_name_a_quadruped_policy_and_write_nothing(
        quadruped_run, tmp_path, command):
    out = tmp_path / "out"
    args = [str(quadruped_run / "policy.pt") if a == "POLICY" else str(out) if a == "OUT"
            else a for a in command]
    r = subprocess.run([sys.executable, "-m", "ferl_drake.cli", *args], capture_output=True,
                       text=True, timeout=120)
    lines = [x for x in r.stderr.strip().splitlines() if not x.startswith("INFO:drake")]
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert "quadruped" in lines[0] and "Ranger Max" in lines[0]
    assert not out.exists()


def test_ferl_evaluate_runs_the_protocol_on_a_quadruped_policy(quadruped_run, tmp_path):
    import json

    out = tmp_path / "ev.json"
    r = subprocess.run([sys.executable, "-m", "ferl_drake.cli", "evaluate",
                        str(quadruped_run / "policy.pt"), "--episodes", "2", "--no-progress",
                        "--json", str(out)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    ev = json.loads(out.read_text())
    assert ev["robot"] == "quadruped" and ev["episodes"] == 2 and ev["seed"] == 10_000
    assert sum(ev["gaits"].values()) == 2 and 0 <= ev["falls"] <= 2
    assert ev["falls_ci"][0] <= ev["falls"] / 2 <= ev["falls_ci"][1]
    assert 0.12 <= ev["mean_t_step"] <= 0.4  # the spec's T_step range
    assert "falls" in r.stdout and "quadruped" in r.stdout


def test_the_episode_gait_of_four_feet_is_hildebrands_class():
    from ferl_drake.evaluation.robot import episode_gait

    t = np.arange(600) * 0.01
    phase = (t / 0.5) % 1.0  # a 0.5 s stride

    def foot(offset, duty=0.6):
        return ((phase - offset) % 1.0) < duty

    trot = np.stack([foot(0.0), foot(0.5), foot(0.5), foot(0.0)], axis=1)
    pace = np.stack([foot(0.0), foot(0.5), foot(0.0), foot(0.5)], axis=1)
    vx = np.full(600, 1.0)
    assert episode_gait(trot, vx, fell=False) == "trot"
    assert episode_gait(pace, vx, fell=False) == "pace"
    assert episode_gait(trot, vx, fell=True) == "fall"
    assert episode_gait(trot[:150], vx[:150], fell=False) == "too short"
    # A body other than the feet on the ground in >= 20 % of the ticks after the first second
    # is a drag whatever the feet do (the quadruped's rl seed 0 crawls on its torso); a foot
    # that never steps is "stand" only when the robot does not move.
    body = np.zeros(600, bool)
    body[100:200] = True  # 100 of the 500 ticks after the first second
    assert episode_gait(trot, vx, fell=False, body=body) == "drag"
    body[100] = False
    assert episode_gait(trot, vx, fell=False, body=body) == "trot"
    body[:100] = True  # the start from rest is left out
    assert episode_gait(trot, vx, fell=False, body=body) == "trot"
    lame = trot.copy()
    lame[:, 2:] = False  # the hind feet never touch down
    assert episode_gait(lame, vx, fell=False) == "irregular"
    assert episode_gait(lame, np.full(600, 0.05), fell=False) == "stand"


def test_the_episode_footfalls_count_strides_per_feedforward_cycle():
    """A trot that follows a 0.5 s state machine makes one stride per cycle; the same feet
    landing once per state (a 0.25 s stride) make two; the phases average on the circle."""
    from ferl_drake.evaluation.robot import episode_footfalls, mean_footfalls

    t = np.arange(800) * 0.01
    k_p = np.where((t % 0.75) < 0.5, 0, 2)

    def feet(stride, offsets, duty=0.6):
        phase = (t / stride) % 1.0
        return np.stack([((phase - o) % 1.0) < duty for o in offsets], axis=1)

    follow = episode_footfalls(feet(0.75, (0.0, 0.5, 0.5, 0.0)), k_p, fell=False)
    assert follow["period"] == pytest.approx(0.75, abs=0.011)
    assert follow["strides_per_cycle"] == pytest.approx(1.0, abs=0.02)
    assert follow["phase"] == pytest.approx([0.0, 0.5, 0.5, 0.0], abs=0.02)
    assert follow["duty"] == pytest.approx([0.6] * 4, abs=0.02)
    hop = episode_footfalls(feet(0.375, (0.0, 0.95, 0.9, 0.9)), k_p, fell=False)
    assert hop["strides_per_cycle"] == pytest.approx(2.0, abs=0.05)
    assert episode_footfalls(feet(0.75, (0.0,) * 4), k_p, fell=True) is None
    assert episode_footfalls(feet(0.75, (0.0,) * 4), None, fell=False)["strides_per_cycle"] \
        is None  # rl: no state machine to count
    lead = episode_footfalls(feet(0.75, (0.0, 0.05, 0.0, 0.0)), k_p, fell=False)
    lag = episode_footfalls(feet(0.75, (0.0, 0.95, 0.0, 0.0)), k_p, fell=False)
    m = mean_footfalls([lead, None, lag])
    assert m["episodes"] == 2 and min(m["phase"][1], 1 - m["phase"][1]) < 0.01  # not 0.5
    assert m["strides_per_cycle"] == pytest.approx(1.0, abs=0.02)
    assert mean_footfalls([None]) is None


def test_the_shipped_quadruped_configs_are_table_1_on_the_quadruped():
    for case in ("rl", "ferl_fixed", "ferl_varied"):
        c = load_config(CONFIGS / f"quadruped_{case}.yaml")
        assert c.case == case and c.env.robot == "quadruped" and c.max_steps == 8e6
        assert c.hyperparameters == TrainConfig().hyperparameters
        assert c.robot_spec() == robot_spec("quadruped")


@pytest.mark.parametrize("changes, match", [
    ({"env.joint_scale": [0.3] * 4}, r"leave \['env.joint_scale'\] at their defaults"),
    ({"feedforward.double_stance_fraction": 0.0}, r"leave \['feedforward'\]"),
    ({"env.robot": "hexapod"}, "no shipped robot spec 'hexapod'"),
    ({"env.robot": "/nonexistent/robot.yaml"}, "robot spec not found"),
])
def test_a_robot_config_that_mixes_in_ranger_max_settings_is_named(changes, match):
    with pytest.raises(ConfigError, match=match):
        tiny_robot(**changes)


def test_a_robot_policy_whose_sizes_do_not_fit_its_spec_is_refused(quadruped_run, tmp_path):
    import dataclasses

    pf = PolicyFile.load(quadruped_run / "policy.pt")
    bad = dataclasses.replace(pf, robot=dict(pf.robot, joints=pf.robot["joints"][:-1]))
    with pytest.raises(PolicyFileError):
        bad.save(tmp_path / "bad.pt")
    bad = dataclasses.replace(pf, setting={"case": "ferl_varied"})
    with pytest.raises(PolicyFileError, match="no Ranger Max setting"):
        bad.save(tmp_path / "bad.pt")
    assert not (tmp_path / "bad.pt").exists()


def test_the_quadruped_return_map_is_its_recorded_loop(quadruped_run):
    """The map from recorded section k gives recorded section k + 1 to ≤ 1e-9, in the
    recorded time, with the tick counts of the four feedforward states."""
    from ferl_drake.gait.robot_dynamics import RobotReturnMap, closed_loop, record_robot

    rd = closed_loop(quadruped_run / "policy.pt")
    r = record_robot(rd, 4.0, seed=1)
    P = RobotReturnMap(rd)
    states, enter = P.section_states_from_record(r, after=1.0)
    assert states.shape[1] == P.size == 4 + 12 + 18
    for i in range(3):
        x1, T = P(states[i])
        assert np.abs(x1 - states[i + 1]).max() <= 1e-9
        assert T == pytest.approx(r.t[enter[i + 1]] - r.t[enter[i]], abs=1e-9)
        assert len(P.last_piece) == 4 and sum(P.last_piece) == round(T / 0.01)


def test_ferl_analyze_answers_for_a_quadruped_policy(quadruped_run, tmp_path):
    """A short rollout: the gait from four feet, an orbit or each period's named outcome,
    the Lyapunov exponent with its interval, and the gait diagram."""
    import json

    from ferl_drake.gait.robot_dynamics import analyze_robot

    s = analyze_robot(quadruped_run / "policy.pt", tmp_path / "a", seconds=8.0, ks=(1, 2),
                      orbit_evaluations=60)
    saved = json.loads((tmp_path / "a" / "analysis.json").read_text())
    assert saved["robot"] == "quadruped" and saved["gait"] == s["gait"]
    assert (tmp_path / "a" / "gait_diagram.png").stat().st_size > 5000
    assert s["sections"] >= 8 and len(s["footfalls"]["duty"]) == 4
    for o in s["orbits"]:
        assert o["outcome"] in ("found", "NoCrossing", "BudgetExhausted", "PieceChanged",
                                "Stalled")
        assert o["found"] == (o["outcome"] == "found") and np.isfinite(o["residual"])
    lam = s["lyapunov"]
    assert "error" in lam or lam["interval"][0] <= lam["per_second"] <= lam["interval"][1]
    assert s["verdict"] in ("periodic orbit", "chaotic", "no orbit")


def test_a_quadruped_policy_enters_the_manifest_under_its_robot(quadruped_run, tmp_path):
    """Shipped as quadruped_<case>_s<seed>_<N>M, its manifest entry names the spec's model
    and the robot's group (the Ranger Max fields of its file stay default)."""
    import shutil

    from conftest import analysis_script

    path = tmp_path / "quadruped_ferl_varied_s0_8M.pt"
    shutil.copy2(quadruped_run / "policy.pt", path)
    e = analysis_script("policy_manifest").entry_of(path)
    assert (e.case, e.model, e.group, e.seed, e.milestone) == (
        "ferl_varied", robot_spec("quadruped").model, "quadruped v1", 0, "8M")
    # its milestone is shipped from a checkpoint (analysis/ship_run.py): the spec travels too
    from ferl_drake.training.export import export_checkpoint

    ckpt = sorted((quadruped_run / "checkpoints").glob("step_*"))[0]
    pf = export_checkpoint(ckpt, tmp_path / "quadruped_ferl_varied_s0_2.4M.pt")
    assert pf.robot_spec == robot_spec("quadruped") and pf.case == "ferl_varied"


def test_a_robot_policy_in_a_finer_plant_acts_once_a_control_tick_as_in_the_env(quadruped_run):
    """env.plant_step on another robot: its diagram's policy holds each action over the plant
    steps of a control period, as the env does, so the closed loops agree."""
    import dataclasses

    from ferl_drake.control.policy import NeuralPolicy
    from ferl_drake.gait.robot_dynamics import closed_loop

    pf = PolicyFile.load(quadruped_run / "policy.pt")
    pf.plant = dataclasses.asdict(dataclasses.replace(pf.plant_options, time_step=0.0025))
    env = RobotEnv(policy=pf, init_noise=0.0)
    obs, _ = env.reset(seed=0)
    env_obs, policy = [obs], NeuralPolicy(pf)  # float64 actions, as the diagram's
    for _ in range(40):
        obs, *_ = env.step(policy.act(obs))
        env_obs.append(obs)
    rd = closed_loop(pf)
    assert rd.plant.time_step() == 0.0025
    ctx = rd.diagram.CreateDefaultContext()
    rd.plant.SetPositions(rd.plant.GetMyMutableContextFromRoot(ctx), rd.start_positions())
    sim = rd.simulator(ctx)
    sim.Initialize()
    port = rd.diagram.GetOutputPort("observation")
    diag_obs = [port.Eval(ctx).copy()]
    for k in range(1, 41):
        sim.AdvanceTo(k * 0.01)
        diag_obs.append(port.Eval(ctx).copy())
    np.testing.assert_allclose(np.array(diag_obs), np.array(env_obs), atol=1e-9)
