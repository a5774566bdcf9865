"""Poincaré return maps, fixed points, Floquet multipliers — for any simulated walker.

A return map P takes the state on a Poincaré section to the state at the next crossing (and
the time it took). `find_limit_cycle` iterates it from an initial guess, polishes the fixed
point with damped Newton steps on P(x) − x, and takes the Jacobian of P by central finite
differences at several step sizes; its eigenvalues are the Floquet multipliers (a limit cycle
is locally stable when all have magnitude < 1).

Two maps come with it: Drake's `RimlessWheel` (section: just after a spoke collision; known
answer in closed form) and the FERL diagram (section: the feedforward entering left lift).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from ferl_drake.control.observation import fell


class NoCrossing(RuntimeError):
    """The trajectory from this state never reached the section (it fell, or timed out)."""


@dataclasses.dataclass
class LimitCycle:
    found: bool
    reason: str
    fixed_point: np.ndarray | None = None
    period: float | None = None
    multipliers: np.ndarray | None = None  # at the chosen finite-difference step
    periodicity_error: float = float("nan")  # |P(x*) − x*|∞
    stride_variability: float = float("nan")  # std of |P^k(x*) − x*| over the iterates
    step_study: dict = dataclasses.field(default_factory=dict)  # h -> multipliers
    iterations: int = 0

    @property
    def max_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers is not None \
            else float("nan")

    @property
    def stable(self) -> bool:
        return self.found and self.max_multiplier < 1.0


def jacobian(P: Callable, x: np.ndarray, h: float) -> np.ndarray:
    n = len(x)
    J = np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        J[:, i] = (P(x + e)[0] - P(x - e)[0]) / (2 * h)
    return J


def find_limit_cycle(P: Callable, x0, *, iterations: int = 30, tol: float = 1e-6,
                     newton_steps: int = 8, fd_steps=(1e-2, 1e-3, 1e-4, 1e-5),
                     fd_step: float = 1e-4) -> LimitCycle:
    """P(x) -> (x_next, period). Returns a LimitCycle; found=False carries the reason."""
    x = np.asarray(x0, dtype=float)
    try:
        history = []
        for k in range(iterations):  # let the cycle attract the state
            x_next, period = P(x)
            history.append(np.max(np.abs(x_next - x)))
            x = x_next
            if history[-1] < tol:
                break
        # Damped Newton on F(x) = P(x) − x, accepted only when the residual falls.
        res = np.max(np.abs(P(x)[0] - x))
        for _ in range(newton_steps):
            if res < tol:
                break
            J = jacobian(P, x, fd_step) - np.eye(len(x))
            F = P(x)[0] - x
            try:
                dx = np.linalg.lstsq(J, -F, rcond=None)[0]
            except np.linalg.LinAlgError:
                break
            for alpha in (1.0, 0.5, 0.25, 0.1):
                try:
                    cand = x + alpha * dx
                    r = np.max(np.abs(P(cand)[0] - cand))
                except NoCrossing:
                    continue
                if r < res:
                    x, res = cand, r
                    break
            else:
                break
        x_next, period = P(x)
        err = float(np.max(np.abs(x_next - x)))
    except NoCrossing as e:
        return LimitCycle(False, f"no section crossing: {e}")
    if not math.isfinite(err):
        return LimitCycle(False, "the return map produced a non-finite state")
    scale = max(1.0, float(np.max(np.abs(x))))
    if err > 1e-3 * scale:
        return LimitCycle(False, f"the return map did not converge: |P(x) − x| = {err:.2e} "
                                 f"after {iterations} iterations and Newton polishing",
                          fixed_point=x, period=period, periodicity_error=err)
    study = {}
    try:
        for h in fd_steps:
            study[h] = np.linalg.eigvals(jacobian(P, x, h))
    except NoCrossing as e:
        return LimitCycle(False, f"a perturbed state never reached the section: {e}",
                          fixed_point=x, period=period, periodicity_error=err)
    mults = study.get(fd_step, next(iter(study.values())))
    # Stride-to-stride variability: how much the iterates wander about the fixed point.
    xs, dev = x, []
    try:
        for _ in range(5):
            xs = P(xs)[0]
            dev.append(np.max(np.abs(xs - x)))
    except NoCrossing:
        pass
    mults = mults[np.argsort(-np.abs(mults))]
    return LimitCycle(True, "converged", fixed_point=x, period=period, multipliers=mults,
                      periodicity_error=err, stride_variability=float(np.std(dev)) if dev
                      else float("nan"), step_study=study, iterations=k + 1)


# -- Drake's rimless wheel: a walker with a closed-form answer ------------------------------
def rimless_wheel_map(slope: float = 0.08, spokes: int = 8, length: float = 1.0,
                      gravity: float = 9.81):
    """Return map of Drake's RimlessWheel on θ̇ just after a collision (1-D)."""
    from pydrake.examples import RimlessWheel
    from pydrake.systems.analysis import Simulator

    wheel = RimlessWheel()
    context = wheel.CreateDefaultContext()
    params = context.get_numeric_parameter(0)
    params.set_slope(slope)
    params.set_number_of_spokes(spokes)
    params.set_length(length)
    params.set_gravity(gravity)
    alpha = math.pi / spokes
    sim = Simulator(wheel, context)
    context.SetAccuracy(1e-10)
    sim.get_mutable_integrator().set_target_accuracy(1e-10)

    def P(x):
        context.SetTime(0.0)
        context.SetContinuousState([slope - alpha, float(x[0])])  # just after a collision
        context.SetDiscreteState([0.0])
        context.get_mutable_abstract_state(0).set_value(False)
        sim.Initialize()
        toe = context.get_discrete_state_vector().value()[0]
        t, dt = 0.0, 0.002
        while t < 5.0:
            t += dt
            sim.AdvanceTo(t)
            if context.get_discrete_state_vector().value()[0] != toe:
                # Crossed within the last dt: carry the state back to the section
                # θ = slope − α along the (exact) energy integral of the stance phase,
                # ½θ̇² + (g/l)cos θ = const, so the map has no dt-sized sampling error.
                theta, thetadot = context.get_continuous_state_vector().CopyToVector()
                w2 = thetadot ** 2 + 2 * gravity / length * (math.cos(theta) -
                                                              math.cos(slope - alpha))
                return np.array([math.copysign(math.sqrt(max(w2, 0.0)), thetadot)]), \
                    context.get_time()
        raise NoCrossing("the wheel stopped before the next collision")

    return P


def rimless_wheel_answer(slope=0.08, spokes=8, length=1.0, gravity=9.81):
    """(θ̇* after collision, Floquet multiplier cos²2α) of the rolling limit cycle."""
    alpha = math.pi / spokes
    c = math.cos(2 * alpha)
    K = 4 * gravity / length * math.sin(alpha) * math.sin(slope)
    return c * math.sqrt(K / (1 - c * c)), c * c


# -- the FERL diagram ---------------------------------------------------------------------------
def section_indices(k_p: np.ndarray) -> np.ndarray:
    """Samples where the feedforward enters left lift (k_p goes 3 → 0): the FERL section."""
    k_p = np.asarray(k_p)
    return np.flatnonzero((k_p[1:] == 0) & (k_p[:-1] == 3)) + 1


def _rpy_to_quat(r, p, y):
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(r, p, y).ToQuaternion().wxyz()


def _quat_to_rpy(q):
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(Quaternion(q / np.linalg.norm(q))).vector()


class FerlReturnMap:
    """Section: the feedforward machine entering left lift (k_p = 0, t_p = 0).

    Coordinates on the section: torso roll, pitch, yaw, height, the 8 joint angles and all 14
    velocities (26). The torso's x and y are left out: nothing in the closed loop observes
    them, so they are neutral and would add two multipliers of exactly 1.
    """

    def __init__(self, fd, max_time: float = 4.0, t_step: float = 0.4):
        from pydrake.systems.analysis import Simulator

        if not fd.layout.floating:
            raise ValueError("the return map needs the floating robot (no hang_height)")
        self.fd, self.max_time, self.t_step = fd, max_time, t_step
        self.context = fd.diagram.CreateDefaultContext()
        self.default = self.context.Clone()
        self.pc = fd.plant.GetMyMutableContextFromRoot(self.context)
        self.machine = fd.feedforward.machine.GetMyContextFromRoot(self.context)
        self.sim = Simulator(fd.diagram, self.context)
        self.dt = fd.feedforward.period
        self.start_height = None

    def to_state(self, x):
        plant = self.fd.plant
        q = np.zeros(plant.num_positions())
        q[:4] = _rpy_to_quat(*x[:3])
        q[6] = x[3]
        q[self.fd.layout.q_joints] = x[4:12]
        return q, np.asarray(x[12:26], dtype=float)

    def from_state(self, q, v):
        return np.r_[_quat_to_rpy(q[:4]), q[6], q[self.fd.layout.q_joints], v]

    def section_state_from_record(self, rollout, after: float = 2.0):
        """The first section crossing after `after` seconds of a Rollout of the same diagram."""
        self.start_height = rollout.start_height  # falls are judged against the start
        enter = section_indices(rollout.k_p)
        enter = enter[rollout.t[enter] >= after]
        if rollout.fell:
            enter = enter[rollout.t[enter] < rollout.fell_at]
        if not len(enter):
            raise NoCrossing(f"the rollout never entered left lift after {after} s"
                             + (f" before it fell at {rollout.fell_at:.2f} s"
                                if rollout.fell else ""))
        i = enter[0]
        q = np.zeros(self.fd.plant.num_positions())
        q[:7] = rollout.base_pose[i]
        q[self.fd.layout.q_joints] = rollout.joint_angles[i]
        v = np.zeros(self.fd.plant.num_velocities())
        v[:6] = rollout.base_velocity[i]
        v[self.fd.layout.v_joints] = rollout.joint_velocities[i]
        return self.from_state(q, v), float(rollout.t_step[i])

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        self.context.SetTimeStateAndParametersFrom(self.default)
        q, v = self.to_state(x)
        self.fd.plant.SetPositions(self.pc, q)
        self.fd.plant.SetVelocities(self.pc, v)
        self.fd.feedforward.set_phase(self.context, 0, 0.0, self.t_step)
        self.sim.Initialize()
        height0 = x[3] if self.start_height is None else self.start_height
        k_prev, steps = 0, int(round(self.max_time / self.dt))
        for k in range(1, steps + 1):
            self.sim.AdvanceTo(k * self.dt)
            k_p = self.machine.get_discrete_state_vector().value()[0]
            q = self.fd.plant.GetPositions(self.pc)
            if fell(q[6], height0):
                raise NoCrossing(f"the robot fell {k * self.dt:.2f} s after the section")
            if k_prev == 3 and k_p == 0:
                return self.from_state(q, self.fd.plant.GetVelocities(self.pc)), k * self.dt
            k_prev = k_p
        raise NoCrossing(f"no section crossing within {self.max_time} s")
