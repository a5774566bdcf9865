"""The robot, its contacts and the feedforward are mirror-symmetric about the sagittal plane:
a left-right asymmetry of a learned gait (docs/falls.md: most falls start in one side's lift)
is the policy's, not the model's."""

import gymnasium as gym
import numpy as np
import pytest

import ferl_drake
from ferl_drake.control.observation import mirror_action, mirror_observation

# Plant state x = [q (15); v (14)]: q = base quaternion (w, x, y, z), base position, joints
# (left hip roll, hip pitch, knee, ankle, then the right ones); v = base angular velocity,
# base linear velocity (world frame), joint rates.
LEFT_Q, RIGHT_Q = slice(7, 11), slice(11, 15)
LEFT_V, RIGHT_V = slice(21, 25), slice(25, 29)


def mirrored(x: np.ndarray) -> np.ndarray:
    """States reflected through the world's x-z plane (y -> -y). The hip-roll axes are mirrored
    in the model, so the joints' angles carry over from one side to the other unchanged."""
    x = x.copy()
    x[:, [1, 3, 5]] *= -1  # quaternion x and z (roll, yaw), base y
    x[:, [15, 17, 19]] *= -1  # angular velocity x and z (a pseudovector), linear velocity y
    x[:, LEFT_Q], x[:, RIGHT_Q] = x[:, RIGHT_Q].copy(), x[:, LEFT_Q].copy()
    x[:, LEFT_V], x[:, RIGHT_V] = x[:, RIGHT_V].copy(), x[:, LEFT_V].copy()
    return x


def rollout(case, actions, k_p=0):
    """Plant states after each control step from the standing pose, the feedforward starting
    in state k_p (0: left lift, 2: right lift)."""
    env = gym.make(ferl_drake.ENV_ID, case=case).unwrapped
    env.reset(seed=0, options={"init_noise": 0.0})
    q = env.plant.GetPositions(env.plant_context).copy()
    start = dict(base_pose=q[:7], base_velocity=np.zeros(6), joint_angles=q[7:15],
                 joint_velocities=np.zeros(8), k_p=k_p, t_p=0.0, t_step=0.4)
    env.reset(seed=0, options={"init_noise": 0.0, "start": start})
    xs, observations = [], []
    for a in actions:
        obs, *_ = env.step(a)
        xs.append(np.r_[env.plant.GetPositions(env.plant_context),
                        env.plant.GetVelocities(env.plant_context)])
        observations.append(obs)
    return np.array(xs), np.array(observations)


def test_mirrored_joint_targets_give_the_mirrored_motion():
    """RL (no feedforward): a random smooth action sequence, and the same with the legs'
    actions swapped, from the standing pose: the motions are mirror images to round-off
    through 2 s of contacts in which the base drifts sideways and sinks."""
    rng = np.random.default_rng(1)
    actions = 0.3 * np.clip(np.cumsum(rng.normal(0, 0.05, (200, 8)), 0), -1, 1)
    swapped = mirror_action(actions)
    np.testing.assert_array_equal(swapped, np.c_[actions[:, 4:], actions[:, :4]])
    (a, _), (b, _) = rollout("rl", actions), rollout("rl", swapped)
    assert abs(a[-1, 5]) > 0.05  # it moved sideways: the mirror is not trivially the same
    np.testing.assert_allclose(a, mirrored(b), rtol=0, atol=1e-9)


def test_the_feedforwards_right_lift_is_its_left_lift_mirrored():
    """FERL fixed with zero feedback started in the right lift is the mirror image of it
    started in the left lift, over 2 s of stepping and falling; with the same start the two
    differ, so the comparison can see a side's targets."""
    zeros = np.zeros((200, 8))
    (left, obs_left), (right, obs_right) = (rollout("ferl_fixed", zeros, k_p=0),
                                            rollout("ferl_fixed", zeros, k_p=2))
    np.testing.assert_allclose(left, mirrored(right), rtol=0, atol=1e-9)
    assert np.abs(left - right).max() > 0.1
    # What a policy sees of the mirrored run is mirror_observation of what it sees of the run
    # (the feedforward's state half a cycle on): what the mirrored training samples rest on.
    np.testing.assert_allclose(obs_right, mirror_observation(obs_left), rtol=0, atol=1e-9)
    assert set(obs_left[:, 26]) == {0, 1, 2, 3} and np.any(obs_left[:, 26] != obs_right[:, 26])
    np.testing.assert_array_equal(mirror_observation(mirror_observation(obs_left)), obs_left)


def test_the_mirror_keeps_the_varied_period_and_rejects_other_actions():
    a = np.arange(9.0)
    np.testing.assert_array_equal(mirror_action(a), [4, 5, 6, 7, 0, 1, 2, 3, 8])
    with pytest.raises(ValueError, match="8 or 9 entries"):
        mirror_action(np.zeros(12))
