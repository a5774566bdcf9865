"""Episodes that start along recorded gaits: the env's reset option ``start`` continues a
recording, and the training curriculum draws its starts reproducibly."""

import numpy as np
import pytest

from ferl_drake.domain import Starts, started_from_records
from ferl_drake.env import RangerMaxEnv


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record

    r = record(build_diagram(feedback="ferl_varied_v2_ds0_s0_8M"), seconds=3.0)
    path = tmp_path_factory.mktemp("rec") / "rollout.npz"
    r.save(path)
    return r, path


def _start(r, k):
    return {"base_pose": r.base_pose[k], "base_velocity": r.base_velocity[k],
            "joint_angles": r.joint_angles[k], "joint_velocities": r.joint_velocities[k],
            "k_p": int(r.k_p[k]), "t_p": float(r.t_p[k]), "t_step": float(r.t_step[k])}


def test_a_start_from_a_recorded_state_continues_the_recording(recording):
    """From sample k of a diagram recording, the env under the same policy retraces the
    recording (to the float32 actions the env hands out: ~1e-7 over half a second)."""
    r, _ = recording
    env = RangerMaxEnv(policy="ferl_varied_v2_ds0_s0_8M")
    k = 250
    obs, info = env.reset(seed=0, options={"start": _start(r, k), "init_noise": 0.0})
    assert env.start_height == pytest.approx(r.start_height)  # falls count from the stance
    for j in range(1, 50):
        obs, _, terminated, _, info = env.step(env.policy_action(obs))
        assert not terminated
        assert info["base_height"] == pytest.approx(r.base_pose[k + j][6], abs=1e-5)
        assert np.allclose(obs[10:18], r.joint_angles[k + j], atol=1e-5)
        assert info["k_p"] == r.k_p[k + j]


def test_bad_starts_are_named(recording):
    r, _ = recording
    env = RangerMaxEnv("ferl_varied")
    good = _start(r, 250)
    for change, match in [({"k_p": 7}, "k_p must be 0..3"),
                          ({"joint_angles": np.zeros(7)}, "joint_angles must be 8"),
                          ({"base_pose": np.r_[2.0, 0, 0, 0, 0, 0, 0.9]}, "unit one"),
                          ({"extra": 1}, "needs exactly")]:
        with pytest.raises(ValueError, match=match):
            env.reset(seed=0, options={"start": {**good, **change}})
    with pytest.raises(ValueError, match="exclude each other"):
        env.reset(seed=0, options={"start": good, "joint_angles": np.zeros(8)})


def test_the_curriculum_draws_recorded_starts_reproducibly(recording):
    from ferl_drake.training.config import ConfigError, TrainConfig

    r, path = recording
    starts = Starts(rollouts=(str(path),), probability=0.5, after=1.0)
    assert len(starts.states()) == int(np.sum(r.t >= 1.0))
    env = started_from_records(RangerMaxEnv("ferl_varied"), starts)
    drawn = [env.reset(seed=s)[1]["start"] for s in range(40)]
    assert drawn == [env.reset(seed=s)[1]["start"] for s in range(40)]
    assert 8 < sum(d is not None for d in drawn) < 32  # about half
    obs, info = env.reset(seed=next(s for s, d in enumerate(drawn) if d is not None))
    assert obs[7] > 0.5  # a start at speed, not from rest
    c = TrainConfig().replace(**{"starts.rollouts": [str(path)], "starts.probability": 0.3})
    assert c.starts.active
    with pytest.raises(ConfigError, match="needs starts.rollouts"):
        TrainConfig().replace(**{"starts.probability": 0.3})
    with pytest.raises(ConfigError, match="starts.rollouts"):
        TrainConfig().replace(**{"starts.rollouts": [str(path) + ".missing"],
                                 "starts.probability": 0.3})


@pytest.mark.parametrize("config", ["ferl_varied_robust_starts.yaml",
                                    "ferl_fixed_robust_starts.yaml",
                                    "ferl_fixed_robust_starts_frictions.yaml"])
def test_each_starts_config_draws_on_recordings_of_its_own_case(config):
    """Candidate C's shipped recordings (analysis/record_starts.py): each config starts its
    case's episodes only from that case's own gaits, at its feedforward's period, with at least
    20 s of usable states per recording."""
    from pathlib import Path

    from ferl_drake.gait.record import Rollout
    from ferl_drake.training.config import load_config

    root = Path(__file__).parents[1]
    c = load_config(root / "configs" / config)
    assert c.starts.active and len(c.starts.rollouts) == 3
    for path in c.starts.rollouts:
        r = Rollout.load(root / path)
        assert r.case == c.case, path
        usable = Starts(rollouts=(str(root / path),), probability=1.0,
                        after=c.starts.after).states()
        assert len(usable) * r.dt >= 20.0, path
        if c.case == "ferl_fixed":
            assert {s["t_step"] for s in usable} == {0.4}
