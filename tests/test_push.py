import numpy as np
from pydrake.systems.primitives import ConstantVectorSource

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.diagram import ActionScale, build_diagram, hold_still_feedback
from ferl_drake.gait.push import largest_push, survives


def standing_diagram():
    theta1 = feedforward_angles(1, 0.0, 0.4, FeedforwardParams())
    return build_diagram("rl", feedback=ConstantVectorSource(theta1 / np.tile(
        ActionScale().joint, 2)))


def test_feedforward_only_robot_falls_without_a_push():
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback())
    r = largest_push(fd, "forward", 0, warmup=0.3, hold=2.0)
    assert r.max_impulse == 0.0 and "falls without a push" in r.reason


def test_standing_robot_survives_small_pushes_and_not_large_ones():
    fd = standing_diagram()
    assert survives(fd, "forward", 5.0, 0, warmup=0.5, hold=2.0)[0]
    ok, why = survives(fd, "forward", 120.0, 0, warmup=0.5, hold=2.0)
    assert not ok and "after the push" in why
    r = largest_push(fd, "left", 0, warmup=0.5, hold=2.0, iterations=4)
    assert 5.0 < r.max_impulse < 60.0 and r.reason == "bisection"
