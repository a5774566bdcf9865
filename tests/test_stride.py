"""Stride-to-stride stability validated on systems with known multipliers, plus noise."""

import numpy as np
import pytest

from ferl_drake.gait.stride import (
    TooFewStrides,
    divergence_exponent,
    floquet_from_strides,
    section_states,
    stride_stability,
)


def noisy_linear_strides(n, seed=1):
    """x_{k+1} = A x_k + noise, A with multipliers 0.8, −0.5, 0.3 and 0.6∠±40° (5-D)."""
    rng = np.random.default_rng(seed)
    A = np.zeros((5, 5))
    A[:3, :3] = np.diag([0.8, -0.5, 0.3])
    A[3:, 3:] = 0.6 * np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    P = np.linalg.qr(rng.normal(size=(5, 5)))[0]
    A = P @ A @ P.T
    x, out = np.zeros(5), []
    for _ in range(n):
        x = A @ x + 0.1 * rng.normal(size=5)
        out.append(x + 3.0)
    return np.array(out)


def test_known_multipliers_are_recovered_and_beat_the_shuffled_baseline():
    f = floquet_from_strides(noisy_linear_strides(1000), dims=5)
    assert f.max_multiplier == pytest.approx(0.8, abs=0.05)
    assert f.interval[0] < 0.8 < f.interval[1]
    assert f.baseline < 0.15 and f.above_baseline
    assert all(h == pytest.approx(0.8, abs=0.1) for h in f.halves)
    few = floquet_from_strides(noisy_linear_strides(60), dims=5)
    # Few strides: the regression estimate is biased low (Ahn & Hogan 2015) and its baseline
    # is far from 0 — why both are reported.
    assert few.baseline > f.baseline and few.interval[1] - few.interval[0] > \
        f.interval[1] - f.interval[0]


def test_rimless_wheel_with_random_slopes_gives_cos2_2alpha():
    """The rimless wheel's step map ω⁺ ← cos 2α · sqrt(ω⁺² + 4 (g/l) sin α sin γ), the slope
    γ perturbed at every step: its multiplier at the fixed point is cos² 2α."""
    rng = np.random.default_rng(2)
    alpha, gamma, w, ws = np.pi / 8, 0.08, 1.0, []
    for _ in range(400):
        g = gamma + 0.01 * rng.normal()
        w = np.cos(2 * alpha) * np.sqrt(w * w + 4 * 9.81 * np.sin(alpha) * np.sin(g))
        ws.append(w)
    f = floquet_from_strides(np.array(ws)[50:, None], dims=1)
    assert f.max_multiplier == pytest.approx(np.cos(2 * alpha) ** 2, abs=0.05)


def test_too_few_strides_and_bad_states_are_refused():
    with pytest.raises(TooFewStrides, match="at least 20"):
        floquet_from_strides(np.zeros((10, 3)))
    with pytest.raises(ValueError, match="NaN"):
        floquet_from_strides(np.full((30, 3), np.nan))
    f = floquet_from_strides(noisy_linear_strides(41))  # dims capped at (41 − 1) / 4 = 10
    assert f.dims <= 10


def test_divergence_exponent_separates_chaos_from_a_cycle():
    rng = np.random.default_rng(3)
    t = np.arange(0, 60, 0.01)
    cycle = divergence_exponent(np.sin(2 * np.pi * t) + 1e-3 * rng.normal(size=len(t)),
                                0.01, 1.0)
    s, xs = np.array([1.0, 1.0, 1.0]), []
    for _ in range(6000):  # Lorenz, 10 Euler substeps per sample
        for _ in range(10):
            x, y, z = s
            s = s + 0.001 * np.array([10 * (y - x), x * (28 - z) - y, x * y - 8 / 3 * z])
        xs.append(s[0])
    chaos = divergence_exponent(np.array(xs[1000:]), 0.01, 0.75)
    assert cycle < 0.3 < 0.6 < chaos
    with pytest.raises(TooFewStrides):
        divergence_exponent(np.sin(np.arange(100) * 0.1), 0.01, 1.0)


def test_a_shipped_gait_has_a_stride_to_stride_estimate():
    from ferl_drake.diagram import build_diagram
    from ferl_drake.gait.record import record
    from ferl_drake.gait.stride import stride_events
    from ferl_drake.resources import shipped_policy

    # The seed that keeps going (100 of 100 sixty-second episodes): a chaotic gait that falls
    # in a third of its episodes (seed 2) fell in this rollout on another CPU's roundoff.
    fd = build_diagram("ferl_varied", feedback=shipped_policy("ferl_varied_v2_ds0_s0_8M"))
    r = record(fd, seconds=16.0)
    assert not r.fell
    states = section_states(r, 0.0)
    assert states.shape[1] == 24 and len(states) >= 20
    # Bounces of the stance foot do not start strides: a stride is 0.4–0.8 s here.
    strides = np.diff(r.t[stride_events(r)])
    assert 0.4 < np.median(strides) < 0.8
    s = stride_stability(r, phases=(0.0,))
    assert 0 < s["max_multiplier"] < 5 and s["strides"] == len(states)
    assert np.isfinite(s["stride_time_cv"])


def test_the_interval_covers_the_true_multiplier_though_the_estimate_is_biased_low():
    """Few strides bias the estimate low; the percentile bootstrap is shifted up from it and so
    still covers the true 0.8 (a bias-corrected interval, centred on the low estimate, covers
    it in only 69–86 % at 40–100 strides: docs/gait.md)."""
    fits = [floquet_from_strides(noisy_linear_strides(40, seed=100 + s), dims=5,
                                 resamples=300, shuffles=10, seed=s) for s in range(20)]
    assert np.mean([f.max_multiplier for f in fits]) < 0.76  # biased low (true 0.8)
    covered = [f.interval[0] <= 0.8 <= f.interval[1] for f in fits]
    assert np.mean(covered) >= 0.9


def test_the_residual_bootstrap_covers_the_multiplier_with_few_strides_a_dimension():
    """20 dimensions, 89 strides (4.4 a dimension, as the stride fit allows): the residual
    bootstrap's interval covers the true 0.7 in ≥ 80 % of fits; resampling stride pairs, which
    repeats strides and inflates max |λ|, covered it in 60 % of these same fits."""
    def strides(seed, d=20, n=89):
        rng = np.random.default_rng(seed)
        Q = np.linalg.qr(rng.normal(size=(d, d)))[0]
        J = Q @ np.diag(np.r_[0.7, np.linspace(-0.5, 0.5, d - 1)]) @ Q.T
        x, out = np.zeros(d), []
        for _ in range(n + 50):
            x = J @ x + rng.normal(size=d)
            out.append(x)
        return np.array(out[50:])

    fits = [floquet_from_strides(strides(200 + s), dims=20, resamples=300, shuffles=10, seed=s)
            for s in range(20)]
    assert np.mean([f.interval[0] <= 0.7 <= f.interval[1] for f in fits]) >= 0.8


def _contact(n, spans):
    """(n, 2) contact flags, each foot's stance as [(start, end), ...] sample spans."""
    c = np.zeros((n, 2), bool)
    for foot, ss in enumerate(spans):
        for a, b in ss:
            c[a:b, foot] = True
    return c


def test_stride_starts_count_a_touchdown_over_a_long_stance_and_not_a_bounce():
    from ferl_drake.gait.stride import stride_starts

    dt = 0.01
    # The start from rest: the right foot stays down (0–150), the left lands at 40 and again
    # at 149 (the case: the right has not touched down since; it carried the robot
    # alone while the left swung) — both are stride starts, then a normal alternation.
    c = _contact(400, [[(40, 90), (149, 200), (250, 300), (350, 400)],
                       [(0, 150), (190, 260), (290, 360)]])
    np.testing.assert_array_equal(stride_starts(c, dt, 0), [40, 149, 250, 350])
    # A bounce: the left re-lands at 65 during its own stance while the right is in the air
    # (no right support in between): not a stride; nor is chatter ≤ 20 ms.
    c = _contact(300, [[(40, 60), (65, 100), (140, 141), (143, 200), (240, 300)],
                       [(100, 150), (200, 250)]])
    np.testing.assert_array_equal(stride_starts(c, dt, 0), [40, 140, 240])  # 140: chatter filled
    # The other foot's support shorter than MIN_SUPPORT (0.1 s) without a touchdown of its
    # own: not a stride (a double-support bounce).
    c = _contact(300, [[(40, 100), (105, 200)], [(0, 300)]])
    np.testing.assert_array_equal(stride_starts(c, dt, 0), [40])


def test_stride_statistics_leave_out_the_start_from_rest():
    from ferl_drake.gait.record import Rollout
    from ferl_drake.gait.stride import START_FROM_REST, stride_events, stride_time_cv

    dt, n = 0.01, 1200
    # Left strides every 0.5 s from 3 s on, one 0.8 s start-up stride before: the CV of the
    # strides after START_FROM_REST is 0.
    starts = [30, 110] + list(range(300, n - 40, 50))
    left = [(a, a + 25) for a in starts]
    right = [(a + 25, a + 50) for a in starts]
    c = _contact(n, [left, right])
    r = Rollout.__new__(Rollout)
    r.contact, r.dt, r.t = c, dt, np.arange(n) * dt
    r.fell_at = float("nan")
    assert START_FROM_REST == 2.5
    assert stride_time_cv(r) == pytest.approx(0.0, abs=1e-12)
    assert stride_time_cv(r, skip=0.0) > 0.1
    assert r.t[stride_events(r)[0]] == pytest.approx(3.0)
