"""ReturnMap on Drake systems with known answers: a damped oscillator (closed form), Drake's
rimless wheel (closed form) and compass gait (an independent integration written here)."""

import math
import time

import numpy as np
import pytest
from pydrake.examples import CompassGait
from pydrake.systems.primitives import LinearSystem

from ferl_drake.gait.limit_cycle import find_limit_cycle, rimless_wheel_answer, rimless_wheel_map
from ferl_drake.gait.return_map import BudgetExhausted, NoCrossing, ReturnMap

W, ZETA = 2.0, 0.1


def oscillator_map(system=None, **kw):
    """ẍ + 2ζωẋ + ω²x = 0, section x = 0 crossed upward, coordinate ẋ."""
    A = np.array([[0.0, 1.0], [-W * W, -2 * ZETA * W]])
    if system is None:
        system = LinearSystem(A, np.zeros((2, 0)), np.zeros((0, 2)), np.zeros((0, 0)))
    return ReturnMap(system, lambda c: c.get_continuous_state_vector()[0],
                     lambda x, c: c.SetContinuousState([0.0, x[0]]),
                     lambda c: [c.get_continuous_state_vector()[1]], **{"step": 0.05, **kw})


def test_crossings_are_located_to_the_closed_form():
    wd = W * math.sqrt(1 - ZETA ** 2)
    decay = math.exp(-ZETA * W * 2 * math.pi / wd)
    x1, T = oscillator_map()([1.0])
    assert x1[0] == pytest.approx(decay, rel=1e-9)
    assert T == pytest.approx(2 * math.pi / wd, rel=1e-9)  # not the 0.05 s grid
    x2, T2 = oscillator_map(crossing=2)([1.0])  # P², a period-2 map
    assert x2[0] == pytest.approx(decay ** 2, rel=1e-9) and T2 == pytest.approx(2 * T)
    x_down, T_down = oscillator_map(direction=-1)([1.0])  # the next downward crossing
    assert T_down == pytest.approx(math.pi / wd, rel=1e-9)
    assert x_down[0] == pytest.approx(-math.exp(-ZETA * W * math.pi / wd), rel=1e-9)


def test_budgets_and_bad_arguments_are_clear_errors():
    with pytest.raises(NoCrossing, match="within 1.0 s of simulated time"):
        oscillator_map(max_time=1.0)([1.0])
    with pytest.raises(NoCrossing, match=r"\(1 of 3 found\)"):
        oscillator_map(max_time=5.0, crossing=3)([1.0])
    slow = oscillator_map(max_seconds=0.0)
    with pytest.raises(BudgetExhausted, match="wall-clock budget of 0.0 s"):
        slow([1.0])
    with pytest.raises(NoCrossing, match="stopped: too fast"):
        oscillator_map(abort=lambda c: "stopped: too fast"
                       if c.get_continuous_state_vector()[1] > 0.5 else None)([1.0])
    for kw, msg in (({"direction": 2}, "direction must be"), ({"step": 0.0}, "positive"),
                    ({"crossing": 0}, "crossing must be")):
        with pytest.raises(ValueError, match=msg):
            oscillator_map(**kw)


def test_a_step_the_simulator_cannot_take_is_a_named_no_crossing():
    """Drake's contact solver can fail at a state no gait visits (a perturbed section state
    deep in the ground: "Call to Solve() failed"). The map raises StepFailed, a NoCrossing
    with the simulator's message, so an orbit search or a Jacobian treats the stride as one
    that does not return instead of ending the analysis."""
    from pydrake.systems.analysis import Simulator

    from ferl_drake.gait.return_map import StepFailed

    class Fragile:  # Drake's Simulator, failing wherever the oscillator's speed exceeds 1.5
        def __init__(self, system, context):
            self.simulator, self.context = Simulator(system, context), context

        def __getattr__(self, name):
            return getattr(self.simulator, name)

        def AdvanceTo(self, t):
            if self.context.get_continuous_state_vector()[1] > 1.5:
                raise RuntimeError("Call to Solve() failed: factorization not ready.")
            return self.simulator.AdvanceTo(t)

    system = oscillator_map().system
    P = oscillator_map(system, simulator=lambda context: Fragile(system, context))
    x1, T = P([1.0])  # a stride whose speed stays below 1: the simulator never fails
    x_ref, T_ref = oscillator_map()([1.0])
    assert x1[0] == pytest.approx(x_ref[0], rel=1e-12) and T == pytest.approx(T_ref, rel=1e-12)
    with pytest.raises(StepFailed, match=r"t = 0\.000 s: Call to Solve\(\) failed") as e:
        P([2.0])
    assert isinstance(e.value, NoCrossing)


def test_discrete_time_systems_cross_at_the_first_sample_past_the_section():
    """x[n+1] = R(θ) x[n] with period 0.1 s: x₀ crosses 0 upward every 2π/θ samples."""
    th = 2 * math.pi / 12.5  # 12.5 samples a turn: the crossing falls between samples
    R = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]])
    system = LinearSystem(R, np.zeros((2, 0)), np.zeros((0, 2)), np.zeros((0, 0)),
                          time_period=0.1)
    P = ReturnMap(system, lambda c: c.get_discrete_state_vector()[0],
                  lambda x, c: c.SetDiscreteState([x[0], x[1]]),
                  lambda c: c.get_discrete_state_vector().CopyToVector(), step=0.1)
    x0 = np.array([0.0, -1.0])  # on the section; x[n] = sin(nθ) rises from it at once
    x1, T = P(x0)
    n = round(T / 0.1)
    assert T == pytest.approx(n * 0.1)  # a sample time
    np.testing.assert_allclose(x1, np.linalg.matrix_power(R, n) @ x0, atol=1e-12)
    before = np.linalg.matrix_power(R, n - 1) @ x0
    assert before[0] < 0 <= x1[0]  # the first sample past the section
    assert n == 13  # the starting point is not a crossing: x is back up after a turn, ⌈12.5⌉


def test_the_rimless_wheel_to_six_digits():
    slope, spokes = 0.08, 8
    lc = find_limit_cycle(rimless_wheel_map(slope, spokes), [1.0])
    omega, mult = rimless_wheel_answer(slope, spokes)
    assert lc.found and lc.reliable, lc.unsure
    assert lc.fixed_point[0] == pytest.approx(omega, rel=1e-6)
    assert lc.multipliers[0].real == pytest.approx(mult, rel=1e-5)


# -- the compass gait, integrated independently -----------------------------------------------
M, MH, L, B, G, GAMMA = 5.0, 10.0, 1.0, 0.5, 9.81, 0.0525  # Drake's default parameters
A = L - B  # toe to leg mass; B: hip to leg mass


def _f(x):
    """Textbook compass-gait stance dynamics (Goswami et al. 1996) from its Lagrangian:
    point masses at the hip and on each leg, angles from the vertical."""
    st, sw, dst, dsw = x
    c, s = math.cos(st - sw), math.sin(st - sw)
    mass = np.array([[MH * L * L + M * (L * L + A * A), -M * L * B * c],
                     [-M * L * B * c, M * B * B]])
    rhs = -np.array([-M * L * B * s * dsw * dsw - (MH * L + M * (A + L)) * G * math.sin(st),
                     M * L * B * s * dst * dst + M * B * G * math.sin(sw)])
    return np.r_[dst, dsw, np.linalg.solve(mass, rhs)]


def _rk4(x, h):
    k1 = _f(x)
    k2 = _f(x + h / 2 * k1)
    k3 = _f(x + h / 2 * k2)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + _f(x + h * k3))


def _heel_strike(x):
    """Swing foot on the ramp, in front of the stance foot."""
    return max(2 * GAMMA - x[0] - x[1], x[1] - x[0])


def _impact(x):
    """Plastic heel strike by conservation of angular momentum: the whole walker's about the
    new stance toe, the trailing leg's about the hip; then the legs swap roles."""
    st, sw, dst, dsw = x

    def e(q):
        return np.array([math.sin(q), math.cos(q)])

    def de(q):
        return np.array([math.cos(q), -math.sin(q)])

    def cross(a, b):
        return a[0] * b[1] - a[1] * b[0]

    r1, rh = A * e(st), L * e(st)
    r2, toe = rh - B * e(sw), rh - L * e(sw)

    def momenta(v1, vh, v2):
        return np.array([M * cross(r1 - toe, v1) + MH * cross(rh - toe, vh)
                         + M * cross(r2 - toe, v2), M * cross(r1 - rh, v1)])

    vh = L * de(st) * dst
    before = momenta(A * de(st) * dst, vh, vh - B * de(sw) * dsw)

    def after(w):  # new stance = old swing leg (angle sw), new swing = old stance (st)
        vh = L * de(sw) * w[0]
        return momenta(vh - B * de(st) * w[1], vh, A * de(sw) * w[0])

    w = np.linalg.solve(np.column_stack([after([1, 0]), after([0, 1])]), before)
    return np.array([sw, st, w[0], w[1]])


def independent_map(y, h=4e-4):
    """Section just after heel strike, coordinates (stance, stancedot, swingdot)."""
    x = np.array([y[0], 2 * GAMMA - y[0], y[1], y[2]])
    t, g = 0.0, _heel_strike(x)
    while t < 5.0:
        xn = _rk4(x, h)
        if g > 0 >= _heel_strike(xn):
            lo, hi = 0.0, h
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _heel_strike(_rk4(x, mid)) > 0 else (lo, mid)
            post = _impact(_rk4(x, hi))
            return post[[0, 2, 3]], t + hi
        x, g, t = xn, _heel_strike(xn), t + h
    raise NoCrossing("the walker fell")


def drake_compass_gait_map():
    cg = CompassGait()

    def embed(y, c):
        c.SetContinuousState([y[0], 2 * GAMMA - y[0], y[1], y[2]])
        c.SetDiscreteState([0.0])  # the stance toe's position: it jumps at each heel strike
        c.get_mutable_abstract_state(0).set_value(True)

    return ReturnMap(cg, lambda c: abs(c.get_discrete_state_vector()[0]) - 1e-9, embed,
                     lambda c: c.get_continuous_state_vector().CopyToVector()[[0, 2, 3]],
                     step=0.01, max_time=5.0)


def test_drakes_compass_gait_matches_an_independent_integration():
    t0 = time.perf_counter()
    lc = find_limit_cycle(drake_compass_gait_map(), [-0.2, 1.0, 0.5])
    assert lc.found and lc.reliable, lc.unsure
    x = lc.fixed_point
    # The independent map at Drake's fixed point: a fixed point there too, to 1e-7.
    y, T = independent_map(x)
    np.testing.assert_allclose(y, x, atol=1e-7)
    assert T == pytest.approx(lc.period, rel=1e-7)
    # Its multipliers by central differences.
    h = 1e-5
    J = np.column_stack([(independent_map(x + h * e)[0] - independent_map(x - h * e)[0])
                         / (2 * h) for e in np.eye(3)])
    indep = np.sort_complex(np.linalg.eigvals(J))
    ours = np.sort_complex(lc.multipliers)
    np.testing.assert_allclose(ours, indep, atol=1e-5)  # ≥ 5 digits
    assert max(abs(ours)) < 1  # the passive gait is stable
    assert time.perf_counter() - t0 < 120


# rl: seed 2, the mended rl seed whose first two strides reproduce below 1e-9. The section
# coordinates (a quaternion rebuilt from roll-pitch-yaw, x and y dropped) carry ~1e-16
# roundoff, and a hop's 1.0-s section interval amplifies it: rl_v2_s0_8M gives 2.7e-9 then
# 1.6e-7, rl_v2_s1_8M 1.3e-9, rl_v2_s0_3.6M 8.9e-8 (2026-12-17; the map itself is
# deterministic); the next test bounds those misses by the loop's own roundoff sensitivity.
@pytest.mark.parametrize("name", ["rl_v2_s2_8M", "ferl_fixed_v2_s0_8M",
                                  "ferl_varied_v2_ds0_s2_8M",
                                  "ferl_varied_v2_robust_ramp_s0_8M"])
def test_the_ferl_return_map_is_the_simulated_loop(name):
    """Started from a recorded section state, the map gives the recorded next section: state
    to 1e-9, time and tick counts exactly; the feedforward's held T_step at the section is
    overwritten before it is read (any value gives the same map). A loop that reads the clock
    (the T_step ramp) is the map's only after the ramp: its sections start there."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.limit_cycle import FerlReturnMap, section_indices
    from ferl_drake.gait.record import record
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy(name))
    fd = build_diagram(pf.default_case, feedback=pf)
    r = record(fd, seconds=4.5)
    P = FerlReturnMap(fd)
    states, _ = P.section_states_from_record(r, after=1.5)
    assert P.start_time == (2.0 if "ramp" in name else 0.0)
    idx = section_indices(r.k_p)
    idx = idx[r.t[idx] >= max(1.5, P.start_time)]
    assert len(states) >= 3
    for k in range(2):
        x1, dt = P(states[k])
        assert np.abs(x1 - states[k + 1]).max() <= 1e-9
        assert round(dt / 0.01) == idx[k + 1] - idx[k]
        assert sum(P.last_piece) == idx[k + 1] - idx[k] and len(P.last_piece) == 4
        if pf.default_case == "ferl_varied":
            P.t_step = 0.123
            np.testing.assert_array_equal(P(states[k])[0], x1)
            P.t_step = 0.4


def test_a_hops_miss_is_no_more_than_roundoff_moves_the_map():
    """Where a hop's map misses its recording by more than 1e-9 (rl_v2_s0_8M: 2.7e-9, then
    1.6e-7), the miss is the loop's amplification of roundoff, not a different loop: it is no
    larger than the largest move of P(x) under three perturbations of x by 1e-15 (relative,
    for coordinates above 1) — the size of the section coordinates' own roundoff. A loop that
    differed (a drifting quaternion, a reset latch) missed by ~1e-2 (issue 22)."""
    from ferl_drake.control.policy import PolicyFile
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.limit_cycle import FerlReturnMap
    from ferl_drake.gait.record import record
    from ferl_drake.resources import shipped_policy

    pf = PolicyFile.load(shipped_policy("rl_v2_s0_8M"))
    fd = build_diagram(pf.default_case, feedback=pf)
    P = FerlReturnMap(fd)
    states, _ = P.section_states_from_record(record(fd, seconds=4.5), after=1.5)
    rng = np.random.default_rng(0)
    misses = []
    for k in range(2):
        x = states[k]
        x1 = P(x)[0]
        moved = max(np.abs(P(x + 1e-15 * np.maximum(1, np.abs(x))
                              * rng.choice([-1, 1], x.size))[0] - x1).max() for _ in range(3))
        misses.append(np.abs(x1 - states[k + 1]).max())
        assert 0 < moved and misses[-1] <= moved
    assert max(misses) > 1e-9  # the case the 1e-9 test cannot hold
