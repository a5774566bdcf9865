import numpy as np
import pytest
from pydrake.systems.framework import LeafSystem

from ferl_drake.control.feedforward import FeedforwardParams, feedforward_angles
from ferl_drake.diagram import ActionScale, build_diagram, hold_still_feedback


def simulate(fd, seconds):
    ctx = fd.create_context()
    pc = fd.plant.GetMyMutableContextFromRoot(ctx)
    q0 = fd.plant.GetPositions(pc)
    sim = fd.simulator(ctx)
    sim.Initialize()
    feet = [fd.plant.GetBodyByName(n) for n in ("left_foot", "right_foot")]
    t, lf, rf, z = [], [], [], []
    for k in range(1, int(round(seconds / 0.01)) + 1):
        sim.AdvanceTo(k * 0.01)
        t.append(k * 0.01)
        lf.append(fd.plant.EvalBodyPoseInWorld(pc, feet[0]).translation()[2])
        rf.append(fd.plant.EvalBodyPoseInWorld(pc, feet[1]).translation()[2])
        z.append(fd.plant.GetPositions(pc)[6] if fd.layout.floating else np.nan)
    return np.array(t), np.array(lf), np.array(rf), np.array(z), q0


def test_hung_robot_steps_its_feet_alternately():
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(), hang_height=1.5)
    t, lf, rf, _, _ = simulate(fd, 2.0)
    lift_l, lift_r = lf - lf.min(), rf - rf.min()
    assert lift_l.max() > 0.08 and lift_r.max() > 0.08  # PD-tracked lift of ~0.1 m
    # Each foot is up while the other is down, and the peaks alternate every 0.5 s.
    up_l, up_r = lift_l > 0.04, lift_r > 0.04
    assert not np.any(up_l & up_r)
    peaks_l = t[(lift_l > 0.95 * lift_l.max())]
    peaks_r = t[(lift_r > 0.95 * lift_r.max())]
    assert abs(((peaks_r.mean() - peaks_l.mean()) % 1.0) - 0.5) < 0.05


def test_robot_on_the_ground_falls_with_the_feedforward_alone():
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback())
    t, _, _, z, q0 = simulate(fd, 3.0)
    assert z[:20].min() > q0[6] - 0.05  # starts standing
    assert z.min() < q0[6] - 0.4  # the paper: "the robot falls quickly"


def test_a_users_own_controller_replaces_the_policy():
    class HoldPosture(LeafSystem):
        """rl case: command θ1 through the action port, reading the observation."""

        def __init__(self):
            super().__init__()
            self.seen = 0
            self.DeclareVectorInputPort("observation", 28)
            self.DeclareVectorOutputPort("action", 8, self.calc)

        def calc(self, context, out):
            obs = self.get_input_port().Eval(context)
            assert obs.shape == (28,)
            self.seen += 1
            th1 = feedforward_angles(1, 0.0, 0.4, FeedforwardParams())
            out.SetFromVector(th1 / np.tile([0.3, 1.0, 1.0, 0.6], 2))

    ctrl = HoldPosture()
    fd = build_diagram("rl", feedback=ctrl)
    _, _, _, z, q0 = simulate(fd, 2.0)
    assert ctrl.seen > 100
    assert abs(z[-1] - q0[6]) < 0.02  # holds the standing posture


def test_feedback_with_the_wrong_action_size_is_rejected():
    with pytest.raises(ValueError, match="size 8.*takes 9"):
        build_diagram("ferl_varied", feedback=hold_still_feedback("ferl_fixed"))


def test_unknown_case_is_rejected():
    with pytest.raises(ValueError, match="unknown case 'walk'"):
        build_diagram("walk")


def test_diagram_graphviz_shows_the_ferl_structure():
    fd = build_diagram("ferl_varied")
    dot = fd.diagram.GetGraphvizString(max_depth=1)
    for name in ("feedforward", "adder", "action_scale", "desired_state", "plant"):
        assert name in dot


def test_the_own_controller_example_runs():
    import runpy
    from pathlib import Path

    example = runpy.run_path(str(Path(__file__).parents[1] / "examples" / "own_controller.py"))
    height, start = example["main"](seconds=1.0)
    assert abs(height - start) < 0.1  # still up after 1 s (it falls later, as documented)


def test_the_own_controller_example_applies_the_offsets_it_means():
    """The joint targets minus the feedforward are the controller's offsets in radians
    (k_pitch · pitch on both hip pitches): its scale is the diagram's, not another case's."""
    import runpy
    from pathlib import Path

    from ferl_drake.control.observation import rpy

    example = runpy.run_path(str(Path(__file__).parents[1] / "examples" / "own_controller.py"))
    fd = build_diagram("ferl_fixed", feedback=example["UprightFeedback"](
        ActionScale.for_case("ferl_fixed"), k_pitch=-0.5, k_roll=0.0))
    ctx = fd.create_context()
    sim = fd.simulator(ctx)
    sim.Initialize()
    sim.AdvanceTo(0.3)  # the torso has pitched a little
    obs = fd.diagram.GetOutputPort("observation").Eval(ctx)
    pitch = rpy(*obs[:4])[1]
    assert abs(pitch) > 1e-3
    adder = fd.diagram.GetSubsystemByName("adder")
    ff = fd.feedforward.GetOutputPort("joint_angles").Eval(fd.feedforward.system
                                                           .GetMyContextFromRoot(ctx))
    offsets = adder.get_output_port().Eval(adder.GetMyContextFromRoot(ctx)) - ff
    np.testing.assert_allclose(offsets[[1, 5]], -0.5 * pitch, rtol=1e-9, atol=1e-12)


def test_meshcat_visualization_can_be_added():
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback(), meshcat=meshcat)
    empty = len(meshcat.StaticHtml())
    fd.simulator().AdvanceTo(0.05)
    # The robot's geometry is in the scene (an empty Meshcat has no such path) and the page
    # grew by its meshes.
    assert not Meshcat().HasPath("/drake/illustration/ranger_max/torso")
    assert meshcat.HasPath("/drake/illustration/ranger_max/torso")
    assert len(meshcat.StaticHtml()) > empty
