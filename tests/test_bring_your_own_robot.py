"""docs/robots.md's example in seconds: a small biped from its SDF to a spec, the env, a
short PPO run and its gait; the spec's checks on a robot that is not Ranger Max."""

import json
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ferl_drake
from ferl_drake.resources import checkout_script
from ferl_drake.robot import SpecError, check, load_spec

ROOT = Path(__file__).parents[1]


@pytest.fixture(scope="module")
def example():
    return checkout_script("examples/bring_your_own_robot.py")


def test_the_example_runs_from_sdf_to_a_trained_gait(example, tmp_path):
    result = example.main(["--out", str(tmp_path), "--steps", "256", "--episodes", "2",
                           "--seconds", "1.5"])
    assert json.loads((tmp_path / "result.json").read_text()) == json.loads(
        json.dumps(result))
    trained = result["trained"]["0"]
    assert trained["episodes"] == 2 and 0 <= trained["falls"] <= 2
    assert sum(trained["gaits"].values()) == 2


def test_the_small_biped_is_its_spec_and_a_gymnasium_env(example, tmp_path):
    from gymnasium.utils.env_checker import check_env

    spec = load_spec(example.write_biped(tmp_path))
    check(spec)
    assert len(spec.joints) == 8 and spec.observation_size == 10 + 16 + 2
    for case, n_act in (("rl", 8), ("ferl_fixed", 8), ("ferl_varied", 9)):
        env = gym.make(ferl_drake.ROBOT_ENV_ID, spec=spec, case=case)
        assert env.action_space.shape == (n_act,)
    check_env(env.unwrapped, skip_render_check=True)
    # The start pose: the lowest contact sphere on the ground, the crouch of the spec.
    u = env.unwrapped
    obs, info = u.reset(seed=0, options={"init_noise": 0.0})
    assert np.allclose(obs[10:18], spec.stance)
    plant, inspector = u.rd.plant, u.rd.scene_graph.model_inspector()
    bottoms = []
    for foot in spec.feet:
        body = plant.GetBodyByName(foot)
        X = plant.EvalBodyPoseInWorld(u.plant_context, body)
        bottoms += [X.multiply(inspector.GetPoseInFrame(g).translation())[2]
                    - inspector.GetShape(g).radius()
                    for g in plant.GetCollisionGeometriesForBody(body)]
    assert min(bottoms) == pytest.approx(0.0, abs=1e-12) and max(bottoms) < 2e-3


def test_the_feedforward_lifts_the_spec_leg_by_the_cosine_law(example, tmp_path):
    """Hung in place of a plant: the spec machine's targets over the first lift are Eq. 1."""
    from pydrake.systems.analysis import Simulator

    from ferl_drake.robot import feedforward_system

    spec = load_spec(example.write_biped(tmp_path))
    m = feedforward_system(spec, 0.01, spec.fixed_t_step)
    ctx = m.CreateDefaultContext()
    ctx.get_mutable_discrete_state_vector().SetFromVector([0.0, 0.0, spec.fixed_t_step])
    sim = Simulator(m, ctx)
    knee = spec.joints.index("left_knee")
    lift = next(t for t in spec.states[0].targets if t.joint == "left_knee")
    for tick in range(1, 30):
        t_p = ctx.get_discrete_state_vector().value()[1]
        want = lift.start + (lift.end - lift.start) * 0.5 * (
            1 - np.cos(2 * np.pi * t_p / spec.fixed_t_step))
        assert m.get_output_port().Eval(ctx)[knee] == pytest.approx(want, abs=1e-12)
        sim.AdvanceTo(tick * 0.01)


@pytest.mark.parametrize("edit, match", [
    (lambda d: d.update(feet=["left_foot", "left_hand"]), "foot 'left_hand' is not a body"),
    (lambda d: d["states"][0]["targets"][0].update(joint="left_hip"),
     "target of an unknown joint 'left_hip'"),
    (lambda d: d.update(base_body="pelvis"), "base_body 'pelvis'"),
    (lambda d: d.update(model="missing.sdf"), "model file not found"),
])
def test_a_bad_spec_of_the_small_biped_is_named(example, tmp_path, edit, match):
    import yaml

    example.write_biped(tmp_path)
    data = example.biped_spec("small_biped.sdf")
    edit(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError, match=match):
        gym.make(ferl_drake.ROBOT_ENV_ID, spec=str(path))
