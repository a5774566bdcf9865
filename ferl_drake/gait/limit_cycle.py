"""Poincaré return maps, fixed points, Floquet multipliers — for any simulated walker.

A return map P takes the state on a Poincaré section to the state at the next crossing (and
the time it took). `find_limit_cycle` iterates it from an initial guess, polishes the fixed
point with damped Newton steps on P(x) − x, and takes the Jacobian of P by central finite
differences at several step sizes; its eigenvalues are the Floquet multipliers (a limit cycle
is locally stable when all have magnitude < 1).

The maps are `ReturnMap`s (ferl_drake/gait/return_map.py: any Drake system, the crossing
located by bisection or, for discrete-time systems, at the first sample past it). Two come
ready: Drake's `RimlessWheel` (section: just after a spoke collision; known answer in closed
form) and the FERL diagram (section: the feedforward entering left lift).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from ferl_drake.control.observation import fell
from ferl_drake.gait.return_map import BudgetExhausted, NoCrossing, PieceChanged, ReturnMap

__all__ = ["BudgetExhausted", "FerlReturnMap", "LimitCycle", "NoCrossing", "PieceChanged",
           "ReturnMap", "find_limit_cycle", "rimless_wheel_answer", "rimless_wheel_map"]


class Budget:
    """Counts map evaluations and wall time; raises BudgetExhausted past either limit."""

    def __init__(self, P, max_evaluations: int | None, max_seconds: float | None):
        import time

        self.P, self.time = P, time.perf_counter
        self.max_evaluations, self.max_seconds = max_evaluations, max_seconds
        self.evaluations, self.start = 0, self.time()

    def __call__(self, x):
        if self.max_evaluations is not None and self.evaluations >= self.max_evaluations:
            raise BudgetExhausted(f"{self.evaluations} map evaluations (max_evaluations)")
        if self.max_seconds is not None and self.time() - self.start > self.max_seconds:
            raise BudgetExhausted(f"{self.time() - self.start:.1f} s (max_seconds)")
        self.evaluations += 1
        return self.P(x)

    @property
    def last_piece(self):
        """The wrapped map's piece of its last evaluation (None: a smooth map)."""
        return getattr(self.P, "last_piece", None)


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
    # False with the reasons when the answer should not be trusted as it stands: the step
    # study disagrees, the fixed point is not polished, or the map is not smooth there.
    reliable: bool = False
    unsure: list = dataclasses.field(default_factory=list)
    evaluations: int = 0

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


def one_sided_jacobians(P: Callable, x: np.ndarray, h: float):
    """(central, forward, backward) difference Jacobians from the same 2n + 1 evaluations."""
    n = len(x)
    p0 = P(x)[0]
    C, Fw, Bw = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        plus, minus = P(x + e)[0], P(x - e)[0]
        C[:, i], Fw[:, i], Bw[:, i] = (plus - minus) / (2 * h), (plus - p0) / h, (p0 - minus) / h
    return C, Fw, Bw


def find_limit_cycle(P: Callable, x0, *, iterations: int = 30, tol: float = 1e-6,
                     polish_tol: float = 1e-10, newton_steps: int = 20,
                     fd_steps=(1e-2, 1e-3, 1e-4, 1e-5), fd_step: float = 1e-4,
                     study_tol: float = 1e-2, smooth_tol: float = 0.05,
                     max_evaluations: int | None = 2000,
                     max_seconds: float | None = 300.0) -> LimitCycle:
    """P(x) -> (x_next, period). Returns a LimitCycle; found=False carries the reason.

    Iterates P until |P(x) − x| < `tol`, then always polishes with damped Newton to
    `polish_tol` (relative to |x|). The result is `reliable` only when (1) the polish reached
    that tolerance, (2) max |λ| agrees within `study_tol` (relative) across the step study
    `fd_steps` bar the largest step, and (3) the one-sided difference Jacobians at `fd_step`
    agree within `smooth_tol` (relative): else `unsure` says which failed. `max_evaluations`
    and `max_seconds` bound one call (None: unbounded); past them found=False, with the reason.
    """
    P = Budget(P, max_evaluations, max_seconds)
    x = np.asarray(x0, dtype=float)
    k = 0
    try:
        for k in range(iterations):  # let the cycle attract the state
            x_next, period = P(x)
            step = np.max(np.abs(x_next - x))
            x = x_next
            if step < tol:
                break
        # Damped Newton on F(x) = P(x) − x, accepted only when the residual falls; always run
        # to the polish tolerance (the iteration's `tol` is far too loose for multipliers).
        res = np.max(np.abs(P(x)[0] - x))
        scale = max(1.0, float(np.max(np.abs(x))))
        for _ in range(newton_steps):
            if res < polish_tol * scale:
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
        return LimitCycle(False, f"no section crossing: {e}", evaluations=P.evaluations)
    except BudgetExhausted as e:
        return LimitCycle(False, f"budget exhausted after {e}", fixed_point=x,
                          evaluations=P.evaluations)
    if not math.isfinite(err):
        return LimitCycle(False, "the return map produced a non-finite state",
                          evaluations=P.evaluations)
    scale = max(1.0, float(np.max(np.abs(x))))
    if err > 1e-3 * scale:
        return LimitCycle(False, f"the return map did not converge: |P(x) − x| = {err:.2e} "
                                 f"after {iterations} iterations and Newton polishing",
                          fixed_point=x, period=period, periodicity_error=err,
                          evaluations=P.evaluations)
    study = {}
    try:
        for h in fd_steps:
            if h == fd_step:
                J, J_fw, J_bw = one_sided_jacobians(P, x, h)
                study[h] = np.linalg.eigvals(J)
            else:
                study[h] = np.linalg.eigvals(jacobian(P, x, h))
        if fd_step not in study:
            J, J_fw, J_bw = one_sided_jacobians(P, x, fd_step)
            study[fd_step] = np.linalg.eigvals(J)
    except NoCrossing as e:
        return LimitCycle(False, f"a perturbed state never reached the section: {e}",
                          fixed_point=x, period=period, periodicity_error=err,
                          evaluations=P.evaluations)
    except BudgetExhausted as e:
        return LimitCycle(False, f"budget exhausted in the step study after {e}",
                          fixed_point=x, period=period, periodicity_error=err,
                          evaluations=P.evaluations)
    mults = study[fd_step]
    unsure = []
    if err > polish_tol * scale * 10:
        unsure.append(f"the fixed point is not polished: |P(x) − x| = {err:.1e} > "
                      f"{polish_tol * scale * 10:.0e}")
    maxes = {h: float(np.max(np.abs(m))) for h, m in sorted(study.items())}
    kept = [v for h, v in maxes.items() if h != max(maxes)] or list(maxes.values())
    ref = max(abs(float(np.max(np.abs(mults)))), 1e-12)
    if (max(kept) - min(kept)) / max(ref, 1e-3) > study_tol:
        unsure.append("the finite-difference step study disagrees: max |λ| = " +
                      ", ".join(f"{v:.4g} (h={h:g})" for h, v in maxes.items()))
    gap = float(np.max(np.abs(J_fw - J_bw)))
    if gap / max(float(np.max(np.abs(J))), 1e-3) > smooth_tol:
        unsure.append(f"the map is not smooth at the fixed point: one-sided derivatives "
                      f"differ by {gap:.3g}")
    # Stride-to-stride variability: how much the iterates wander about the fixed point.
    xs, dev = x, []
    try:
        for _ in range(5):
            xs = P(xs)[0]
            dev.append(np.max(np.abs(xs - x)))
    except (NoCrossing, BudgetExhausted):
        pass
    mults = mults[np.argsort(-np.abs(mults))]
    return LimitCycle(True, "converged" if not unsure else "converged, but unsure: " +
                      "; ".join(unsure), fixed_point=x, period=period, multipliers=mults,
                      periodicity_error=err, stride_variability=float(np.std(dev)) if dev
                      else float("nan"), step_study=study, iterations=k + 1,
                      reliable=not unsure, unsure=unsure, evaluations=P.evaluations)


# -- Drake's rimless wheel: a walker with a closed-form answer ------------------------------
def rimless_wheel_map(slope: float = 0.08, spokes: int = 8, length: float = 1.0,
                      gravity: float = 9.81) -> ReturnMap:
    """Return map of Drake's RimlessWheel on θ̇ just after a spoke collision (1-D): the
    section is the collision reset itself (the toe's position jumps), located by ReturnMap."""
    from pydrake.examples import RimlessWheel

    wheel = RimlessWheel()
    context = wheel.CreateDefaultContext()
    params = context.get_numeric_parameter(0)
    params.set_slope(slope)
    params.set_number_of_spokes(spokes)
    params.set_length(length)
    params.set_gravity(gravity)
    alpha = math.pi / spokes

    def embed(x, ctx):
        ctx.SetContinuousState([slope - alpha, float(x[0])])  # just after a collision
        ctx.SetDiscreteState([0.0])  # the toe's position along the ramp
        ctx.get_mutable_abstract_state(0).set_value(False)

    return ReturnMap(wheel, lambda ctx: ctx.get_discrete_state_vector()[0] - 1e-9, embed,
                     lambda ctx: [ctx.get_continuous_state_vector()[1]], context=context,
                     step=0.01, max_time=5.0)


def rimless_wheel_answer(slope=0.08, spokes=8, length=1.0, gravity=9.81):
    """(θ̇* after collision, Floquet multiplier cos²2α) of the rolling limit cycle."""
    alpha = math.pi / spokes
    c = math.cos(2 * alpha)
    K = 4 * gravity / length * math.sin(alpha) * math.sin(slope)
    return c * math.sqrt(K / (1 - c * c)), c * c


# -- the FERL diagram ---------------------------------------------------------------------------
def tick_runs(ticks) -> tuple[int, ...]:
    """A stride's piece: run lengths of the feedforward state over its ticks (the embedded
    state's own tick first; the last tick is the next section's and is left out)."""
    runs, ks = [], list(ticks)[:-1]
    for i, k in enumerate(ks):
        if i and k == ks[i - 1]:
            runs[-1] += 1
        else:
            runs.append(1)
    return tuple(runs)


def section_indices(k_p: np.ndarray) -> np.ndarray:
    """Samples where the feedforward enters its first state from another (Ranger Max's left
    lift, k_p 3 → 0; a spec robot's state 0): the FERL section, one per feedforward cycle."""
    k_p = np.asarray(k_p)
    return np.flatnonzero((k_p[1:] == 0) & (k_p[:-1] != 0)) + 1


def _rpy_to_quat(r, p, y):
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(r, p, y).ToQuaternion().wxyz()


def _quat_to_rpy(q):
    from pydrake.common.eigen_geometry import Quaternion
    from pydrake.math import RollPitchYaw

    return RollPitchYaw(Quaternion(q / np.linalg.norm(q))).vector()


class FerlReturnMap:
    """Section: the feedforward machine entering left lift (k_p = 0, t_p = 0), a ReturnMap on
    the FERL diagram (discrete-time: the crossing is the first 0.01 s sample in left lift).

    Coordinates on the section: torso roll, pitch, yaw, height, the 8 joint angles and all 14
    velocities (26). The torso's x and y are left out: nothing in the closed loop observes
    them (the ground is flat), so they are neutral and would add two multipliers of exactly 1.
    The rest of the loop's state at the section is fixed by the section itself: the
    feedforward at (k_p, t_p) = (0, 0), and its held T_step and the varied case's T_step latch
    are overwritten at the section's tick before anything reads them (the test checks it), so
    the 26 coordinates are the whole state. The plant's quaternion is a unit one
    (FerlSimulator), so the map started from a recorded section gives the recorded next
    section up to the roundoff of these coordinates (the quaternion rebuilt from roll, pitch
    and yaw) as the gait amplifies it over one stride: below 1e-9 on the tested gaits of each
    case; where a hop's 1.0 s stride misses by more, by no more than a 1e-15 perturbation of
    the section moves the map (tests/test_return_map.py). A fall (judged
    against the rollout's start height, else the section state's own) is a NoCrossing.

    The map is piecewise smooth: a stride lasts a whole number of control ticks, and each
    feedforward state ends at the first tick where t_p ≥ T_step. After each call,
    ``last_piece`` is the stride's tick counts per feedforward state, in order (e.g.
    ``(40, 1, 40, 1)``): inside one piece the map is smooth, across pieces it jumps by a tick.

    A loop that reads the clock — the T_step ramp of the robust candidate D — is autonomous
    only after the ramp (``fd.autonomous_after``): each stride then starts at ``start_time``,
    the first tick past it, and recorded sections before it are not the map's.
    """

    def __init__(self, fd, max_time: float = 4.0, t_step: float = 0.4, crossing: int = 1,
                 max_seconds: float | None = None):
        if not fd.layout.floating:
            raise ValueError("the return map needs the floating robot (no hang_height)")
        self.fd, self.t_step = fd, t_step
        period = fd.feedforward.period
        self.start_time = math.ceil(fd.autonomous_after / period - 1e-9) * period
        self.start_height = None
        self._height0 = float("nan")
        self._ticks: list[int] = []
        self.last_piece: tuple[int, ...] | None = None
        self.map = ReturnMap(fd.diagram, self._guard, self._embed, self._project,
                             step=fd.feedforward.period, max_time=max_time,
                             max_seconds=max_seconds, abort=self._fell, crossing=crossing,
                             simulator=fd.simulator)

    def _guard(self, context):
        machine = self.fd.feedforward.machine.GetMyContextFromRoot(context)
        k_p = int(machine.get_discrete_state_vector().value()[0])
        self._ticks.append(k_p)
        return 1.0 if k_p == 0 else -1.0

    def _piece(self) -> tuple[int, ...]:
        return tick_runs(self._ticks)

    def _embed(self, x, context):
        q, v = self.to_state(x)
        pc = self.fd.plant.GetMyMutableContextFromRoot(context)
        self.fd.plant.SetPositions(pc, q)
        self.fd.plant.SetVelocities(pc, v)
        self.fd.feedforward.set_phase(context, 0, 0.0, self.t_step)
        context.SetTime(self.start_time)  # past any ramp: the loop no longer reads the clock
        self._height0 = x[3] if self.start_height is None else self.start_height
        self._ticks = []

    def _project(self, context):
        pc = self.fd.plant.GetMyContextFromRoot(context)
        return self.from_state(self.fd.plant.GetPositions(pc), self.fd.plant.GetVelocities(pc))

    def _fell(self, context):
        z = self.fd.plant.GetPositions(self.fd.plant.GetMyContextFromRoot(context))[6]
        if fell(z, self._height0):
            return f"the robot fell {context.get_time() - self.start_time:.2f} s after the " \
                   f"section"
        return None

    def __call__(self, x):
        self.last_piece = None
        out = self.map(x)
        self.last_piece = self._piece()
        return out

    def to_state(self, x):
        plant = self.fd.plant
        q = np.zeros(plant.num_positions())
        q[:4] = _rpy_to_quat(*x[:3])
        q[6] = x[3]
        q[self.fd.layout.q_joints] = x[4:12]
        return q, np.asarray(x[12:26], dtype=float)

    def from_state(self, q, v):
        return np.r_[_quat_to_rpy(q[:4]), q[6], q[self.fd.layout.q_joints], v]

    def section_states_from_record(self, rollout, after: float = 2.0):
        """(states (m, 26), their T_step (m,)) at every section crossing of a Rollout of the
        same diagram after `after` seconds (and before a fall)."""
        self.start_height = rollout.start_height  # falls are judged against the start
        after = max(after, self.start_time)  # before it the loop read the clock
        enter = section_indices(rollout.k_p)
        enter = enter[rollout.t[enter] >= after]
        if rollout.fell:
            enter = enter[rollout.t[enter] < rollout.fell_at]
        if not len(enter):
            raise NoCrossing(f"the rollout never entered left lift after {after} s"
                             + (f" before it fell at {rollout.fell_at:.2f} s"
                                if rollout.fell else ""))
        states = []
        for i in enter:
            q = np.zeros(self.fd.plant.num_positions())
            q[:7] = rollout.base_pose[i]
            q[self.fd.layout.q_joints] = rollout.joint_angles[i]
            v = np.zeros(self.fd.plant.num_velocities())
            v[:6] = rollout.base_velocity[i]
            v[self.fd.layout.v_joints] = rollout.joint_velocities[i]
            states.append(self.from_state(q, v))
        return np.array(states), rollout.t_step[enter].astype(float)

    def section_state_from_record(self, rollout, after: float = 2.0):
        """The first section crossing after `after` seconds of a Rollout of the same diagram."""
        states, t_steps = self.section_states_from_record(rollout, after)
        return states[0], float(t_steps[0])
