"""The one frozen Setting: built from the config, stored whole in policy files, rebuilt exactly."""

import dataclasses

import numpy as np
import pytest

from ferl_drake.control.feedforward import CONTROL_PERIOD, FeedforwardParams
from ferl_drake.diagram import ActionScale, build_diagram
from ferl_drake.model import PlantOptions
from ferl_drake.resources import CURRENT_MODEL
from ferl_drake.setting import Setting, SettingError


def test_defaults_come_from_their_one_home_and_round_trip():
    s = Setting(case="ferl_fixed")
    assert s.model == CURRENT_MODEL and s.control_period == CONTROL_PERIOD
    assert s.action_scale == ActionScale.for_case("ferl_fixed")
    assert s.plant == PlantOptions() and s.feedforward == FeedforwardParams()
    assert Setting(model="ranger_max").model == CURRENT_MODEL  # the alias names its version
    t = s.replace(plant=PlantOptions(kp=800.0), feedforward=FeedforwardParams(
        double_stance_fraction=0.0))
    assert Setting.from_dict(t.to_dict()) == t


@pytest.mark.parametrize("change, match", [
    ({"case": "walk"}, "setting.case"),
    ({"model": "ranger_max_v9"}, "setting.model"),
    ({"control_period": 0.015}, "whole multiple"),
    ({"control_period": float("nan")}, "control_period"),
    ({"plant": {"kp": 1}}, "must be a PlantOptions"),
])
def test_bad_fields_are_named(change, match):
    with pytest.raises(SettingError, match=match):
        Setting(**change)


def test_bad_stored_settings_are_named():
    good = Setting().to_dict()
    for d, match in [(dict(good, plant={"kd": float("inf")}), "setting.plant"),
                     (dict(good, feedforward={"theta_up": [1, 2]}), "setting.feedforward"),
                     (dict(good, extra=1), "unknown setting fields"),
                     (dict(good, format="x"), "a setting is a"),
                     (dict(good, model="../../etc/passwd"), "setting.model")]:
        with pytest.raises(SettingError, match=match):
            Setting.from_dict(d)


def test_the_config_embeds_it_and_a_policy_file_stores_it_whole(tmp_path):
    from conftest import random_policy

    from ferl_drake.control.policy import PolicyFile, PolicyFileError
    from ferl_drake.resources import case_config
    from ferl_drake.training.config import load_config

    config = load_config(case_config("ferl_varied"))
    s = config.setting()
    assert s.feedforward.double_stance_fraction == config.feedforward.double_stance_fraction
    assert s.action_scale.joint == config.joint_scale
    pf = random_policy(act_dim=9, case="ferl_varied")
    pf.feedforward = dataclasses.asdict(s.feedforward)
    pf.action_scale = s.action_scale.to_dict()
    pf.setting = s.to_dict()
    pf.save(tmp_path / "p.pt")
    loaded = PolicyFile.load(tmp_path / "p.pt")
    assert loaded.trained_setting == s
    # A file whose setting disagrees with its fields is refused.
    pf.setting = s.replace(plant=PlantOptions(kd=10.0)).to_dict()
    with pytest.raises(PolicyFileError, match=r"disagrees with its fields \['plant'\]"):
        pf.save(tmp_path / "q.pt")


def test_a_setting_rebuilds_the_same_env_and_diagram():
    import gymnasium as gym

    import ferl_drake

    s = Setting(case="ferl_fixed", feedforward=FeedforwardParams(double_stance_fraction=0.0),
                plant=PlantOptions(kp=900.0))
    env = gym.make(ferl_drake.ENV_ID, setting=s, disable_env_checker=True).unwrapped
    fd = build_diagram(setting=s)
    assert env.fd.feedforward.params == fd.feedforward.params == s.feedforward
    assert env.fd.plant_options == fd.plant_options == s.plant
    assert env.case.name == fd.case.name == "ferl_fixed"
    # An argument beside it replaces its field, explicitly.
    env2 = gym.make(ferl_drake.ENV_ID, setting=s, plant_options=PlantOptions(),
                    disable_env_checker=True).unwrapped
    assert env2.fd.plant_options == PlantOptions()
    obs, _ = env.reset(seed=1)
    ctx = fd.create_context()
    q = fd.plant.GetPositions(fd.plant.GetMyContextFromRoot(ctx))
    assert np.allclose(env.fd.start_positions(), q)
