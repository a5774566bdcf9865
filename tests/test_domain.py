"""Domain options: masses, inertias, pushes per reset; the friction a foot really feels."""

import gymnasium as gym
import numpy as np
import pytest
from conftest import felt_friction

import ferl_drake
from ferl_drake.domain import DomainOptions, Push
from ferl_drake.model import PlantOptions, combined_friction, ground_friction_for


def _env(**kw):
    return gym.make(ferl_drake.ENV_ID, case="ferl_fixed", **kw).unwrapped


def _mass(env):
    return env.fd.plant.CalcTotalMass(env._plant_context)


def test_masses_and_inertias_change_per_reset_and_never_accumulate():
    env = _env()
    env.reset(seed=0)
    nominal = _mass(env)
    torso = env.fd.plant.GetBodyByName("torso")
    m_torso = torso.get_mass(env._plant_context)
    for _ in range(2):  # twice: scaled from the defaults, not from the last episode
        env.reset(seed=0, options={"domain": {"torso_mass_scale": 1.1}})
        assert _mass(env) == pytest.approx(nominal + 0.1 * m_torso)
    env.reset(seed=0, options={"domain": DomainOptions(mass_scale=1.5, inertia_scale=2.0)})
    assert _mass(env) == pytest.approx(1.5 * nominal)
    now = torso.CalcSpatialInertiaInBodyFrame(env._plant_context)
    com = now.get_com()
    default = torso.default_spatial_inertia()
    ratio = now.Shift(com).CalcRotationalInertia().get_moments() / \
        default.Shift(com).CalcRotationalInertia().get_moments()
    np.testing.assert_allclose(ratio, 3.0)  # 1.5 (mass) × 2 (inertia)
    env.reset(seed=0)  # no option: back to the env's own (nominal) domain
    assert _mass(env) == pytest.approx(nominal)
    heavy = _env(domain=DomainOptions(torso_mass_scale=1.1))
    heavy.reset(seed=0)
    assert _mass(heavy) == pytest.approx(nominal + 0.1 * m_torso)


def test_a_forward_push_speeds_the_torso_up_only_while_it_acts():
    def vx_trace(domain):
        env = _env()
        env.reset(seed=0, options={"domain": domain})
        return np.array([env.step(np.zeros(8))[4]["vx"] for _ in range(60)])

    still = vx_trace(None)
    pushed = vx_trace({"push": {"force": (200.0, 0.0, 0.0), "start": 0.3, "duration": 0.1}})
    np.testing.assert_allclose(pushed[:30], still[:30], atol=1e-9)  # nothing before it
    # 20 N·s on 49 kg: ~0.4 m/s more forward speed right after it.
    assert pushed[40] - still[40] > 0.2


def test_effective_friction_is_what_a_foot_feels():
    for mu in (0.3, 0.6, 1.5):
        assert combined_friction(ground_friction_for(mu, 1.0), 1.0) == pytest.approx(mu)
    with pytest.raises(ValueError, match="must be below 2.0"):
        ground_friction_for(2.5, 1.0)
    env = _env(plant_options=PlantOptions(effective_friction=0.6))
    assert felt_friction(env.fd) == pytest.approx(0.6)


@pytest.mark.parametrize("bad,match", [
    ({"mass_scale": 0.0}, "mass_scale must be in"),
    ({"torso_mass_scale": float("nan")}, "torso_mass_scale must be in"),
    ({"gravity": 1}, "unknown domain options"),
    ({"push": {"force": (1.0, 2.0)}}, "Push.force must be 3"),
    ({"push": {"force": (1.0, 0, 0), "duration": 0}}, "duration > 0"),
])
def test_bad_domain_options_are_named(bad, match):
    env = _env()
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options={"domain": bad})
    with pytest.raises(ValueError, match="effective_friction must be > 0"):
        PlantOptions(effective_friction=0.0)
    assert isinstance(Push((1.0, 0.0, 0.0)), Push)
