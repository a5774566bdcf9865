"""Any robot through its spec: Ranger Max built from RANGER_MAX steps bit for bit as the
shipped env, shipped policies run unchanged on it, and a bad spec is named before anything
simulates."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import ferl_drake
from ferl_drake.env import RangerMaxEnv
from ferl_drake.robot import RANGER_MAX, SpecError, load_spec, ranger_max_spec, spec_to_dict
from ferl_drake.robot_env import RobotEnv


def _same_steps(a_env, b_env, actions, reset_seed=0):
    """Steps both envs with the same actions (resetting both on an episode end) and returns
    the largest difference of observation and reward; terminations, truncations, contacts, the
    phase and the period must match exactly."""
    oa, _ = a_env.reset(seed=reset_seed)
    ob, _ = b_env.reset(seed=reset_seed)
    worst = float(np.abs(oa - ob).max())
    ends = 0
    for i, act in enumerate(actions):
        act = act(oa) if callable(act) else act
        oa, ra, ta, ua, ia = a_env.step(act)
        ob, rb, tb, ub, ib = b_env.step(act)
        worst = max(worst, float(np.abs(oa - ob).max()), abs(ra - rb))
        assert (ta, ua) == (tb, ub), i
        assert (ia["left_contact"], ia["right_contact"]) == ib["contacts"], i
        assert ia["k_p"] == ib["k_p"] and ia["t_step"] == ib["t_step"], i
        if ta or ua:
            ends += 1
            oa, _ = a_env.reset(seed=reset_seed + 1 + i)
            ob, _ = b_env.reset(seed=reset_seed + 1 + i)
    return worst, ends


@pytest.mark.parametrize("case", ["rl", "ferl_fixed", "ferl_varied"])
def test_ranger_max_through_its_spec_is_the_shipped_env_bit_for_bit(case):
    """1,000 steps of random actions (episodes ending and restarting on the way): the
    spec-built env's observations, rewards, contacts and episode ends are the shipped env's."""
    a_env, b_env = RangerMaxEnv(case), RobotEnv(RANGER_MAX, case)
    assert b_env.observation_space.shape == a_env.observation_space.shape
    assert b_env.action_space.shape == a_env.action_space.shape
    rng = np.random.default_rng(7)
    actions = rng.uniform(-0.4, 0.4, (1000, a_env.action_space.shape[0]))
    worst, ends = _same_steps(a_env, b_env, actions)
    assert worst <= 1e-12
    assert ends >= 1  # the comparison covered falls and restarts too


@pytest.mark.parametrize("name", ["rl_v2_s0_8M", "ferl_fixed_v2_s0_8M",
                                  "ferl_varied_v2_ds0_s0_8M"])
def test_shipped_policies_run_unchanged_on_the_spec_env(name):
    """Each case's shipped policy, its trained setting mapped onto a spec: 400 steps of its own
    actions give the shipped env's trajectory to the last bit."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.resources import model_file, shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    s = pf.trained_setting
    spec = ranger_max_spec(s.feedforward, s.action_scale, s.model, s.plant)
    a_env = RangerMaxEnv(policy=pf)
    b_env = RobotEnv(spec, s.case, plant_options=s.plant)
    assert str(model_file(spec.model)) == str(a_env._model_path)
    worst, _ = _same_steps(a_env, b_env, [a_env.policy_action] * 400, reset_seed=11)
    assert worst <= 1e-12


def test_the_robot_env_is_a_gymnasium_env_made_from_a_yaml_spec(tmp_path):
    import yaml
    from gymnasium.utils.env_checker import check_env

    path = tmp_path / "ranger.yaml"
    path.write_text(yaml.safe_dump(spec_to_dict(RANGER_MAX)))
    assert load_spec(path) == RANGER_MAX
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=str(path), case="ferl_varied")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == (28,) and info["k_p"] == 0 and len(info["contacts"]) == 2


def test_a_shipped_spec_is_named_as_in_a_training_config():
    from ferl_drake.resources import robot_spec

    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec="quadruped").unwrapped
    assert env.spec_ == robot_spec("quadruped")
    with pytest.raises(SpecError, match=r"no shipped robot spec 'hexapod'; shipped: \[.*"
                                        r"'quadruped'"):
        RobotEnv("hexapod")
    with pytest.raises(SpecError, match="robot spec not found: hexapod.yaml"):
        RobotEnv("hexapod.yaml")


@pytest.mark.parametrize("change, match", [
    ({"joints": "left_knee"}, "joints must be a list"),
    ({"feet": ["left_foot", "left_hand"]}, "foot 'left_hand' is not a body"),
    ({"wings": 2}, r"unknown fields \['wings'\]"),
    ({"kp": "stiff"}, "kp must be a finite number"),
    ({"states": [{"name": "a", "duration": "fixed", "seconds": 0}]}, "seconds > 0"),
    ({"states": [{"name": "a", "targets": [{"joint": "tail", "law": "constant"}]}]},
     "unknown joint 'tail'"),
    ({"observation": ["base_quaternion", "foot_forces"]}, "unknown observation parts"),
    ({"feedback_scale": [0.3] * 7}, "feedback_scale needs one scale"),
    ({"t_step_range": [0.6, 0.2]}, "t_step_range"),
])
def test_a_bad_yaml_spec_is_one_named_error_before_any_simulation(tmp_path, change, match):
    import yaml

    data = dict(spec_to_dict(RANGER_MAX), **change)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError, match=match):
        RobotEnv(path)


def test_a_model_that_actuates_joints_the_spec_leaves_out_is_refused():
    spec = dataclasses.replace(RANGER_MAX, joints=RANGER_MAX.joints[:7],
                               stance=RANGER_MAX.stance[:7], feedback_scale=(),
                               rl_scale=(), states=())
    with pytest.raises(SpecError, match="at least one state"):
        RobotEnv(spec)
    spec = dataclasses.replace(spec, states=RANGER_MAX.states[1:2])
    with pytest.raises(SpecError, match=r"actuates joints the spec does not name: "
                                        r"\['right_ankle'\]"):
        RobotEnv(spec)


def test_a_spec_robot_renders_for_record_video_and_meshcat(tmp_path):
    """Robot-v0 has gymnasium's render modes: rgb_array frames that show the robot (against the
    same view with the robot moved away), an mp4 through RecordVideo, the physics unchanged;
    human: a Meshcat view."""
    from gymnasium.wrappers import RecordVideo

    from ferl_drake.resources import robot_spec

    spec = robot_spec("quadruped")
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, render_mode="rgb_array",
                   render_size=(160, 120))
    plain = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec)
    video = RecordVideo(env, str(tmp_path / "video"), episode_trigger=lambda e: True,
                        disable_logger=True)
    obs, _ = video.reset(seed=3)
    plain.reset(seed=3)
    a = np.full(env.action_space.shape, 0.2)
    for _ in range(20):
        obs, *_ = video.step(a)
        obs_plain, *_ = plain.step(a)
    np.testing.assert_array_equal(obs, obs_plain)
    frame = env.render()
    video.close()
    files = list((tmp_path / "video").glob("*.mp4"))
    assert len(files) == 1 and files[0].stat().st_size > 1000
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8

    u = env.unwrapped
    q = u.plant.GetPositions(u.plant_context)
    add_plant, base, height = u._render_scene()
    away = q.copy()
    away[base + 1] += 50.0  # the robot 50 m to the side, the camera where it was
    x, y = q[base], q[base + 1]
    empty = u._renderer.render(away, eye=(x + 0.4, y - 3.4, 1.1), target=(x, y, height))
    changed = np.abs(frame.astype(int) - empty.astype(int)).max(axis=2) > 30
    assert changed[30:90, 50:110].mean() > 0.03  # the robot, in the middle of the view

    human = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, render_mode="human").unwrapped
    human.reset(seed=0)
    human.step(np.zeros(human.action_space.shape))
    assert human.viewer.meshcat.HasPath("/drake/visualizer")
    with pytest.raises(ValueError, match="render_mode must be one of"):
        gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, render_mode="rgb")


def _on_its_back(rd, context, fix_action=True):
    """The quadruped dropped onto its back and left lying for 1 s (zero action)."""
    pc = rd.plant.GetMyMutableContextFromRoot(context)
    q = rd.start_positions()
    b = rd.layout.q_base
    q[b:b + 4] = [0.0, 1.0, 0.0, 0.0]  # rolled over, 180° about x
    q[b + 6] = 0.25
    rd.plant.SetPositions(pc, q)
    if fix_action:
        rd.diagram.GetInputPort("action").FixValue(context, np.zeros(rd.action_dim))
    rd.simulator(context).AdvanceTo(context.get_time() + 1.0)
    return pc


def test_the_env_reports_a_body_other_than_the_feet_on_the_ground():
    """``info["body_contact"]`` (contacts.FootContacts.body_on_ground): False while the
    quadruped stands on its feet, True once it lies on its back, the torso on the ground and
    the feet in the air, from the plant's contact results."""
    from ferl_drake.contacts import FootContacts
    from ferl_drake.robot_diagram import build_robot_diagram

    env = RobotEnv(spec="quadruped", case="rl")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(50):
        _, _, terminated, _, info = env.step(zero)
        assert not info["body_contact"] and not terminated
    assert all(info["contacts"])
    rd = build_robot_diagram(env.spec_, "rl")
    pc = _on_its_back(rd, rd.diagram.CreateDefaultContext())
    contacts = FootContacts(rd.plant, env.spec_.feet)
    assert contacts.body_on_ground(pc) and not any(contacts.all_flags(pc))


def test_a_spec_can_end_episodes_on_a_bodys_contact_with_the_ground():
    """spec.terminate_on_contact (legged_gym's terminate_after_contacts_on) through the one
    fall rule, RobotDiagram.fall: the torso on the ground is a fall only where the spec names
    it (with a fall_drop too deep to fire); the paper's drop fires for either; standing on the
    feet is no fall; the env's `terminated` follows the same rule."""
    from ferl_drake.robot_diagram import build_robot_diagram

    paper = RobotEnv(spec="quadruped", case="rl").spec_
    deep = dataclasses.replace(paper, fall_drop=5.0)
    ending = dataclasses.replace(deep, terminate_on_contact=("torso",))
    for spec in (paper, deep, ending):
        rd = build_robot_diagram(spec, "rl")
        pc = _on_its_back(rd, rd.diagram.CreateDefaultContext())
        why = rd.fall(pc, z0=rd.start_positions()[rd.layout.q_base + 6])
        if spec is paper:
            assert why.startswith("the base dropped more than 0.2 m"), why
        elif spec is deep:
            assert why is None
        else:
            assert why == "one of ['torso'] touched the ground", why
    env = RobotEnv(spec=ending, case="rl")
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    for _ in range(50):
        _, _, terminated, _, info = env.step(zero)
        assert not terminated and not info["body_contact"]
    _on_its_back(env.rd, env._context, fix_action=False)
    assert env.step(zero)[2]
