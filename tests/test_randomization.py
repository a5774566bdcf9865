"""Domain randomization during training: the draws, their bounds, seeding, and the config."""

import numpy as np
import pytest

from ferl_drake.domain import DomainOptions, Randomization, randomized
from ferl_drake.training.config import ConfigError, TrainConfig


def test_draws_stay_in_their_bounds_and_push_as_often_as_asked():
    r = Randomization(mass=0.1, torso_mass=0.2, push_probability=0.3, push_force=150.0,
                      push_window=(2.0, 6.0))
    rng = np.random.default_rng(0)
    draws = [r.sample(rng) for _ in range(2000)]
    masses = np.array([d.mass_scale for d in draws])
    torsos = np.array([d.torso_mass_scale for d in draws])
    assert masses.min() >= 0.9 and masses.max() <= 1.1 and masses.std() > 0.05
    assert torsos.min() >= 0.8 and torsos.max() <= 1.2
    pushes = [d.push for d in draws if d.push is not None]
    assert abs(len(pushes) / 2000 - 0.3) < 0.04
    for p in pushes:
        assert np.hypot(p.force[0], p.force[1]) <= 150.0 and p.force[2] == 0.0
        assert 2.0 <= p.start <= 6.0 and p.duration == 0.1
    assert not Randomization().active and Randomization().sample(rng) == DomainOptions()


def test_a_randomized_env_draws_per_reset_reproducibly_and_applies_it():
    from ferl_drake.env import RangerMaxEnv

    env = randomized(RangerMaxEnv("ferl_fixed"), Randomization(torso_mass=0.3))
    _, a = env.reset(seed=5)
    _, b = env.reset(seed=5)
    _, c = env.reset(seed=6)
    assert a["domain"] == b["domain"] != c["domain"]
    plant = env.unwrapped.fd.plant
    torso = plant.GetBodyByName("torso")
    mass = torso.CalcSpatialInertiaInBodyFrame(env.unwrapped.plant_context).get_mass()
    assert mass == pytest.approx(torso.default_mass() * c["domain"].torso_mass_scale)
    # an explicit domain of the caller wins over the draw
    _, d = env.reset(seed=6, options={"domain": DomainOptions()})
    assert d["domain"] == DomainOptions()


def test_the_config_section_is_checked_and_reaches_the_training_envs():
    from ferl_drake.training.train import make_env

    c = TrainConfig().replace(**{"randomization.torso_mass": 0.1,
                                 "randomization.push_probability": 0.5,
                                 "randomization.push_force": 80})
    assert c.randomization.active
    env = make_env("ferl_fixed", {}, c.randomization)
    _, info = env.reset(seed=1)
    assert isinstance(info["domain"], DomainOptions)
    for change, match in [({"randomization.mass": 0.9}, r"randomization.mass must be in"),
                          ({"randomization.push_force": -1}, "push_force"),
                          ({"randomization.push_window": [5, 1]}, "push_window"),
                          ({"randomization.gravity": 1}, "unknown config key")]:
        with pytest.raises(ConfigError, match=match):
            TrainConfig().replace(**change)



def test_a_spec_robot_takes_domain_options_and_randomization():
    """The quadruped: its base body's mass scaled, a push on it, randomized per reset."""
    from ferl_drake.domain import Push
    from ferl_drake.resources import robot_spec
    from ferl_drake.robot_env import RobotEnv

    spec = robot_spec("quadruped")
    env = RobotEnv(spec, "ferl_fixed")
    torso = env.rd.plant.GetBodyByName("torso")
    env.reset(seed=0, options={"domain": {"torso_mass_scale": 1.2}})
    assert torso.CalcSpatialInertiaInBodyFrame(env.plant_context).get_mass() == \
        pytest.approx(1.2 * torso.default_mass())
    push = DomainOptions(push=Push(force=(0.0, 300.0, 0.0), start=0.2, duration=0.2))
    vy = {}
    for name, domain in (("calm", DomainOptions()), ("pushed", push)):
        env.reset(seed=0, options={"domain": domain})
        for _ in range(50):
            obs, *_ = env.step(np.zeros(12))
        vy[name] = obs[8]  # base v_y (world)
    assert vy["pushed"] > vy["calm"] + 0.3  # 60 N·s sideways into 30 kg
    c = TrainConfig().replace(**{"env.robot": "quadruped", "env.joint_scale": [],
                                 "randomization.mass": 0.1})
    r = randomized(RobotEnv(spec), c.randomization)
    _, info = r.reset(seed=3)
    assert 0.9 <= info["domain"].mass_scale <= 1.1


@pytest.mark.parametrize("name, changes", [
    ("pushes", {"randomization.mass": 0.1, "randomization.torso_mass": 0.1,
                "randomization.push_probability": 0.3, "randomization.push_force": 150.0}),
    ("long", {"env.max_episode_steps": 3000}),
    ("ramp", {"env.t_step_ramp": 2.0}),
    ("step", {"env.plant_step": 0.0025}),
    ("plants", {"env.plant_steps": (0.01, 0.005, 0.0025)}),
    ("ramp_plants", {"env.t_step_ramp": 2.0, "env.plant_steps": (0.01, 0.005, 0.0025)}),
    ("lifts", {"env.first_lift": "random"}),
    ("frictions", {"env.frictions": (0.5, 0.6, 0.7, 0.85, 1.0, 1.2, 1.5, 1.8)}),
    ("capped", {"env.speed_cap": 4.0}),
    ("ramp_capped", {"env.t_step_ramp": 2.0, "env.speed_cap": 4.0}),
    ("noise", {"hyperparameters.action_std_final": 0.1,
               "hyperparameters.action_std_decay_start": 4_000_000}),
    ("mlagents", {"hyperparameters.ppo_loss": "ml-agents",
                  "hyperparameters.beta_schedule": "linear",
                  "hyperparameters.epsilon_schedule": "linear"}),
    ("mlagents_adam", {"hyperparameters.ppo_loss": "ml-agents",
                       "hyperparameters.beta_schedule": "linear",
                       "hyperparameters.epsilon_schedule": "linear",
                       "hyperparameters.adam_eps": 1e-8, "hyperparameters.max_grad_norm": 0.0}),
    ("starts", {"starts.rollouts": tuple(f"models/starts/ferl_varied_v2_ds0_s{s}_8M.npz"
                                         for s in range(3)), "starts.probability": 0.5}),
])
def test_the_robust_candidates_are_the_shipped_runner_plus_their_change(name, changes):
    from pathlib import Path

    from ferl_drake.training.config import load_config

    configs = Path(__file__).parents[1] / "configs"
    candidate = load_config(configs / f"ferl_varied_robust_{name}.yaml")
    assert candidate == load_config(configs / "ferl_varied.yaml").replace(**changes)
