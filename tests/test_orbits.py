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
