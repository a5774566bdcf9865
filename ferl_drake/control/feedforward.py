"""The feedforward: a four-state stepping machine (Ye & Wang 2023, Sec. 2.2) as a LeafSystem."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.symbolic import Expression, Variable, cos, floor, if_then_else
from pydrake.symbolic import max as sym_max
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, SymbolicVectorSystem

# States of the machine, in the order the paper's Fig. 2 cycles through them.
LEFT_LIFT, DOUBLE_STANCE_1, RIGHT_LIFT, DOUBLE_STANCE_2 = 0, 1, 2, 3
_TOL = 1e-6  # phase-time tolerance for switching on an exact multiple of the period
CONTROL_PERIOD = 0.01  # s: the paper's control step (env step, feedforward tick); its one home


@dataclasses.dataclass(frozen=True)
class FeedforwardParams:
    """θ1 (foot down) and θ2 (top of lift) for hip pitch, knee, ankle; see docs/control.md."""

    theta_down: tuple[float, float, float] = (0.15, 0.30, 0.15)
    theta_up: tuple[float, float, float] = (0.55, 1.10, 0.55)
    double_stance_fraction: float = 0.25  # double-stance time as a fraction of T_step
    min_t_step: float = 0.05  # guard against a zero or negative commanded period

    def __post_init__(self):
        for name in ("theta_down", "theta_up"):
            angles = getattr(self, name)
            if not (isinstance(angles, (tuple, list)) and len(angles) == 3 and all(
                    _real(a) and abs(a) <= math.pi for a in angles)):
                raise ValueError(f"{name} needs 3 finite angles within ±π rad (hip pitch, knee, "
                                 f"ankle), got {angles!r}")
        if not (_real(self.double_stance_fraction) and 0 <= self.double_stance_fraction <= 4):
            raise ValueError(f"double_stance_fraction must be a number in [0, 4], got "
                             f"{self.double_stance_fraction!r}")
        if not (_real(self.min_t_step) and 0 < self.min_t_step <= 10):
            raise ValueError(f"min_t_step must be a number in (0, 10] s, got "
                             f"{self.min_t_step!r}")


def _real(x) -> bool:
    """A finite real number (bools and strings are not)."""
    return isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, bool) \
        and math.isfinite(x)


def feedforward_angles(k_p: int, t_p: float, t_step: float, params: FeedforwardParams):
    """The 8 canonical joint targets in machine state k_p at phase time t_p; hip roll is 0."""
    th1 = params.theta_down
    stance = [0.0, *th1]
    if k_p == LEFT_LIFT or k_p == RIGHT_LIFT:
        s = 0.5 * (1.0 - math.cos(2.0 * math.pi * t_p / t_step))
        lift = [0.0] + [a + (b - a) * s for a, b in zip(th1, params.theta_up)]
        return np.array(lift + stance if k_p == LEFT_LIFT else stance + lift)
    return np.array(stance + stance)


def crouch_angles(params: FeedforwardParams) -> np.ndarray:
    """The 8 canonical angles of the foot-down posture θ1 (both legs; the start pose)."""
    return np.array([0.0, *params.theta_down, 0.0, *params.theta_down])


def state_duration(k_p: int, t_step: float, params: FeedforwardParams) -> float:
    if k_p in (LEFT_LIFT, RIGHT_LIFT):
        return t_step
    return params.double_stance_fraction * t_step


def advance_phase(k_p: int, t_p: float, t_step: float, dt: float, params: FeedforwardParams):
    """One tick of the machine: phase time grows by dt; at the end of a state, the next begins."""
    t_p += dt
    if t_p >= state_duration(k_p, t_step, params) - _TOL:
        return (k_p + 1) % 4, 0.0
    return k_p, t_p


def _symbolic_machine(params: FeedforwardParams, period: float, enabled: bool,
                      t_step: float | None) -> SymbolicVectorSystem:
    """The machine as x[n+1] = f(x[n], u[n]), y = g(x): the same rules as advance_phase and
    feedforward_angles, written symbolically so Drake evaluates them in C++."""
    k, t, t_held = Variable("k_p"), Variable("t_p"), Variable("t_step_held")
    inputs = []
    if t_step is None:
        u = Variable("t_step")
        inputs = [u]
        t_in = sym_max(u, params.min_t_step)
    else:
        t_in = Expression(t_step)
    is_lift = abs(k - 2.0 * floor(k / 2.0)) < 0.5  # k_p = 0 or 2
    duration = if_then_else(is_lift, t_in, params.double_stance_fraction * t_in)
    t_next = t + period
    switch = t_next >= duration - _TOL
    dynamics = [
        if_then_else(switch, if_then_else(k > 2.5, Expression(0.0), k + 1.0), k),
        if_then_else(switch, Expression(0.0), t_next),
        t_in,
    ]
    # The default context holds T = 0: guard the division (t_p = 0 there, so s = 0 anyway).
    s = 0.5 * (1.0 - cos(2.0 * math.pi * t / sym_max(t_held, params.min_t_step)))
    angles = []
    for lift_state in (LEFT_LIFT, RIGHT_LIFT):
        lifting = if_then_else(abs(k - lift_state) < 0.5, Expression(1.0), Expression(0.0))
        angles.append(Expression(0.0))  # hip roll
        for th1, th2 in zip(params.theta_down, params.theta_up):
            angles.append(th1 + (th2 - th1) * s * lifting if enabled else Expression(0.0))
    return SymbolicVectorSystem(state=[k, t, t_held], input=inputs, dynamics=dynamics,
                                output=angles + [k, t], time_period=period)


FIXED_T_STEP = 0.4  # s: the paper's fixed period (FERL fixed); the one home of this default


class FeedforwardStateMachine:
    """The feedforward of Fig. 2 as a Drake system with named ports: ``.system``, a Diagram.

    Discrete state (k_p, t_p, T_step held), ticked every `period` s: phase time grows by the
    period; at the end of a state the next begins (left lift → double stance → right lift →
    double stance). A lift lasts T_step, a double stance ``double_stance_fraction``·T_step.

    Input  ``t_step`` (1), only when built with ``t_step=None`` (the varied case): the
    lift duration in s, read at each tick. Otherwise T_step is the constant ``t_step``.
    Output ``joint_angles`` (8): canonical joint targets, Eq. (1) for the lifting leg, θ1 for
    the other; zeros when ``enabled`` is False (the pure-RL case still observes the phase).
    Output ``phase`` (2): (k_p, t_p). Neither output has direct feedthrough.

    Inside, a SymbolicVectorSystem (a LeafSystem evaluated in C++) holds the rules: no Python
    runs while the simulator steps, which keeps the env cheap (docs/PERFORMANCE.md).

    Add ``.system`` to a builder; the System methods (``GetOutputPort``, ``GetMyContextFromRoot``
    …) are forwarded to it. Why not a Diagram subclass: pydrake never frees a Python Diagram
    subclass built with ``BuildInto`` (its builder's reference cycle), ~1 MB a build.
    """

    def __init__(self, params: FeedforwardParams = FeedforwardParams(),
                 period: float = CONTROL_PERIOD,
                 enabled: bool = True, t_step: float | None = FIXED_T_STEP):
        self.params, self.period, self.enabled, self.fixed_t_step = params, period, enabled, t_step
        builder = DiagramBuilder()
        self.machine = builder.AddNamedSystem(
            "machine", _symbolic_machine(params, period, enabled, t_step))
        split = builder.AddNamedSystem("outputs", Demultiplexer([8, 2]))
        builder.Connect(self.machine.get_output_port(), split.get_input_port())
        if t_step is None:
            builder.ExportInput(self.machine.get_input_port(), "t_step")
        builder.ExportOutput(split.get_output_port(0), "joint_angles")
        builder.ExportOutput(split.get_output_port(1), "phase")
        self.system = builder.Build()
        self.system.set_name("feedforward")
        self._initial = np.array([float(LEFT_LIFT), 0.0,
                                  t_step if t_step is not None else FIXED_T_STEP])

    def __getattr__(self, name):  # the System API, e.g. GetOutputPort("phase")
        if name == "system":
            raise AttributeError(name)
        return getattr(self.system, name)

    def phase(self, root_context) -> np.ndarray:
        """(k_p, t_p) in a context of the enclosing diagram."""
        return self.machine.GetMyContextFromRoot(root_context).get_discrete_state_vector() \
            .value()[:2]

    def set_phase(self, root_context, k_p: int, t_p: float, t_step: float) -> None:
        self.machine.GetMyMutableContextFromRoot(root_context).SetDiscreteState(
            np.array([float(k_p), t_p, t_step]))

    def reset(self, root_context) -> None:
        """Back to the start of a left lift (the default state)."""
        self.machine.GetMyMutableContextFromRoot(root_context).SetDiscreteState(self._initial)
