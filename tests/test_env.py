import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import ferl_drake
from ferl_drake.control.observation import reward, rpy, upright_reward
from ferl_drake.env import RangerMaxEnv
from ferl_drake.model import PlantOptions


def make(case="ferl_fixed", **kw):
    return gym.make(ferl_drake.ENV_ID, case=case, **kw)


@pytest.mark.parametrize("case,dim", [("rl", 8), ("ferl_fixed", 8), ("ferl_varied", 9)])
def test_check_env_passes_and_spaces_fit_the_case(case, dim):
    env = make(case)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.shape == (dim,)
    assert env.observation_space.shape == (28,)


def test_reward_is_the_papers_formula_on_a_known_state():
    # Rotation of 0.3 rad about z (yaw), forward speed 1.5 m/s.
    obs = np.zeros(28)
    obs[0], obs[3] = np.cos(0.15), np.sin(0.15)
    obs[7] = 1.5
    assert rpy(*obs[:4]) == pytest.approx((0.0, 0.0, 0.3))
    assert reward(obs) == pytest.approx(1 - 0.05 * 0.3 + 1.5)
    # Negative pitch counts by its magnitude.
    obs = np.zeros(28)
    obs[0], obs[2] = np.cos(-0.1), np.sin(-0.1)
    assert reward(obs) == pytest.approx(1 - 0.05 * 0.2)


def test_a_speed_cap_counts_v_x_up_to_it_and_leaves_the_physics_alone():
    """The robust setting's candidate L: reward min(v_x, cap); stepped beside an uncapped env
    with the same actions, the observations agree bit for bit and the rewards differ by
    exactly the speed above the cap."""
    upright = np.array([1.0, 0.0, 0.0, 0.0])
    assert upright_reward(*upright, 5.0, 4.0) == pytest.approx(1 + 4.0)
    assert upright_reward(*upright, 3.0, 4.0) == upright_reward(*upright, 3.0) == 1 + 3.0
    cap = 0.02
    paper, capped = make("ferl_fixed"), make("ferl_fixed", speed_cap=cap)
    assert capped.unwrapped.speed_cap == cap and paper.unwrapped.speed_cap is None
    paper.reset(seed=3), capped.reset(seed=3)
    above = 0
    for _ in range(80):
        o1, r1, *_, info = paper.step(np.zeros(8))
        o2, r2, *_ = capped.step(np.zeros(8))
        np.testing.assert_array_equal(o1, o2)
        assert r1 - r2 == pytest.approx(max(0.0, info["vx"] - cap), abs=1e-12)
        above += info["vx"] > cap
    assert 0 < above < 80  # the cap met and not met along the way
    assert make("ferl_fixed", speed_cap=0).unwrapped.speed_cap is None  # 0: the paper's
    for bad in (-1.0, float("nan"), 25.0, "4", True):
        with pytest.raises(ValueError, match="speed_cap must be 0"):
            RangerMaxEnv("ferl_fixed", speed_cap=bad)


def test_observation_layout_and_info():
    env = make("ferl_varied")
    obs, info = env.reset(seed=1)
    np.testing.assert_allclose(obs[:4], [1, 0, 0, 0], atol=1e-12)  # upright
    np.testing.assert_allclose(obs[18:26], 0)  # at rest
    assert tuple(obs[26:]) == (0.0, 0.0)  # k_p, t_p at the start of a left lift
    a = np.zeros(9)
    a[8] = 1.0  # longest period
    for _ in range(5):
        obs, r, term, trunc, info = env.step(a)
    assert set(info) >= {"vx", "base_height", "left_contact", "right_contact", "t_step", "k_p"}
    assert info["t_step"] == pytest.approx(0.6)
    assert info["left_contact"] and info["right_contact"]  # both feet down early on
    assert obs[27] == pytest.approx(0.05)
    assert info["vx"] == obs[7]


def test_falling_terminates_and_time_limit_truncates(standing_action_rl):
    env = make("ferl_fixed")
    env.reset(seed=0)
    for k in range(1000):
        _, _, term, trunc, info = env.step(np.zeros(8))
        if term or trunc:
            break
    assert term and not trunc  # feedforward alone: it falls
    assert info["base_height"] < env.unwrapped.start_height - 0.4

    env = make("rl")
    env.reset(seed=0)
    for k in range(1000):
        _, _, term, trunc, _ = env.step(standing_action_rl)
        assert not term
        if trunc:
            break
    assert trunc and k == 999  # a time limit, not a termination, at step 1000


def test_same_seed_same_trajectory():
    def rollout(seed):
        env = make("ferl_varied")
        obs, _ = env.reset(seed=seed)
        rng = np.random.default_rng(5)
        out = [obs]
        for _ in range(60):
            obs, *_ = env.step(rng.uniform(-1, 1, 9))
            out.append(obs)
        return np.array(out)

    a, b, c = rollout(3), rollout(3), rollout(4)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a[0], c[0])  # the seed sets the initial joint noise


@pytest.mark.parametrize("bad,match", [
    (np.full(8, np.nan), "NaN or inf"),
    (np.array([np.inf] + [0] * 7), "NaN or inf"),
    (np.zeros(9), r"shape \(8,\)"),
    (np.zeros((2, 8)), r"shape \(8,\)"),
])
def test_bad_actions_are_rejected(bad, match):
    env = make("ferl_fixed")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(bad)


def test_bad_case_and_reset_options_are_rejected():
    with pytest.raises(ValueError, match="unknown case"):
        make("hop")
    env = make()
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"height": 2})
    with pytest.raises(ValueError, match="8 finite angles"):
        env.reset(options={"joint_angles": [0.0] * 3})
    with pytest.raises(RuntimeError, match="reset"):
        RangerMaxEnv().step(np.zeros(8))


def test_reset_options_set_the_start_posture():
    env = make()
    angles = np.array([0, 0.3, 0.6, 0.3] * 2)
    obs, _ = env.reset(seed=0, options={"joint_angles": angles, "init_noise": 0.0})
    np.testing.assert_allclose(obs[10:18], angles)
    assert env.unwrapped.start_height < 0.95  # crouched: lower than the default


def test_first_lift_right_starts_the_feedforward_in_the_other_legs_lift():
    """reset option first_lift: "right" is the usual start (the same noisy crouch, the same
    seed) with the feedforward in state 2; run on, the two starts differ, and the right-first
    one equals the same state written as a recorded ``start`` with k_p 2."""
    env = make("ferl_fixed").unwrapped
    left, _ = env.reset(seed=3)
    q = env.plant.GetPositions(env.plant_context).copy()
    right, info = env.reset(seed=3, options={"first_lift": "right"})
    assert info["k_p"] == 2 and left[26] == 0 and right[26] == 2
    np.testing.assert_array_equal(np.delete(left, 26), np.delete(right, 26))
    moved = [env.step(np.zeros(8))[0] for _ in range(30)]
    start = dict(base_pose=q[:7], base_velocity=np.zeros(6), joint_angles=q[7:15],
                 joint_velocities=np.zeros(8), k_p=2, t_p=0.0, t_step=0.4)
    env.reset(seed=3, options={"start": start, "init_noise": 0.0})
    again = [env.step(np.zeros(8))[0] for _ in range(30)]
    np.testing.assert_allclose(moved, again, rtol=0, atol=1e-12)
    env.reset(seed=3, options={"first_lift": "left"})
    usual = [env.step(np.zeros(8))[0] for _ in range(30)]
    assert np.abs(np.array(usual)[:, 10:18] - np.array(moved)[:, 10:18]).max() > 0.05
    for bad in ("up", 2, None.__class__):
        with pytest.raises(ValueError, match="first_lift must be 'left', 'right' or 'random'"):
            env.reset(options={"first_lift": bad})
    with pytest.raises(ValueError, match="rl case has no feedforward"):
        make("rl").reset(options={"first_lift": "right"})
    with pytest.raises(ValueError, match="start and first_lift exclude each other"):
        env.reset(options={"first_lift": "right", "start": start})


def test_first_lift_random_draws_either_side_from_the_seed_and_left_keeps_the_episodes():
    """first_lift="random" (the robust candidate J) starts about half the episodes with each
    lift, the same side for the same seed, the same crouch as a left-only env; a left-only
    env's episodes are those of an env that never heard of first_lift."""
    rnd = RangerMaxEnv("ferl_varied", first_lift="random")
    plain = RangerMaxEnv("ferl_varied")
    sides = []
    for seed in range(40):
        obs, info = rnd.reset(seed=seed)
        base, _ = plain.reset(seed=seed)
        np.testing.assert_array_equal(np.delete(obs, 26), np.delete(base, 26))
        assert base[26] == 0
        sides.append(info["k_p"])
        assert rnd.reset(seed=seed)[1]["k_p"] == info["k_p"]
    assert set(sides) == {0, 2} and 12 <= sides.count(2) <= 28
    np.testing.assert_array_equal(plain.reset(seed=5)[0],
                                  RangerMaxEnv("ferl_varied", first_lift="left").reset(seed=5)[0])
    assert rnd.reset(seed=1, options={"first_lift": "left"})[1]["k_p"] == 0  # an option wins
    with pytest.raises(ValueError, match="first_lift must be"):
        RangerMaxEnv("ferl_varied", first_lift="both")
    with pytest.raises(ValueError, match="rl case has no feedforward"):
        RangerMaxEnv("rl", first_lift="random")


def test_a_diverging_simulation_ends_as_truncated_with_sim_error():
    env = make().unwrapped
    obs0, _ = env.reset(seed=0)

    class Exploding:
        def AdvanceTo(self, t):
            raise RuntimeError("SAP solver failed to converge")

    env._simulator = Exploding()
    obs, r, term, trunc, info = env.step(np.zeros(8))
    assert trunc and not term and r == 0.0
    assert "SAP solver failed" in info["sim_error"]
    assert np.all(np.isfinite(obs)) and np.array_equal(obs, obs0)


def test_actions_are_clipped_to_the_unit_box():
    def final_obs(a):
        env = make("ferl_varied")
        env.reset(seed=0)
        for _ in range(10):
            obs, *_ , info = env.step(a)
        return obs, info

    big, info_big = final_obs(np.full(9, 5.0))
    one, info_one = final_obs(np.ones(9))
    np.testing.assert_array_equal(big, one)
    assert info_big["t_step"] == info_one["t_step"] == pytest.approx(0.6)


def test_contact_info_can_be_left_out():
    env = make(contact_info=False)
    env.reset(seed=0)
    *_, info = env.step(np.zeros(8))
    assert "left_contact" not in info and "vx" in info


def test_drakes_harmless_half_space_warnings_are_filtered_and_others_pass(caplog):
    import logging

    from pydrake.geometry import Meshcat

    from ferl_drake.diagram import build_diagram

    with caplog.at_level(logging.WARNING, logger="drake"):
        env = gym.make(ferl_drake.ENV_ID, case="ferl_fixed", plant_options=PlantOptions(
            ground_friction=0.9))  # settings not built before in this process: a new plant
        env.close()
        d = build_diagram("ferl_fixed", meshcat=Meshcat())
        d.diagram.ForcedPublish(d.diagram.CreateDefaultContext())  # Meshcat meets the ground
        logging.getLogger("drake").warning("some other drake warning")
    messages = [r.getMessage() for r in caplog.records]
    assert "some other drake warning" in messages
    assert not any("half spaces" in m or "HalfSpace" in m for m in messages)


def test_an_env_made_with_a_policy_file_runs_it_as_trained(tmp_path):
    from conftest import random_policy

    from ferl_drake.diagram import ActionScale

    shipped = "models/policies/ferl_varied_v2_ds0_s2_8M.pt"
    env = gym.make(ferl_drake.ENV_ID, policy=shipped)
    u = env.unwrapped
    assert u.case.name == "ferl_varied"
    assert u.fd.action_scale.joint == (0.3, 0.3, 0.3, 0.3)  # what it was trained with
    obs, _ = env.reset(seed=3)
    for _ in range(300):
        obs, r, term, trunc, _ = env.step(u.policy_action(obs))
        assert not term  # the 8 M runner does not fall in its first 3 s
    # Each case's default scale is the one it trains with; a policy's scale is its own.
    assert gym.make(ferl_drake.ENV_ID, case="ferl_fixed").unwrapped.fd.action_scale == \
        ActionScale.for_case("ferl_fixed")
    assert ActionScale.for_case("rl").joint == (0.3, 1.0, 1.0, 0.6)
    with pytest.raises(ValueError, match="trained for case 'ferl_varied', not 'rl'"):
        gym.make(ferl_drake.ENV_ID, case="rl", policy=shipped)
    with pytest.raises(ValueError, match="differs from the"):
        gym.make(ferl_drake.ENV_ID, policy=shipped, action_scale=ActionScale())
    with pytest.raises(RuntimeError, match="make the env with policy=FILE"):
        gym.make(ferl_drake.ENV_ID, case="rl").unwrapped.policy_action(obs)
    pf = random_policy(act_dim=8, case="rl")
    pf.action_scale = {}  # no saved scale: the case's default
    assert gym.make(ferl_drake.ENV_ID, policy=pf).unwrapped.fd.action_scale == \
        ActionScale.for_case("rl")


def test_render_modes_follow_gymnasiums_api_and_record_video_writes_an_mp4(tmp_path):
    """rgb_array frames (a camera following the robot, the ground striped) feed gymnasium's
    RecordVideo; rendering does not change the physics."""
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    import ferl_drake

    env = gym.make(ferl_drake.ENV_ID, case="ferl_fixed", render_mode="rgb_array",
                   render_size=(160, 120))
    plain = gym.make(ferl_drake.ENV_ID, case="ferl_fixed")
    video = RecordVideo(env, str(tmp_path / "video"), episode_trigger=lambda e: True,
                        disable_logger=True)
    obs, _ = video.reset(seed=3)
    obs_plain, _ = plain.reset(seed=3)
    frames = []
    for _ in range(30):
        a = np.full(8, 0.2)
        obs, *_ = video.step(a)
        obs_plain, *_ = plain.step(a)
        frames.append(env.render())
    np.testing.assert_array_equal(obs, obs_plain)
    video.close()
    files = list((tmp_path / "video").glob("*.mp4"))
    assert len(files) == 1 and files[0].stat().st_size > 1000
    f = frames[-1]
    assert f.shape == (120, 160, 3) and f.dtype == np.uint8
    # The ground is lit (not black) and striped: the bottom rows hold light and dark pixels.
    ground = f[-20:].mean(axis=2)
    assert ground.max() > 150 and ground.min() < 110
    assert not np.array_equal(frames[0], frames[-1])  # the camera and robot moved
    with pytest.raises(ValueError, match="render_mode must be one of"):
        gym.make(ferl_drake.ENV_ID, case="rl", render_mode="rgb")
    assert gym.make(ferl_drake.ENV_ID, case="rl").unwrapped.render() is None


def test_human_render_mode_shows_the_robot_in_meshcat():
    import gymnasium as gym

    import ferl_drake

    env = gym.make(ferl_drake.ENV_ID, case="ferl_fixed", render_mode="human").unwrapped
    env.reset(seed=0)
    env.step(np.zeros(8))
    assert env.viewer.url.startswith("http")
    assert env.viewer.meshcat.HasPath("/drake/visualizer")


def test_the_observation_layout_against_the_plant_itself():
    """Each observation part read from the plant by its own API (not observation_map): base
    quaternion, the torso's angular and linear velocity in the world, joint angles and rates
    by joint name, the machine's phase; info["vx"] is the torso's world x velocity."""
    from ferl_drake.control.observation import OBS
    from ferl_drake.model import JOINT_NAMES

    env = gym.make(ferl_drake.ENV_ID, case="ferl_varied", disable_env_checker=True).unwrapped
    env.reset(seed=2)
    for _ in range(40):
        obs, _, _, _, info = env.step(np.linspace(-0.5, 0.5, 9))
    plant, pc = env.fd.plant, env.plant_context
    torso = plant.GetBodyByName("torso")
    V = plant.EvalBodySpatialVelocityInWorld(pc, torso)
    q_wxyz = plant.EvalBodyPoseInWorld(pc, torso).rotation().ToQuaternion().wxyz()
    assert np.abs(V.rotational()).max() > 1e-3 and np.abs(V.translational()).max() > 1e-3
    np.testing.assert_allclose(obs[OBS["quat_w"]:OBS["quat_z"] + 1], q_wxyz, atol=1e-9)
    np.testing.assert_allclose(obs[OBS["omega_x"]:OBS["omega_z"] + 1], V.rotational(), atol=1e-9)
    np.testing.assert_allclose(obs[OBS["v_x"]:OBS["v_z"] + 1], V.translational(), atol=1e-9)
    assert info["vx"] == pytest.approx(V.translational()[0], abs=1e-12)
    for name in JOINT_NAMES:
        joint = plant.GetJointByName(name)
        assert obs[OBS[f"q_{name}"]] == pytest.approx(joint.get_angle(pc), abs=1e-12)
        assert obs[OBS[f"qd_{name}"]] == pytest.approx(joint.get_angular_rate(pc), abs=1e-12)
    k_p, t_p = env.fd.feedforward.phase(env.context)
    assert (obs[OBS["k_p"]], obs[OBS["t_p"]]) == (k_p, t_p)
