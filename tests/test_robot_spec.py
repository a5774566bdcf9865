"""The robot spec: Ranger Max as data, and every bad field named before any simulation."""

import dataclasses

import pytest

from ferl_drake.robot import RANGER_MAX, JointTarget, SpecError, State, check, check_fields


def test_ranger_max_as_a_spec_is_what_the_code_uses():
    from ferl_drake.control.feedforward import FeedforwardParams, crouch_angles
    from ferl_drake.control.observation import OBS_DIM
    from ferl_drake.model import JOINT_NAMES

    check(RANGER_MAX)
    assert RANGER_MAX.joints == JOINT_NAMES and RANGER_MAX.observation_size == OBS_DIM
    assert RANGER_MAX.stance == tuple(crouch_angles(FeedforwardParams()))
    assert [s.duration for s in RANGER_MAX.states] == ["period", "period_fraction"] * 2
    lifted = {t.joint for t in RANGER_MAX.states[0].targets}
    assert lifted == {"left_hip_pitch", "left_knee", "left_ankle"}


@pytest.mark.parametrize("change, match", [
    ({"joints": RANGER_MAX.joints[:4] + ("right_elbow",) + RANGER_MAX.joints[5:]},
     r"joints \['right_elbow'\] are not in the model"),
    ({"feet": ("left_foot", "left_hand")}, "foot 'left_hand' is not a body"),
    ({"feet": ("left_foot", "torso")}, None),  # torso has collision spheres: allowed
    ({"base_body": "pelvis"}, "base_body 'pelvis'"),
    ({"model": "ranger_max_v9"}, "no shipped robot model"),
    ({"model": "/nonexistent/robot.sdf"}, "model file not found"),
])
def test_a_spec_that_does_not_fit_its_model_is_named(change, match):
    spec = dataclasses.replace(RANGER_MAX, **change)
    if match is None:
        check(spec)
        return
    with pytest.raises(SpecError, match=match):
        check(spec)


@pytest.mark.parametrize("states, match", [
    ((State("a", "period", targets=(JointTarget("left_wing", "constant"),)),),
     "target of an unknown joint 'left_wing'"),
    ((State("a", "fixed", seconds=0.0),), "seconds > 0"),
    ((State("a", "fixed", seconds=-1.0),), "seconds > 0"),
    ((State("a", "sometimes"),), "duration must be one of"),
    ((State("a", "period", targets=(JointTarget("left_knee", "spline"),)),), "law must be"),
    ((State("a", "period", targets=(JointTarget("left_knee", "linear", 0, float("inf")),)),),
     "must be finite"),
    ((), "at least one state"),
])
def test_bad_feedforward_states_are_named(states, match):
    with pytest.raises(SpecError, match=match):
        check_fields(dataclasses.replace(RANGER_MAX, states=states))


def test_bad_observation_reward_and_gains_are_named(tmp_path):
    for change, match in [({"observation": ("base_quaternion", "foot_forces")},
                           r"unknown observation parts \['foot_forces'\]"),
                          ({"reward": ("alive", "style")}, "unknown reward terms"),
                          ({"kp": 0.0}, "kp must be > 0"),
                          ({"stance": (0.0,) * 7}, "one finite angle per joint"),
                          ({"fall_drop": float("nan")}, "fall_drop")]:
        with pytest.raises(SpecError, match=match):
            check_fields(dataclasses.replace(RANGER_MAX, **change))
