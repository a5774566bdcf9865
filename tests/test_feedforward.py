import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from ferl_drake.control.feedforward import (
    DOUBLE_STANCE_1,
    DOUBLE_STANCE_2,
    LEFT_LIFT,
    RIGHT_LIFT,
    FeedforwardParams,
    FeedforwardStateMachine,
    advance_phase,
    feedforward_angles,
)

P = FeedforwardParams()


def eq1(t_p, t_step):
    th1, th2 = np.array(P.theta_down), np.array(P.theta_up)
    return th1 + (th2 - th1) * (1 - math.cos(2 * math.pi * t_p / t_step)) / 2


def run_machine(seconds, t_step=0.4, varied_input=None, params=P):
    builder = DiagramBuilder()
    ff = FeedforwardStateMachine(params, 0.01, t_step=None if varied_input else t_step)
    builder.AddSystem(ff.system)
    if varied_input is not None:
        src = builder.AddSystem(ConstantVectorSource([varied_input]))
        builder.Connect(src.get_output_port(), ff.GetInputPort("t_step"))
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    sim = Simulator(diagram, ctx)
    sim.Initialize()
    fctx = ff.GetMyContextFromRoot(ctx)
    log = []
    for k in range(int(round(seconds / 0.01)) + 1):
        sim.AdvanceTo(k * 0.01)
        log.append((ff.GetOutputPort("phase").Eval(fctx).copy(),
                    ff.GetOutputPort("joint_angles").Eval(fctx).copy()))
    return log


def test_reference_functions_follow_equation_1():
    for t_p in (0.0, 0.05, 0.1, 0.2, 0.33):
        a = feedforward_angles(LEFT_LIFT, t_p, 0.4, P)
        np.testing.assert_allclose(a[1:4], eq1(t_p, 0.4))
        np.testing.assert_allclose(a[5:8], P.theta_down)  # the stance leg holds θ1
        assert a[0] == a[4] == 0.0  # hip roll stays 0
        b = feedforward_angles(RIGHT_LIFT, t_p, 0.4, P)
        np.testing.assert_allclose(b[5:8], eq1(t_p, 0.4))
        np.testing.assert_allclose(b[1:4], P.theta_down)
    for k in (DOUBLE_STANCE_1, DOUBLE_STANCE_2):
        np.testing.assert_allclose(feedforward_angles(k, 0.05, 0.4, P),
                                   [0, *P.theta_down, 0, *P.theta_down])
    # Top of the lift at half the period.
    np.testing.assert_allclose(feedforward_angles(LEFT_LIFT, 0.2, 0.4, P)[1:4], P.theta_up)


def test_system_output_matches_equation_1_at_every_tick():
    for (k_p, t_p), angles in run_machine(2.0):
        np.testing.assert_allclose(angles, feedforward_angles(int(k_p), t_p, 0.4, P),
                                   atol=1e-12)


def test_states_switch_in_order_with_the_documented_durations():
    log = run_machine(2.0)
    ks = np.array([int(p[0]) for p, _ in log])
    changes = np.flatnonzero(np.diff(ks)) + 1
    order = ks[changes]
    expected = [DOUBLE_STANCE_1, RIGHT_LIFT, DOUBLE_STANCE_2, LEFT_LIFT] * 2
    assert list(order[:8]) == expected
    durations = np.diff(changes) * 0.01
    # lift = T_step = 0.4 s, double stance = 0.25 T_step = 0.1 s
    np.testing.assert_allclose(durations[:6], [0.1, 0.4, 0.1, 0.4, 0.1, 0.4], atol=1e-9)


def test_a_zero_double_stance_lasts_one_tick():
    """double_stance_fraction = 0 (the double-stance experiment, docs/stance_bounce.md): the
    machine keeps its four states, each double stance for one control tick."""
    zero = FeedforwardParams(double_stance_fraction=0.0)
    log = run_machine(2.0, params=zero)
    ks = np.array([int(p[0]) for p, _ in log])
    changes = np.flatnonzero(np.diff(ks)) + 1
    assert list(ks[changes][:4]) == [DOUBLE_STANCE_1, RIGHT_LIFT, DOUBLE_STANCE_2, LEFT_LIFT]
    np.testing.assert_allclose(np.diff(changes)[:4] * 0.01, [0.01, 0.4, 0.01, 0.4], atol=1e-9)
    k, t = LEFT_LIFT, 0.0
    for (k_p, t_p), _ in log[1:]:
        k, t = advance_phase(k, t, 0.4, 0.01, zero)
        assert (int(k_p), t_p) == (k, pytest.approx(t, abs=1e-9))


def test_system_matches_the_python_reference_rules():
    k, t = LEFT_LIFT, 0.0
    for (k_p, t_p), _ in run_machine(1.5)[1:]:
        k, t = advance_phase(k, t, 0.4, 0.01, P)
        assert (int(k_p), t_p) == (k, pytest.approx(t, abs=1e-9))


def test_varied_period_comes_from_the_input_port():
    log = run_machine(1.2, varied_input=0.2)
    ks = np.array([int(p[0]) for p, _ in log])
    first_switch = np.flatnonzero(ks != LEFT_LIFT)[0]
    assert first_switch * 0.01 == pytest.approx(0.2)
    # The top of a 0.2 s lift comes at 0.1 s.
    np.testing.assert_allclose(log[10][1][1:4], P.theta_up, atol=1e-9)


def test_disabled_feedforward_outputs_zeros_but_keeps_the_clock():
    builder = DiagramBuilder()
    ff = FeedforwardStateMachine(P, 0.01, enabled=False)
    builder.AddSystem(ff.system)
    diagram = builder.Build()
    ctx = diagram.CreateDefaultContext()
    Simulator(diagram, ctx).AdvanceTo(0.55)
    fctx = ff.GetMyContextFromRoot(ctx)
    assert np.all(ff.GetOutputPort("joint_angles").Eval(fctx) == 0)
    assert int(ff.GetOutputPort("phase").Eval(fctx)[0]) == RIGHT_LIFT  # 0.4 lift + 0.1 stance


def test_bad_params_are_rejected():
    with pytest.raises(ValueError, match="3 finite angles"):
        FeedforwardParams(theta_down=(0.1, 0.2))
    for bad in ((0.1, 0.2, float("nan")), (0.1, 0.2, float("inf")), (0.1, 0.2, 1e9),
                (0.1, "0.2", 0.3), (0.1, 0.2, True), "abc"):
        with pytest.raises(ValueError, match="theta_up needs 3 finite angles"):
            FeedforwardParams(theta_up=bad)
    for bad in (float("nan"), "0.25", 5.0):
        with pytest.raises(ValueError, match="double_stance_fraction"):
            FeedforwardParams(double_stance_fraction=bad)
    with pytest.raises(ValueError, match="double_stance_fraction"):
        FeedforwardParams(double_stance_fraction=-1)
