"""The feedforward: a four-state stepping machine (Ye & Wang 2023, Sec. 2.2) as a LeafSystem."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

# States of the machine, in the order the paper's Fig. 2 cycles through them.
LEFT_LIFT, DOUBLE_STANCE_1, RIGHT_LIFT, DOUBLE_STANCE_2 = 0, 1, 2, 3
# Canonical joint slots (ferl_drake.model.JOINT_NAMES) of hip pitch, knee, ankle per leg.
_LEFT_SLOTS = np.array([1, 2, 3])
_RIGHT_SLOTS = np.array([5, 6, 7])
_TOL = 1e-6  # phase-time tolerance for switching on an exact multiple of the period


@dataclasses.dataclass(frozen=True)
class FeedforwardParams:
    """θ1 (foot down) and θ2 (top of lift) for hip pitch, knee, ankle; see docs/control.md."""

    theta_down: tuple[float, float, float] = (0.15, 0.30, 0.15)
    theta_up: tuple[float, float, float] = (0.55, 1.10, 0.55)
    double_stance_fraction: float = 0.25  # double-stance time as a fraction of T_step
    min_t_step: float = 0.05  # guard against a zero or negative commanded period

    def __post_init__(self):
        if len(self.theta_down) != 3 or len(self.theta_up) != 3:
            raise ValueError("theta_down and theta_up need 3 angles (hip pitch, knee, ankle)")
        if not self.double_stance_fraction >= 0:
            raise ValueError(
                f"double_stance_fraction must be >= 0, got {self.double_stance_fraction}"
            )


def lift_angles(t_p: float, t_step: float, params: FeedforwardParams) -> np.ndarray:
    """Eq. (1): θ = θ1 + (θ2 − θ1)(1 − cos(2π t_p / T_step))/2, for hip pitch, knee, ankle."""
    s = 0.5 * (1.0 - math.cos(2.0 * math.pi * t_p / t_step))
    th1 = np.asarray(params.theta_down)
    return th1 + (np.asarray(params.theta_up) - th1) * s


def feedforward_angles(k_p: int, t_p: float, t_step: float, params: FeedforwardParams):
    """The 8 canonical joint targets in machine state k_p at phase time t_p; hip roll is 0."""
    out = np.zeros(8)
    out[_LEFT_SLOTS] = params.theta_down
    out[_RIGHT_SLOTS] = params.theta_down
    if k_p == LEFT_LIFT:
        out[_LEFT_SLOTS] = lift_angles(t_p, t_step, params)
    elif k_p == RIGHT_LIFT:
        out[_RIGHT_SLOTS] = lift_angles(t_p, t_step, params)
    return out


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


class FeedforwardStateMachine(LeafSystem):
    """Discrete state: phase (k_p, t_p) and the 8 joint targets, ticked every `period` s.

    Input  ``t_step`` (1): the lift duration T_step in s (a constant in the fixed case, the
    policy's 9th action in the varied case), read at each tick: it decides when the current
    state ends and sets the targets of the next period.
    Output ``joint_angles`` (8): canonical joint targets for the current phase (zeros when
    ``enabled`` is False: the paper's pure-RL case, which still observes the phase clock).
    Output ``phase`` (2): (k_p, t_p).

    Both outputs are state output ports (evaluated in C++, no feedthrough): the only Python
    call per control period is the tick, which keeps the hot simulation loop cheap.
    """

    def __init__(self, params: FeedforwardParams = FeedforwardParams(), period: float = 0.01,
                 enabled: bool = True, initial_state: int = LEFT_LIFT,
                 initial_t_step: float = 0.4):
        super().__init__()
        self.params = params
        self.period = period
        self.enabled = enabled
        self._t_step = self.DeclareVectorInputPort("t_step", 1)
        self._phase = self.DeclareDiscreteState(
            BasicVector(np.array([float(initial_state), 0.0])))
        self._angles = self.DeclareDiscreteState(
            BasicVector(self._targets(initial_state, 0.0, initial_t_step)))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._tick)
        self.DeclareStateOutputPort("joint_angles", self._angles)
        self.DeclareStateOutputPort("phase", self._phase)

    def _targets(self, k_p: int, t_p: float, t_step: float) -> np.ndarray:
        if not self.enabled:
            return np.zeros(8)
        return feedforward_angles(k_p, t_p, t_step, self.params)

    def _tick(self, context, discrete_state):
        t_step = self._t_step.Eval(context)[0]
        if not math.isfinite(t_step):
            raise ValueError(f"feedforward T_step input is not finite: {t_step}")
        t_step = max(t_step, self.params.min_t_step)
        k_p, t_p = context.get_discrete_state(self._phase).value()
        k_p, t_p = advance_phase(int(k_p), t_p, t_step, self.period, self.params)
        discrete_state.get_mutable_vector(self._phase).SetFromVector(
            np.array([float(k_p), t_p]))
        discrete_state.get_mutable_vector(self._angles).SetFromVector(
            self._targets(k_p, t_p, t_step))

    def phase_state_index(self):
        return self._phase

    def set_phase(self, context, k_p: int, t_p: float, t_step: float) -> None:
        """Puts the machine (in `context`, the feedforward's own) at phase (k_p, t_p)."""
        context.SetDiscreteState(self._phase, np.array([float(k_p), t_p]))
        context.SetDiscreteState(self._angles, self._targets(k_p, t_p, t_step))
