"""The robot spec: Ranger Max as data, and every bad field named before any simulation."""

import dataclasses
from pathlib import Path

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
    ({"terminate_on_contact": ("torso", "left_elbow")},
     "terminate_on_contact: 'left_elbow' is not a body"),
    ({"terminate_on_contact": ("left_thigh",)}, "'left_thigh' has no collision geometry"),
    ({"terminate_on_contact": ("torso", "left_shank")}, None),  # knee caps collide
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
                          ({"fall_drop": float("nan")}, "fall_drop"),
                          ({"terminate_on_contact": ("torso", "left_foot")},
                           "terminate_on_contact must be distinct bodies other than the feet"),
                          ({"terminate_on_contact": ("torso", "torso")},
                           "terminate_on_contact must be distinct")]:
        with pytest.raises(SpecError, match=match):
            check_fields(dataclasses.replace(RANGER_MAX, **change))


@pytest.mark.parametrize("varied, ds", [(False, 0.25), (False, 0.0), (True, 0.25),
                                        (True, 0.0)])
def test_the_spec_feedforward_is_the_shipped_machine_bit_for_bit(varied, ds):
    """1,000 ticks of the spec-built C++ machine and control.feedforward's, fixed T or a T_step
    input that changes every tick: states and outputs identical to the last bit."""
    import numpy as np
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource

    from ferl_drake.control.feedforward import FeedforwardParams, _symbolic_machine
    from ferl_drake.robot import feedforward_system

    params = FeedforwardParams(double_stance_fraction=ds)
    spec = dataclasses.replace(RANGER_MAX, states=tuple(
        dataclasses.replace(s, fraction=ds) if s.duration == "period_fraction" else s
        for s in RANGER_MAX.states))
    t_step = None if varied else 0.4
    rng = np.random.default_rng(0)
    logs = []
    for build in (lambda: _symbolic_machine(params, 0.01, True, t_step),
                  lambda: feedforward_system(spec, 0.01, t_step)):
        builder = DiagramBuilder()
        m = builder.AddSystem(build())
        src = None
        if varied:
            src = builder.AddSystem(ConstantVectorSource([0.4]))
            builder.Connect(src.get_output_port(), m.get_input_port())
        d = builder.Build()
        ctx = d.CreateDefaultContext()
        m.GetMyMutableContextFromRoot(ctx).get_mutable_discrete_state_vector().SetFromVector(
            [0.0, 0.0, 0.4])
        sim = Simulator(d, ctx)
        sim.Initialize()
        mc = m.GetMyContextFromRoot(ctx)
        rows, rng = [], np.random.default_rng(0)
        for tick in range(1, 1001):
            if varied:
                src.get_mutable_source_value(src.GetMyMutableContextFromRoot(ctx)) \
                    .set_value(np.array([rng.uniform(0.2, 0.6)]))
            sim.AdvanceTo(tick * 0.01)
            rows.append(np.r_[mc.get_discrete_state_vector().value(),
                              m.get_output_port().Eval(mc)])
        logs.append(np.array(rows))
    assert np.array_equal(logs[0], logs[1])
    assert len(set(logs[0][:, 0])) == 4  # every state visited


def test_the_contact_end_rl_config_is_the_quadrupeds_but_for_its_robot():
    """configs/quadruped_contact_end_rl.yaml changes only env.robot, and its runs' name
    (quadruped_contact_end_rl_sN) parses to that robot."""
    from ferl_drake.resources import parse_policy_name
    from ferl_drake.training.config import load_config

    configs = Path(__file__).parents[1] / "configs"
    ended = load_config(configs / "quadruped_contact_end_rl.yaml")
    assert ended.env.robot == "quadruped_contact_end"
    assert ended.replace(**{"env.robot": "quadruped"}) == load_config(configs / "quadruped_rl.yaml")
    assert parse_policy_name("quadruped_contact_end_rl_s0_8M")["robot"] == "quadruped_contact_end"


def test_a_spec_file_can_extend_another_and_replace_fields(tmp_path):
    """``extends``: the shipped quadruped_contact_end is the quadruped with two fields
    replaced; a variant of a file-based base keeps that base's model found from the base's
    folder; a circle, a missing base and a bad value are named."""
    from ferl_drake.resources import find_robot_spec
    from ferl_drake.robot import load_spec

    base, variant = find_robot_spec("quadruped"), find_robot_spec("quadruped_contact_end")
    assert variant.terminate_on_contact == ("torso",) and variant.name == "quadruped_contact_end"
    assert dataclasses.replace(variant, name=base.name, terminate_on_contact=()) == base
    check(variant)
    # a base in another folder whose model path is relative to it
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "dog.yaml").write_text(
        "extends: quadruped\nname: dog\nmodel: ../dog.sdf\n")
    (tmp_path / "robots" / "heavy.yaml").write_text("extends: dog.yaml\nname: heavy\nkp: 300\n")
    heavy = load_spec(tmp_path / "robots" / "heavy.yaml")
    assert heavy.kp == 300.0 and heavy.model == str((tmp_path / "dog.sdf").resolve())
    assert heavy.states == base.states
    for text, match in [("extends: loop.yaml\nname: loop\n", "goes round in a circle"),
                        ("extends: poodle\nname: p\n", "no shipped robot spec 'poodle'"),
                        ("extends: [quadruped]\nname: p\n", "extends must be"),
                        ("extends: quadruped\nwings: 2\n", r"unknown fields \['wings'\]")]:
        (tmp_path / "loop.yaml").write_text(text)
        with pytest.raises(SpecError, match=match):
            load_spec(tmp_path / "loop.yaml")
    # a chain of distinct files is bounded too (one line, not Python's recursion limit)
    for i in range(12):
        base = "quadruped" if i == 0 else f"v{i - 1}.yaml"
        (tmp_path / f"v{i}.yaml").write_text(f"extends: {base}\nname: v{i}\n")
    assert load_spec(tmp_path / "v6.yaml").name == "v6"
    with pytest.raises(SpecError, match="more than 8 specs extend one another"):
        load_spec(tmp_path / "v11.yaml")
