"""A user's own feedback controller in place of the neural policy (docs/api.md).

A hand-written balance heuristic on top of the feedforward, in the ferl_fixed case: hip pitch
and hip roll offsets proportional to torso pitch and roll. It is a plain Drake LeafSystem with an
`observation` input and an `action` output; build_diagram wires it like the NeuralPolicy.
It is an API example, not a solution: hand-tuned this way the robot still falls within a few
seconds — stabilizing the stepping is the policy's job.

    python examples/own_controller.py
"""

import numpy as np
from pydrake.systems.framework import LeafSystem

from ferl_drake.control.observation import rpy
from ferl_drake.diagram import ActionScale, build_diagram


class UprightFeedback(LeafSystem):
    """Offsets of hip pitch and hip roll proportional to torso pitch/roll and their rates."""

    def __init__(self, scale: ActionScale, k_pitch=-0.5, d_pitch=0.0, k_roll=1.0, d_roll=0.0):
        """:param scale: the action scale of the diagram it drives (``fd.action_scale``, or
            ``ActionScale.for_case(case)``): actions are offsets divided by it."""
        super().__init__()
        self.gains = (k_pitch, d_pitch, k_roll, d_roll)
        self.scale = np.tile(scale.joint, 2)
        self.DeclareVectorInputPort("observation", 28)
        self.DeclareVectorOutputPort("action", 8, self.calc_action)

    def calc_action(self, context, output):
        obs = self.get_input_port().Eval(context)
        roll, pitch, _ = rpy(*obs[:4])
        k_p, d_p, k_r, d_r = self.gains
        offsets = np.zeros(8)
        offsets[[1, 5]] = k_p * pitch + d_p * obs[5]  # pitch > 0: torso leans forward
        offsets[0] = -(k_r * roll + d_r * obs[4])  # left hip roll (abduction positive)
        offsets[4] = +(k_r * roll + d_r * obs[4])
        output.SetFromVector(np.clip(offsets / self.scale, -1, 1))


def main(seconds=3.0):
    # The controller divides its offsets by the scale the diagram multiplies them with: the
    # case's own (ferl_fixed: ±0.3 rad on every joint).
    fd = build_diagram("ferl_fixed", feedback=UprightFeedback(ActionScale.for_case("ferl_fixed")))
    context = fd.create_context()  # the robot in its start crouch θ1
    start = fd.diagram.GetOutputPort("base_height").Eval(context)[0]
    simulator = fd.simulator(context)
    simulator.Initialize()
    height = fd.diagram.GetOutputPort("base_height")
    for k in range(1, int(seconds / 0.01) + 1):
        simulator.AdvanceTo(k * 0.01)
        if k % 50 == 0:
            print(f"t = {k * 0.01:.1f} s  torso height {height.Eval(context)[0]:.3f} m")
    return height.Eval(context)[0], start


if __name__ == "__main__":
    main()
