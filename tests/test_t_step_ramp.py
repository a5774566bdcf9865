"""The T_step ramp (ActionScale.t_step_ramp, the robust setting's candidate D): over an
episode's first seconds the period the feedforward runs with is blended from the fixed period to
the policy's, in the env, in the closed-loop diagram and in the policy file alike."""

import dataclasses

import numpy as np
import pytest
from conftest import closed_loop_observations, env_observations, random_policy

from ferl_drake.control.policy import PolicyFile
from ferl_drake.diagram import ActionScale
from ferl_drake.env import CONTROL_PERIOD, RangerMaxEnv
from ferl_drake.training.config import ConfigError, TrainConfig

RAMP = 0.5  # s


def _ramped(ramp=RAMP) -> ActionScale:
    return dataclasses.replace(ActionScale.for_case("ferl_varied"), t_step_ramp=ramp)


def _feedforward_t_step(env) -> float:
    ff = env.fd.feedforward.machine.GetMyContextFromRoot(env._context)
    return float(ff.get_discrete_state_vector().value()[2])


def test_the_feedforward_runs_the_blended_period_then_the_policys():
    env = RangerMaxEnv(case="ferl_varied", action_scale=_ramped())
    env.reset(seed=0, options={"init_noise": 0.0})
    a = np.zeros(9)
    a[8] = -1.0  # the shortest period, 0.2 s
    lo, fixed = 0.2, 0.4
    for k in range(80):
        _, _, _, _, info = env.step(a)
        w = min(k * CONTROL_PERIOD / RAMP, 1.0)
        want = fixed + w * (lo - fixed)
        assert info["t_step"] == pytest.approx(want, abs=1e-12), k
        # The feedforward latched the same period at the tick this action took effect.
        assert _feedforward_t_step(env) == pytest.approx(want, abs=1e-12), k
    assert info["t_step"] == pytest.approx(lo)  # past the ramp: the policy's own

    # A reset starts the ramp again.
    env.reset(seed=1, options={"init_noise": 0.0})
    _, _, _, _, info = env.step(a)
    assert info["t_step"] == pytest.approx(fixed)


def test_no_ramp_is_the_papers_env_bit_for_bit():
    def rollout(scale):
        env = RangerMaxEnv(case="ferl_varied", action_scale=scale)
        obs, _ = env.reset(seed=4)
        rng = np.random.default_rng(0)
        out = []
        for _ in range(60):
            obs, r, *_ = env.step(rng.uniform(-1, 1, 9))
            out.append(np.r_[obs, r])
        return np.array(out)

    paper = rollout(ActionScale.for_case("ferl_varied"))
    np.testing.assert_array_equal(rollout(_ramped(0.0)), paper)
    assert np.abs(rollout(_ramped()) - paper).max() > 1e-3  # the ramp changes the motion


def test_a_ramped_policy_runs_in_the_diagram_as_in_the_env(tmp_path):
    pf = random_policy(seed=3)
    pf.action_scale = _ramped().to_dict()
    pf.save(tmp_path / "p.pt")
    pf = PolicyFile.load(tmp_path / "p.pt")
    assert ActionScale.from_dict(pf.action_scale).t_step_ramp == RAMP  # it travels in the file

    env = RangerMaxEnv(case="ferl_varied", policy=pf)
    assert env.fd.action_scale.t_step_ramp == RAMP
    env_obs = env_observations(env, pf, 80)

    fd, diag_obs = closed_loop_observations("ferl_varied", pf, env._q_start, 80)
    assert fd.action_scale.t_step_ramp == RAMP
    np.testing.assert_allclose(diag_obs, env_obs, atol=1e-9)


@pytest.mark.parametrize("bad", [-0.1, float("inf"), float("nan"), 61.0, "1", True])
def test_a_bad_ramp_is_refused(bad):
    with pytest.raises(ValueError, match="t_step_ramp|numbers"):
        ActionScale.from_dict({"t_step_ramp": bad})


def test_the_config_carries_the_ramp_into_the_setting():
    config = TrainConfig(case="ferl_varied").replace(**{"env.t_step_ramp": 1.5})
    assert config.action_scale().t_step_ramp == 1.5
    assert config.setting().action_scale.t_step_ramp == 1.5
    with pytest.raises(ConfigError, match="ferl_varied only"):
        TrainConfig(case="ferl_fixed").replace(**{"env.t_step_ramp": 1.5})
    with pytest.raises(ConfigError, match=r"\[0, 60\]"):
        TrainConfig(case="ferl_varied").replace(**{"env.t_step_ramp": -1.0})


def test_a_robot_spec_refuses_a_ramp_it_cannot_express():
    from ferl_drake.robot import ranger_max_spec

    with pytest.raises(ValueError, match="t_step_ramp"):
        ranger_max_spec(action_scale=_ramped())
    assert ranger_max_spec(action_scale=_ramped(0.0)).fixed_t_step == 0.4
