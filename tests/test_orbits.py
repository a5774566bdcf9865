"""Multiple-shooting periodic orbits on maps with known orbits."""

import math

import numpy as np
import pytest

from ferl_drake.gait.orbits import best_start, find_periodic_orbit, search_orbits


def logistic(r):
    return lambda x: (r * x * (1 - x), 1.0)


def iterates(P, x0, n, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    xs = [np.atleast_1d(np.asarray(x0, float))]
    for _ in range(n):
        xs.append(P(xs[-1])[0] + noise * rng.normal(size=xs[-1].shape))
    return np.array(xs)


def test_period_two_orbit_and_its_multiplier():
    r = 3.2  # stable 2-cycle x± = (r + 1 ± √((r − 3)(r + 1))) / 2r, multiplier −r² + 2r + 4
    P = logistic(r)
    states = iterates(P, [0.3], 40, noise=1e-3)
    o1, o2, o3, o4 = search_orbits(P, states)
    roots = sorted(((r + 1) + s * math.sqrt((r - 3) * (r + 1))) / (2 * r) for s in (-1, 1))
    assert o2.found and o2.residual < 1e-8
    np.testing.assert_allclose(sorted(o2.states[:, 0]), roots, atol=1e-9)
    assert o2.max_multiplier == pytest.approx(-r * r + 2 * r + 4, abs=1e-6)
    assert o2.period == pytest.approx(2.0)
    # The period-1 orbit is the unstable fixed point 1 − 1/r (multiplier 2 − r = −1.2):
    # multiple shooting reaches it from the 2-cycle's data, where iterating P never would.
    assert o1.found and o1.states[0, 0] == pytest.approx(1 - 1 / r, abs=1e-9)
    assert o1.max_multiplier == pytest.approx(r - 2, abs=1e-6)
    assert (o1.minimal_period, o2.minimal_period) == (1, 2)
    assert o4.found and o4.minimal_period == 2  # the 2-cycle twice
    # No 3-cycle exists at r = 3.2 (period 3 appears only past r = 1 + √8): from the data's
    # best 3-recurrence, Newton lands on the fixed point run three times.
    assert o3.found and o3.minimal_period == 1 and "run 3 times" in o3.reason
    assert o3.max_multiplier == pytest.approx((r - 2) ** 3, abs=1e-5)


def test_no_orbit_is_reported_with_its_residual():
    P = lambda x: (x + 0.1, 1.0)  # a drift: no periodic orbit at all  # noqa: E731
    o = find_periodic_orbit(P, [[0.0]])
    assert not o.found and "Newton stalled" in o.reason
    assert o.residual == pytest.approx(0.1, rel=1e-3)
    with pytest.raises(ValueError, match="need more than 2 recorded section states"):
        best_start(np.zeros((2, 3)), 2)
    assert not search_orbits(P, np.zeros((2, 1)), ks=(3,))[0].found


def test_a_budget_keeps_the_residual_reached():
    import time

    def slow(x):
        time.sleep(0.02)
        return x + 0.1, 1.0

    o = find_periodic_orbit(slow, [[0.0]], max_seconds=0.05)
    assert not o.found and "budget exhausted" in o.reason
    assert o.residual == pytest.approx(0.1, rel=1e-3)  # the first residual was computed


def test_broyden_updates_spare_jacobians_and_an_evaluation_budget_is_counted():
    """A 12-dimensional map with the fixed point 0 and Jacobian A there (max |eig| 1.5):
    found to 1e-10 with its multiplier, for fewer map evaluations than four fresh
    central-difference Jacobians (each 2n = 24) — full Newton needs one a step; a budget of
    evaluations ends the search as BudgetExhausted with the count it allowed."""
    n = 12
    rng = np.random.default_rng(0)
    A = rng.normal(size=(n, n))
    A *= 1.5 / np.max(np.abs(np.linalg.eigvals(A)))
    P = lambda x: (A @ x + 0.5 * np.sin(x) ** 2 + 0.2 * x ** 3, 1.0)  # noqa: E731
    start = 0.1 * rng.normal(size=(1, n))
    o = find_periodic_orbit(P, start, newton_steps=30, tol=1e-10)
    assert o.found and np.abs(o.states).max() < 1e-12
    assert o.max_multiplier == pytest.approx(1.5, abs=1e-6)
    assert o.iterations > 4 and o.evaluations < 4 * 2 * n
    b = find_periodic_orbit(P, start, newton_steps=30, tol=1e-10, max_evaluations=30)
    assert b.outcome == "BudgetExhausted" and "30 map evaluations" in b.reason
    assert np.isfinite(b.residual)
    # Whatever the budget, a search that reached the tolerance has found its orbit: a budget
    # that runs out in the fresh-Jacobian step polishing a Broyden-converged one keeps it.
    for m in range(30, o.evaluations):
        b = find_periodic_orbit(P, start, newton_steps=30, tol=1e-10, max_evaluations=m)
        assert b.found == (b.residual < 1e-10), (m, b.reason)
        assert b.found or b.outcome == "BudgetExhausted", (m, b.reason)


# -- piecewise-smooth maps: a tick structure like the FERL stride's ---------------------------
A_PW = np.array([[-0.6, 0.2], [0.1, 0.3]])
DELTA = 0.01  # piece width: like a control tick, the map jumps between pieces


class TickMap:
    """P(x) = A x + b(n), n = floor(x[0] / DELTA), b(n) = (0.8 + 0.001 n, 0.2): affine in each
    piece, a jump of 0.001 between pieces (the stride lasting one tick more or less). Its fixed
    point solves x = (I − A)⁻¹ b(n) for the n that x itself lies in."""

    def __init__(self):
        self.last_piece = None

    def __call__(self, x):
        n = int(np.floor(x[0] / DELTA))
        self.last_piece = (n,)
        return A_PW @ x + np.array([0.8 + 0.001 * n, 0.2]), 1.0 + 0.01 * n

    @staticmethod
    def answer():
        for n in range(-1000, 1000):
            x = np.linalg.solve(np.eye(2) - A_PW, [0.8 + 0.001 * n, 0.2])
            if int(np.floor(x[0] / DELTA)) == n:
                return x, n
        raise AssertionError("no consistent piece")


def test_a_piecewise_smooth_map_has_its_orbit_found_in_its_piece():
    x_star, n_star = TickMap.answer()
    P = TickMap()
    states = iterates(P, [0.3, 0.1], 30)
    o = search_orbits(P, states, ks=(1,))[0]
    assert o.found and o.outcome == "found" and o.residual <= 1e-12
    np.testing.assert_allclose(o.states[0], x_star, atol=1e-12)
    assert o.pieces == ((n_star,),)
    assert o.period == pytest.approx(1.0 + 0.01 * n_star)
    np.testing.assert_allclose(sorted(np.abs(o.multipliers)),
                               sorted(np.abs(np.linalg.eigvals(A_PW))), atol=1e-9)
    # The old fixed step 1e-3 straddles a jump wherever x is within 1e-3 of a piece edge:
    # its difference quotient there is off by 0.001 / 2e-3 = 0.5, the piece-aware one is exact.
    from ferl_drake.gait.limit_cycle import jacobian
    from ferl_drake.gait.orbits import piece_jacobian

    edge = np.array([(n_star + 1) * DELTA - 4e-4, 0.1])
    assert np.abs(jacobian(P, edge, 1e-3) - A_PW).max() > 0.4
    np.testing.assert_allclose(piece_jacobian(P, edge, 1e-3), A_PW, atol=1e-9)


def test_a_point_on_a_piece_boundary_and_a_piece_changing_newton_are_named_results():
    from ferl_drake.gait.orbits import piece_jacobian
    from ferl_drake.gait.return_map import PieceChanged

    P = TickMap()
    with pytest.raises(PieceChanged, match="piece boundary"):
        piece_jacobian(P, np.array([5 * DELTA, 0.0]), 1e-3)  # x0 on the edge itself
    # Started in a piece that holds no fixed point, Newton must leave it: PieceChanged,
    # never a NaN or a silent "found".
    x_star, n_star = TickMap.answer()
    o = find_periodic_orbit(P, [x_star + np.array([0.2, 0.0])])
    assert not o.found and o.outcome == "PieceChanged" and np.isfinite(o.residual)


def test_largest_lyapunov_exponent_of_known_maps():
    from ferl_drake.gait.orbits import largest_lyapunov

    # The logistic map at r = 4: λ1 = ln 2 per iteration (Ulam–von Neumann).
    P = logistic(4.0)
    states = iterates(P, [0.1234], 4000)
    L = largest_lyapunov(P, states, d0=1e-10, block=200)
    assert L.interval[0] < math.log(2) < L.interval[1] and L.chaotic
    assert L.per_second == pytest.approx(math.log(2), abs=0.03)
    # The Hénon map (a = 1.4, b = 0.3): λ1 ≈ 0.419 per iteration.
    henon = lambda x: (np.array([1 - 1.4 * x[0] ** 2 + x[1], 0.3 * x[0]]), 1.0)  # noqa: E731
    states = iterates(henon, [0.1, 0.1], 3000)[100:]
    L = largest_lyapunov(henon, states, d0=1e-9, block=150)
    assert L.interval[0] < 0.419 < L.interval[1]
    # A stable orbit: the piecewise map above converges, λ1 = ln of its largest |multiplier|
    # per stride time (to the start's transient: the first direction is random).
    states = iterates(TickMap(), [0.3, 0.1], 200)[20:]
    states += 1e-12 * np.arange(len(states))[:, None]  # still on the fixed point's piece
    L = largest_lyapunov(TickMap(), states, d0=1e-9, block=20)
    assert L.per_second == pytest.approx(math.log(max(abs(np.linalg.eigvals(A_PW)))) /
                                         TickMap()(TickMap.answer()[0])[1], abs=3e-3)
    assert not L.chaotic
    with pytest.raises(ValueError, match="consecutive section states"):
        largest_lyapunov(P, states[:5], block=10)


def test_a_perturbed_copy_that_falls_skips_its_stride():
    """Benettin's copy of a stride that falls (NoCrossing) measures a jump, not a derivative:
    the stride is skipped, as one that changes piece is, and the exponent stays the map's."""
    from ferl_drake.gait.orbits import largest_lyapunov
    from ferl_drake.gait.return_map import NoCrossing

    base = logistic(4.0)
    states = iterates(base, [0.1234], 4000)
    recorded = {float(x[0]) for x in states}
    falls = []

    def P(x):  # every seventh stride's perturbed copy "falls"
        if float(x[0]) not in recorded and len(falls) % 7 == 0:
            falls.append(x)
            raise NoCrossing("the copy fell")
        if float(x[0]) not in recorded:
            falls.append(None)
        return base(x)

    L = largest_lyapunov(P, states, d0=1e-10, block=200)
    assert L.skipped == sum(f is not None for f in falls) > 500
    assert L.interval[0] < math.log(2) < L.interval[1]


def test_a_newton_step_into_a_state_the_simulator_cannot_step_is_shortened():
    """P(x) = x − arctan(x) has the fixed point 0, and Newton's full step from 1.5 overshoots
    to −1.69, where this map's simulator fails (StepFailed, as Drake's contact solver does at
    a state deep in the ground): the line search shortens the step and finds the orbit. A
    search where every evaluation fails ends as NoCrossing with the simulator's message."""
    from ferl_drake.gait.return_map import StepFailed

    tried = []

    def P(x):
        tried.append(float(x[0]))
        if x[0] < -1.0:
            raise StepFailed("the simulator failed stepping from t = 0.000 s: Call to Solve() "
                             "failed: factorization not ready.")
        return x - np.arctan(x), 1.0

    o = find_periodic_orbit(P, [[1.5]], newton_steps=20, tol=1e-10)
    assert o.found and abs(o.states[0, 0]) < 1e-9
    assert min(tried) < -1.0  # the full step was tried and failed
    assert o.max_multiplier == pytest.approx(0.0, abs=1e-6)  # P'(0) = 1 − 1 = 0

    def never(x):
        raise StepFailed("the simulator failed stepping from t = 0.000 s: Call to Solve() "
                         "failed")

    o = search_orbits(never, np.zeros((5, 1)), ks=(1, 2))
    assert [r.outcome for r in o] == ["NoCrossing"] * 2
    assert all("Call to Solve() failed" in r.reason for r in o)


def test_newton_steps_that_run_out_are_a_budget_not_a_stall():
    """A search still converging when its Newton steps end says so (it once read "stalled, no
    step lowers it" and hid a learned walk's period-1 orbit one step away)."""
    from ferl_drake.gait.orbits import find_periodic_orbit

    def P(x):  # fixed points 2 (multiplier 0.5) and 11/3 (1.5); curved: Newton needs steps
        x = np.asarray(x, dtype=float)
        return 2 + 0.5 * (x - 2) + 0.3 * (x - 2) ** 2, 1.0

    short = find_periodic_orbit(P, [[2.8]], newton_steps=1)
    assert not short.found and short.outcome == "BudgetExhausted"
    assert "1 Newton steps" in short.reason and short.residual < short.start_residual
    full = find_periodic_orbit(P, [[2.8]], newton_steps=20)
    x = full.states[0, 0]
    assert full.found and min(abs(x - 2), abs(x - 11 / 3)) < 1e-8
    assert abs(full.max_multiplier - (0.5 + 0.6 * (x - 2))) < 1e-6


def test_the_gait_verdict_names_an_unstable_orbit_and_its_agreement_with_the_strides():
    from ferl_drake.gait.dynamics import gait_verdict

    chaos, calm = {"interval": [0.98, 1.58]}, {"interval": [-0.5, 0.1]}
    strides = {"interval": [0.86, 1.04]}
    unstable = {"orbit": {"max_multiplier": 3.3}, "lyapunov": chaos, "stride_estimate": strides}
    assert gait_verdict(unstable) == ("periodic orbit (unstable; the strides wander "
                                      "chaotically near it; outside the stride estimate's "
                                      "interval)")
    stable = {"orbit": {"max_multiplier": 0.9}, "lyapunov": calm, "stride_estimate": strides}
    assert gait_verdict(stable) == "periodic orbit (consistent with the strides)"
    assert gait_verdict({**stable, "stride_estimate": {"error": "15 strides"}}) == "periodic orbit"
    assert gait_verdict({**unstable, "orbit": None}) == "chaotic"
    assert gait_verdict({**stable, "orbit": None}) == "no orbit"
