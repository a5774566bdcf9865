"""Periodic orbits of a return map by multiple shooting: period 1 to k, from recorded states.

A period-k orbit of a stride map P is k section states with P(x_i) = x_{i+1} and
P(x_k) = x_1. Multiple shooting solves for all k at once (Newton on the stacked residual,
each Jacobian block one stride long), which stays well conditioned where iterating P^k
would amplify an unstable orbit's errors. Starting points come from a recorded gait: the k
consecutive section states whose recurrence |x_{i+k} − x_i| is smallest.

For a learned closed loop the answer is often "none": a policy's gait can be a noisy,
non-smooth cycle with no exact periodic orbit nearby. The result says so with the residual
reached, which is itself a measure of how far the gait is from periodic.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ferl_drake.gait.limit_cycle import Budget, jacobian
from ferl_drake.gait.return_map import BudgetExhausted, NoCrossing


@dataclasses.dataclass
class PeriodicOrbit:
    k: int
    found: bool
    reason: str
    residual: float  # max |P(x_i) − x_{i+1}| reached, relative to the states' scale
    start_residual: float  # the same for the recorded states it started from
    states: np.ndarray | None = None  # (k, n)
    period: float = float("nan")  # s, the k strides together
    multipliers: np.ndarray | None = None  # eigenvalues of the k-stride monodromy matrix
    iterations: int = 0
    evaluations: int = 0
    minimal_period: int = 0  # the orbit's own period, a divisor of k (0: not found)

    @property
    def max_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers is not None \
            else float("nan")

    def to_dict(self) -> dict:
        return {"k": self.k, "found": self.found, "reason": self.reason,
                "residual": self.residual, "start_residual": self.start_residual,
                "period": self.period, "max_multiplier": self.max_multiplier,
                "iterations": self.iterations, "evaluations": self.evaluations,
                "minimal_period": self.minimal_period}


def best_start(states: np.ndarray, k: int) -> int:
    """Index i of the recorded section states with the smallest |x_{i+k} − x_i|∞."""
    states = np.asarray(states, dtype=float)
    if len(states) <= k:
        raise ValueError(f"need more than {k} recorded section states, got {len(states)}")
    gaps = np.max(np.abs(states[k:] - states[:-k]), axis=1)
    return int(np.argmin(gaps))


def find_periodic_orbit(P, starts, *, newton_steps: int = 6, fd_step: float = 1e-4,
                        tol: float = 1e-8, max_seconds: float | None = None) -> PeriodicOrbit:
    """Multiple-shooting Newton from the k states `starts` (k, n); P(x) -> (x_next, time)."""
    X = np.array(starts, dtype=float)
    k, n = X.shape
    step = Budget(P, None, max_seconds)

    def residual(X):
        out = [step(X[i]) for i in range(k)]
        F = np.array([out[i][0] - X[(i + 1) % k] for i in range(k)])
        return F, sum(o[1] for o in out)

    scale = max(1.0, float(np.max(np.abs(X))))
    it, start, res = 0, float("nan"), float("nan")
    try:
        F, period = residual(X)
        start = res = float(np.max(np.abs(F))) / scale
        for it in range(1, newton_steps + 1):
            if res < tol:
                break
            blocks = [jacobian(step, X[i], fd_step) for i in range(k)]
            J = np.zeros((k * n, k * n))
            for i in range(k):
                J[i * n:(i + 1) * n, i * n:(i + 1) * n] = blocks[i]
                j = (i + 1) % k
                J[i * n:(i + 1) * n, j * n:(j + 1) * n] -= np.eye(n)
            dX = np.linalg.lstsq(J, -F.ravel(), rcond=None)[0].reshape(k, n)
            for alpha in (1.0, 0.5, 0.25, 0.1):
                try:
                    cand = X + alpha * dX
                    Fc, pc = residual(cand)
                except NoCrossing:
                    continue
                rc = float(np.max(np.abs(Fc))) / scale
                if rc < res:
                    X, F, period, res = cand, Fc, pc, rc
                    break
            else:
                break  # no step lowers the residual: Newton has stalled
    except NoCrossing as e:
        return PeriodicOrbit(k, False, f"no section crossing: {e}", float("nan"),
                             float("nan"), iterations=it, evaluations=step.evaluations)
    except BudgetExhausted as e:  # the residual reached so far, if any
        return PeriodicOrbit(k, False, f"budget exhausted after {e} at a residual of "
                             f"{res:.2e}", res, start, iterations=it,
                             evaluations=step.evaluations)
    if res >= tol:
        return PeriodicOrbit(k, False, f"Newton stalled at a residual of {res:.2e} (from "
                             f"{start:.2e}): no period-{k} orbit near the recorded gait",
                             res, start, X, period, iterations=it,
                             evaluations=step.evaluations)
    blocks = [jacobian(P, X[i], fd_step) for i in range(k)]
    monodromy = np.eye(n)
    for B in blocks:
        monodromy = B @ monodromy
    mults = np.linalg.eigvals(monodromy)
    # A period-k solution may be a shorter orbit run k/d times.
    close = 1e3 * max(tol, res) * scale
    minimal = next(d for d in range(1, k + 1)
                   if k % d == 0 and np.max(np.abs(np.roll(X, -d, axis=0) - X)) <= close)
    what = f"period-{k} orbit" if minimal == k else \
        f"period-{minimal} orbit (run {k // minimal} times)"
    return PeriodicOrbit(k, True, f"{what}, residual {res:.1e}", res, start, X, period,
                         mults[np.argsort(-np.abs(mults))], it, step.evaluations + 2 * n * k,
                         minimal)


def search_orbits(P, states, ks=(1, 2, 3, 4), **kw) -> list[PeriodicOrbit]:
    """One multiple-shooting search per period k, from the best recorded recurrence."""
    states = np.asarray(states, dtype=float)
    out = []
    for k in ks:
        if len(states) <= k:
            out.append(PeriodicOrbit(k, False, f"only {len(states)} recorded section states",
                                     float("nan"), float("nan")))
            continue
        i = best_start(states, k)
        out.append(find_periodic_orbit(P, states[i:i + k], **kw))
    return out
