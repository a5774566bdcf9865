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
import math

import numpy as np

from ferl_drake.gait.limit_cycle import Budget
from ferl_drake.gait.return_map import BudgetExhausted, NoCrossing, PieceChanged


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
    # "found", or why not: "NoCrossing", "BudgetExhausted", "PieceChanged" (a Newton step or
    # a derivative would leave the smooth piece), "Stalled" (no step lowers the residual)
    outcome: str = "found"
    pieces: tuple | None = None  # each stride's piece (tick counts) on the orbit, if any

    @property
    def max_multiplier(self) -> float:
        return float(np.max(np.abs(self.multipliers))) if self.multipliers is not None \
            else float("nan")

    def to_dict(self) -> dict:
        return {"k": self.k, "found": self.found, "reason": self.reason,
                "outcome": self.outcome, "residual": self.residual,
                "start_residual": self.start_residual, "period": self.period,
                "max_multiplier": self.max_multiplier, "iterations": self.iterations,
                "evaluations": self.evaluations, "minimal_period": self.minimal_period,
                "pieces": [list(p) for p in self.pieces] if self.pieces else None}


def best_start(states: np.ndarray, k: int) -> int:
    """Index i of the recorded section states with the smallest |x_{i+k} − x_i|∞."""
    states = np.asarray(states, dtype=float)
    if len(states) <= k:
        raise ValueError(f"need more than {k} recorded section states, got {len(states)}")
    gaps = np.max(np.abs(states[k:] - states[:-k]), axis=1)
    return int(np.argmin(gaps))


def evaluate_piece(P, x) -> tuple[np.ndarray, float, object]:
    """(P(x), time, piece): the piece is the map's ``last_piece`` after the call (None for a
    smooth map), e.g. FerlReturnMap's tick counts."""
    out = P(x)
    return np.asarray(out[0], dtype=float), float(out[1]), getattr(P, "last_piece", None)


def piece_jacobian(P, x, h: float, piece=None, h_min: float = 1e-10) -> np.ndarray:
    """Central-difference Jacobian of P at x from steps that stay in x's smooth piece: where
    x ± h e_i lands in another piece (the tick counts change), h is cut tenfold down to
    `h_min`; a point closer than that to a piece boundary raises PieceChanged."""
    x = np.asarray(x, dtype=float)
    if piece is None:
        piece = evaluate_piece(P, x)[2]
    n = len(x)
    J = np.zeros((n, n))
    for i in range(n):
        hi = h
        while True:
            e = np.zeros(n)
            e[i] = hi
            plus, _, p_plus = evaluate_piece(P, x + e)
            minus, _, p_minus = evaluate_piece(P, x - e)
            if p_plus == piece and p_minus == piece:
                J[:, i] = (plus - minus) / (2 * hi)
                break
            hi /= 10
            if hi < h_min:
                raise PieceChanged(f"coordinate {i} is within {h_min:g} of a piece boundary "
                                   f"({piece} vs {p_plus if p_plus != piece else p_minus})")
    return J


def find_periodic_orbit(P, starts, *, newton_steps: int = 6, fd_step: float = 1e-6,
                        tol: float = 1e-8, max_seconds: float | None = None,
                        max_evaluations: int | None = None) -> PeriodicOrbit:
    """Multiple-shooting Newton from the k states `starts` (k, n); P(x) -> (x_next, time).

    Piecewise-smooth maps (a ``last_piece`` after each call): the orbit is sought inside the
    pieces the start is in — derivatives come from steps that stay in each stride's piece
    (`piece_jacobian`), a Newton step that would change a stride's piece is shortened, and
    where none stays the result is ``PieceChanged`` — so finite differences never straddle a
    tick jump. The orbit's pieces (tick counts) are part of its definition and returned.

    Between full finite-difference Jacobians (2n map evaluations a stride) the Jacobian is
    carried by Broyden's rank-one update (k evaluations a step): it is recomputed where a step
    lowers the residual less than twofold or where no step along the updated one lowers it, so
    "Stalled" and "PieceChanged" are only ever said with a fresh Jacobian, and the multipliers
    come from a fresh one at the orbit.
    """
    X = np.array(starts, dtype=float)
    k, n = X.shape
    step = Budget(P, max_evaluations, max_seconds)

    def residual(X):
        out = [evaluate_piece(step, X[i]) for i in range(k)]
        F = np.array([out[i][0] - X[(i + 1) % k] for i in range(k)])
        return F, sum(o[1] for o in out), tuple(o[2] for o in out)

    scale = max(1.0, float(np.max(np.abs(X))))
    it, start, res, pieces = 0, float("nan"), float("nan"), None
    outcome = "BudgetExhausted"  # until a step fails: the Newton steps ran out
    try:
        F, period, pieces = residual(X)
        start = res = float(np.max(np.abs(F))) / scale

        def jacobian(X, pieces):
            blocks = [piece_jacobian(step, X[i], fd_step, pieces[i]) for i in range(k)]
            J = np.zeros((k * n, k * n))
            for i in range(k):
                J[i * n:(i + 1) * n, i * n:(i + 1) * n] = blocks[i]
                j = (i + 1) % k
                J[i * n:(i + 1) * n, j * n:(j + 1) * n] -= np.eye(n)
            return J

        J, fresh = None, False
        while it < newton_steps and res >= tol:
            if J is None:
                J, fresh = jacobian(X, pieces), True
            dX = np.linalg.lstsq(J, -F.ravel(), rcond=None)[0].reshape(k, n)
            left_piece, accepted = False, None
            for alpha in (1.0, 0.5, 0.25, 0.1, 0.03, 0.01):
                try:
                    cand = X + alpha * dX
                    Fc, pc, pieces_c = residual(cand)
                except NoCrossing:
                    continue
                if pieces_c != pieces:
                    left_piece = True
                    continue
                rc = float(np.max(np.abs(Fc))) / scale
                if rc < res:
                    accepted = cand, Fc, pc, rc
                    break
            if accepted is None:
                if fresh:
                    outcome = "PieceChanged" if left_piece else "Stalled"
                    break
                J = None  # the updated Jacobian misled: a fresh one decides
                continue
            it += 1
            cand, Fc, pc, rc = accepted
            s_, y = (cand - X).ravel(), (Fc - F).ravel()
            J = J + np.outer(y - J @ s_, s_) / float(s_ @ s_)  # Broyden's good update
            fresh = False
            if rc > 0.5 * res:
                J = None  # slow progress: refresh before the next step
            X, F, period, res = cand, Fc, pc, rc
        if res < tol and not fresh:
            # Converged on an updated Jacobian: one Newton step with a fresh one gives the
            # state Newton's quadratic last step would (Broyden stops at the tolerance). It
            # only polishes an orbit already found, so a budget running out here keeps it.
            try:
                dX = np.linalg.lstsq(jacobian(X, pieces), -F.ravel(),
                                     rcond=None)[0].reshape(k, n)
                Fc, pc, pieces_c = residual(X + dX)
                rc = float(np.max(np.abs(Fc))) / scale
                if pieces_c == pieces and rc < res:
                    X, F, period, res = X + dX, Fc, pc, rc
            except (BudgetExhausted, NoCrossing, PieceChanged):
                pass
    except NoCrossing as e:
        return PeriodicOrbit(k, False, f"no section crossing: {e}", float("nan"),
                             float("nan"), iterations=it, evaluations=step.evaluations,
                             outcome="NoCrossing")
    except BudgetExhausted as e:  # the residual reached so far, if any
        return PeriodicOrbit(k, False, f"budget exhausted after {e} at a residual of "
                             f"{res:.2e}", res, start, iterations=it,
                             evaluations=step.evaluations, outcome="BudgetExhausted")
    except PieceChanged as e:
        return PeriodicOrbit(k, False, f"piece changed: {e} (residual {res:.2e})", res, start,
                             X, iterations=it, evaluations=step.evaluations,
                             outcome="PieceChanged", pieces=pieces)
    if res >= tol and outcome == "BudgetExhausted":
        return PeriodicOrbit(k, False, f"budget exhausted after {newton_steps} Newton steps at a "
                             f"residual of {res:.2e} (from {start:.2e}, still falling)", res,
                             start, X, period, iterations=it, evaluations=step.evaluations,
                             outcome=outcome, pieces=pieces)
    if res >= tol:
        why = "every shortened Newton step leaves the stride's tick piece" \
            if outcome == "PieceChanged" else "no step lowers it"
        return PeriodicOrbit(k, False, f"Newton stalled at a residual of {res:.2e} (from "
                             f"{start:.2e}; {why}): no period-{k} orbit near the recorded "
                             f"gait", res, start, X, period, iterations=it,
                             evaluations=step.evaluations, outcome=outcome, pieces=pieces)
    try:
        blocks = [piece_jacobian(P, X[i], fd_step, pieces[i]) for i in range(k)]
    except PieceChanged as e:
        return PeriodicOrbit(k, False, f"piece changed at the orbit: {e}", res, start, X,
                             period, iterations=it, evaluations=step.evaluations,
                             outcome="PieceChanged", pieces=pieces)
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
                         minimal, pieces=pieces)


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


@dataclasses.dataclass
class Lyapunov:
    """The largest Lyapunov exponent of a return map along a recorded trajectory."""

    per_second: float  # λ1 in 1/s (positive: nearby strides separate — chaos)
    interval: tuple[float, float]  # 95 % t interval over blocks of strides
    per_stride: float  # λ1 × the mean stride time
    strides: int  # strides used
    skipped: int  # strides whose perturbed copy left the piece (not counted)
    blocks: int
    d0: float

    @property
    def chaotic(self) -> bool:
        """Positive with its whole interval above zero."""
        return self.interval[0] > 0

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "chaotic": self.chaotic}


def largest_lyapunov(P, states, *, d0: float = 1e-8, block: int = 10, seed: int = 0,
                     max_seconds: float | None = None) -> Lyapunov:
    """λ1 of the map along its own trajectory (Benettin's method, one stride at a time).

    Each recorded section state x_k is mapped twice, as is and moved by d0 along the current
    tangent direction u_k; the growth |P(x_k + d0 u_k) − P(x_k)| / d0 is one stride's
    stretching, and the difference, normalized, is u_{k+1}. For a piecewise-smooth map a
    perturbed copy that lands in another piece (its tick counts differ), or falls, measures
    the jump, not the derivative: that stride is skipped and u kept.
    λ1 = Σ log growth / Σ stride time; its interval is a t interval over consecutive blocks
    of `block` strides (batch means: the strides' growths are correlated). `states` must be
    consecutive sections of one rollout.
    """
    states = np.asarray(states, dtype=float)
    if len(states) < 2 * block + 1:
        raise ValueError(f"need at least {2 * block + 1} consecutive section states for a "
                         f"Lyapunov exponent with an interval, got {len(states)}")
    step = Budget(P, None, max_seconds)
    rng = np.random.default_rng(seed)
    u = rng.normal(size=states.shape[1])
    u /= np.linalg.norm(u)
    logs, times, skipped = [], [], 0
    for x in states[:-1]:
        ref, t, piece = evaluate_piece(step, x)
        try:
            moved, _, piece_m = evaluate_piece(step, x + d0 * u)
        except NoCrossing:  # the copy fell: a jump as much as another piece is
            moved, piece_m = None, None
        if moved is None or piece_m != piece:
            skipped += 1
            continue
        d = moved - ref
        g = float(np.linalg.norm(d))
        logs.append(math.log(g / d0))
        times.append(t)
        u = d / g
    logs, times = np.array(logs), np.array(times)
    nb = len(logs) // block
    if nb < 2:
        raise ValueError(f"only {len(logs)} strides stayed in their piece; need {2 * block}")
    per_block = [logs[i * block:(i + 1) * block].sum() / times[i * block:(i + 1) * block].sum()
                 for i in range(nb)]
    lam = float(logs.sum() / times.sum())
    half = float(t_quantile_975(nb - 1) * np.std(per_block, ddof=1) / math.sqrt(nb))
    return Lyapunov(lam, (lam - half, lam + half), lam * float(times.mean()), len(logs),
                    skipped, nb, d0)


def t_quantile_975(df: int) -> float:
    """Student's t 97.5 % quantile: table values for df ≤ 4, above them the Cornish–Fisher
    expansion about the normal's 1.96 (within 4e-3 of the exact value)."""
    if df < 1:
        raise ValueError(f"degrees of freedom must be >= 1, got {df}")
    if df <= 4:
        return (12.706, 4.303, 3.182, 2.776)[df - 1]
    z, v = 1.959964, float(df)
    return (z + (z ** 3 + z) / (4 * v) + (5 * z ** 5 + 16 * z ** 3 + 3 * z) / (96 * v ** 2)
            + (3 * z ** 7 + 19 * z ** 5 + 17 * z ** 3 - 15 * z) / (384 * v ** 3))
