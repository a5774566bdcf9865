"""The floating base's quaternion stays a unit one in state and observation (FerlSimulator)."""

import numpy as np
import pytest

from ferl_drake.control.observation import OBS
from ferl_drake.control.policy import PolicyFile
from ferl_drake.diagram import build_diagram, hold_still_feedback
from ferl_drake.model import PlantOptions
from ferl_drake.resources import shipped_policy


def _policy_diagram(name, **kw):
    pf = PolicyFile.load(shipped_policy(name))
    return build_diagram(pf.default_case, feedback=pf, **kw)

Q = slice(OBS["quat_w"], OBS["quat_z"] + 1)


def _max_norm_error(fd, seconds: float) -> tuple[float, float]:
    """max |‖q‖ − 1| over a rollout, in the plant state and in the observation output."""
    ctx = fd.create_context()
    sim = fd.simulator(ctx)
    sim.Initialize()
    pc = fd.plant.GetMyContextFromRoot(ctx)
    obs_port = fd.diagram.GetOutputPort("observation")
    worst_state = worst_obs = 0.0
    for k in range(1, int(round(seconds / 0.01)) + 1):
        sim.AdvanceTo(k * 0.01)
        q = fd.plant.GetPositions(pc)
        if fd.layout.floating:
            worst_state = max(worst_state, abs(np.linalg.norm(q[:4]) - 1.0))
        worst_obs = max(worst_obs, abs(np.linalg.norm(obs_port.Eval(ctx)[Q]) - 1.0))
    return worst_state, worst_obs


@pytest.mark.parametrize("name", ["rl_v2_s0_8M", "ferl_fixed_v2_s0_8M", "ferl_varied_v2_ds0_s2_8M"])
def test_policy_rollout_keeps_a_unit_quaternion_for_60_s(name):
    fd = _policy_diagram(name)
    state, obs = _max_norm_error(fd, 60.0)
    assert state <= 1e-9 and obs <= 1e-9


@pytest.mark.parametrize("hung", [False, True])
def test_feedforward_alone_keeps_a_unit_quaternion_for_60_s(hung):
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(),
                       hang_height=1.2 if hung else None)
    state, obs = _max_norm_error(fd, 60.0)
    assert state <= 1e-9 and obs <= 1e-9


def test_drake_alone_drifts_and_the_option_keeps_it():
    """The control: without the renormalization Drake's quaternion leaves the unit sphere
    (what the policies shipped before the mend saw), and FerlSimulator then steps exactly as
    Drake's Simulator does."""
    from pydrake.systems.analysis import Simulator

    fd = _policy_diagram("ferl_varied_v2_ds0_s2_8M",
                         plant_options=PlantOptions(unit_quaternion=False))
    state, _ = _max_norm_error(fd, 5.0)
    assert state > 1e-3
    ctx_a, ctx_b = fd.create_context(), fd.create_context()
    sim_a, sim_b = fd.simulator(ctx_a), Simulator(fd.diagram, ctx_b)
    assert not sim_a.renormalizes
    for sim in (sim_a, sim_b):
        sim.Initialize()
        sim.AdvanceTo(1.0)
    np.testing.assert_array_equal(
        *(fd.plant.GetPositionsAndVelocities(fd.plant.GetMyContextFromRoot(c))
          for c in (ctx_a, ctx_b)))


def test_renormalizing_does_not_change_the_motion_only_the_norm():
    """Drake normalizes before any kinematics and scales the quaternion's rate with its norm,
    so with an action that does not read the observation (the feedforward alone) the mend
    changes the motion only by rounding: both runs' states agree to 1e-9 after 1 s, the
    quaternions once normalized. (A policy reads the raw quaternion: its actions differ.)"""
    out = []
    for unit in (True, False):
        fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(),
                           plant_options=PlantOptions(unit_quaternion=unit))
        ctx = fd.create_context()
        sim = fd.simulator(ctx)
        sim.Initialize()
        sim.AdvanceTo(1.0)
        x = fd.plant.GetPositionsAndVelocities(fd.plant.GetMyContextFromRoot(ctx))
        x[:4] /= np.linalg.norm(x[:4])
        out.append(x)
    assert np.abs(out[0] - out[1]).max() <= 1e-9
