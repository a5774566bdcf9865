"""The shipped quadruped: a 30 kg dog-size model, its spec, the trot feedforward, and the gait
analysis on its four feet."""

import gymnasium as gym
import numpy as np
import pytest

import ferl_drake
from ferl_drake.gait.footfalls import footfall_pattern, quadruped_gait
from ferl_drake.resources import robot_spec
from ferl_drake.robot import check


@pytest.fixture(scope="module")
def spec():
    s = robot_spec("quadruped")
    check(s)
    return s


def test_the_quadruped_is_dog_size_with_three_actuated_joints_a_leg(spec):
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec).unwrapped
    plant = env.rd.plant
    instance = plant.GetModelInstanceByName("quadruped")
    mass = sum(plant.get_body(b).default_mass() for b in plant.GetBodyIndices(instance))
    assert mass == pytest.approx(30.0)
    assert plant.num_actuators() == 12 and len(spec.joints) == 12 and len(spec.feet) == 4
    for leg in ("lf", "rf", "lh", "rh"):
        assert [j for j in spec.joints if j.startswith(leg)] == [
            f"{leg}_hip_roll", f"{leg}_hip_pitch", f"{leg}_knee"]
    # left-right symmetric: the centre of mass on the centre line, well inside the feet
    env.reset(seed=0, options={"init_noise": 0.0})
    com = plant.CalcCenterOfMassPositionInWorld(env.plant_context)
    feet = [plant.EvalBodyPoseInWorld(env.plant_context, plant.GetBodyByName(f)).translation()
            for f in spec.feet]
    assert abs(com[1]) < 1e-12 and min(f[0] for f in feet) + 0.2 < com[0] < \
        max(f[0] for f in feet) - 0.2


def test_the_trot_feedforward_alone_trots(spec):
    """Zero feedback, 5 s: the diagonal pairs land together and half a stride apart from
    each other (Hildebrand's pattern, quadruped_gait), and the robot stays up."""
    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, case="ferl_fixed").unwrapped
    env.reset(seed=3)
    contacts = []
    for _ in range(500):
        _, _, terminated, _, info = env.step(np.zeros(12))
        assert not terminated
        contacts.append(info["contacts"])
    p = footfall_pattern(np.array(contacts[100:]), 0.01)
    assert quadruped_gait(p) == "trot"
    # each diagonal lifts for T_step, so a stride is two of them (and a tick per state)
    assert p.period == pytest.approx(2 * spec.fixed_t_step, abs=0.03)


@pytest.mark.parametrize("case, n_act", [("rl", 12), ("ferl_fixed", 12), ("ferl_varied", 13)])
def test_every_case_is_a_gymnasium_env(spec, case, n_act):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, case=case)
    assert env.action_space.shape == (n_act,)
    assert env.observation_space.shape == (4 + 3 + 3 + 12 + 12 + 2,)
    check_env(env.unwrapped, skip_render_check=True)
