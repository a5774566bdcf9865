import math

import numpy as np
import pytest

from ferl_drake.gait.limit_cycle import (
    FerlReturnMap,
    LimitCycle,
    NoCrossing,
    find_limit_cycle,
    rimless_wheel_answer,
    rimless_wheel_map,
    section_indices,
)


@pytest.mark.parametrize("slope,spokes", [(0.08, 8), (0.12, 10)])
def test_rimless_wheel_fixed_point_and_floquet_multiplier(slope, spokes):
    P = rimless_wheel_map(slope=slope, spokes=spokes)
    omega, multiplier = rimless_wheel_answer(slope=slope, spokes=spokes)
    lc = find_limit_cycle(P, [omega * 1.4], fd_steps=(1e-2, 1e-3, 1e-4), fd_step=1e-3)
    assert lc.found and lc.stable, lc.reason
    assert lc.fixed_point[0] == pytest.approx(omega, rel=1e-5)
    assert abs(lc.multipliers[0]) == pytest.approx(multiplier, abs=1e-4)  # cos²(2α)
    for h, m in lc.step_study.items():  # insensitive to the finite-difference step
        assert abs(m[0]) == pytest.approx(multiplier, abs=1e-3), h
    assert lc.periodicity_error < 1e-5


def test_map_without_a_fixed_point_reports_no_convergence():
    # x -> x + 1 has no fixed point.
    lc = find_limit_cycle(lambda x: (x + 1.0, 1.0), [0.0], iterations=5, newton_steps=2)
    assert not lc.found and "did not converge" in lc.reason


def test_linear_map_multipliers():
    A = np.array([[0.5, 0.2], [0.0, -0.3]])
    lc = find_limit_cycle(lambda x: (A @ x + np.array([1.0, 2.0]) - A @ [1.0, 2.0], 1.0),
                          [3.0, -1.0])
    assert lc.found
    np.testing.assert_allclose(lc.fixed_point, [1.0, 2.0], atol=1e-6)
    np.testing.assert_allclose(sorted(np.abs(lc.multipliers)), [0.3, 0.5], atol=1e-6)


@pytest.mark.parametrize("t_step,cycle", [(0.4, 1.0), (0.2, 0.5), (0.6, 1.5)])
def test_section_detection_on_a_known_periodic_phase(t_step, cycle):
    """The machine's phase with period 2·(T + 0.25 T): the section (entering left lift)
    recurs exactly once per cycle, first after one full cycle."""
    from ferl_drake.control.feedforward import FeedforwardParams, advance_phase

    k, t, ks = 0, 0.0, []
    for _ in range(600):
        ks.append(k)
        k, t = advance_phase(k, t, t_step, 0.01, FeedforwardParams())
    idx = section_indices(np.array(ks))
    assert idx[0] * 0.01 == pytest.approx(cycle)
    np.testing.assert_allclose(np.diff(idx) * 0.01, cycle, atol=1e-9)
    assert len(section_indices(np.zeros(50))) == 0  # a machine stuck in one state: none


def test_feedforward_alone_has_no_limit_cycle():
    from ferl_drake.diagram import build_diagram, hold_still_feedback
    from ferl_drake.gait.record import record

    fd = build_diagram("ferl_fixed", feedback=hold_still_feedback())
    P = FerlReturnMap(fd)
    x0, _ = P.section_state_from_record(record(fd, seconds=1.2), after=0.5)
    with pytest.raises(NoCrossing, match="fell"):
        P(x0)
    lc = find_limit_cycle(P, x0, iterations=2)
    assert isinstance(lc, LimitCycle) and not lc.found
    assert "no section crossing" in lc.reason and "fell" in lc.reason
    assert math.isnan(lc.max_multiplier)


def test_the_rimless_wheel_cycle_is_reliable_and_polished():
    from ferl_drake.gait.limit_cycle import find_limit_cycle, rimless_wheel_map

    lc = find_limit_cycle(rimless_wheel_map(), np.array([1.0]))
    assert lc.found and lc.reliable and not lc.unsure, lc.unsure
    assert lc.periodicity_error < 1e-8 and lc.evaluations > 0


def test_a_non_smooth_map_is_flagged_unsure():
    """P(x) = 0.5 x + 0.3 |x|: fixed point 0, slopes 0.8 and 0.2 on either side."""
    from ferl_drake.gait.limit_cycle import find_limit_cycle

    lc = find_limit_cycle(lambda x: (0.5 * x + 0.3 * np.abs(x), 1.0), np.array([0.3]))
    assert lc.found and not lc.reliable
    assert any("not smooth" in u for u in lc.unsure) and "unsure" in lc.reason


def test_a_noisy_map_fails_its_step_study():
    """A contraction with 1e-9 of deterministic 'solver noise': small FD steps amplify it."""
    from ferl_drake.gait.limit_cycle import find_limit_cycle

    def P(x):
        noise = 1e-9 * np.sin(1e7 * x)
        return 0.6 * x + noise, 1.0

    lc = find_limit_cycle(P, np.array([0.2]), fd_steps=(1e-2, 1e-4, 1e-6, 1e-8),
                          fd_step=1e-4)
    assert lc.found and not lc.reliable
    assert any("step study disagrees" in u for u in lc.unsure)


def test_a_call_stops_at_its_budget():
    import time

    from ferl_drake.gait.limit_cycle import find_limit_cycle

    def slow(x):
        time.sleep(0.01)
        return 0.99 * x + 1.0, 1.0  # converges slowly to 100

    t0 = time.perf_counter()
    lc = find_limit_cycle(slow, np.array([0.0]), iterations=10_000, max_seconds=0.3)
    assert not lc.found and "budget exhausted" in lc.reason
    assert time.perf_counter() - t0 < 2.0
    lc = find_limit_cycle(slow, np.array([0.0]), iterations=10_000, max_evaluations=20)
    assert not lc.found and lc.evaluations == 20 and "max_evaluations" in lc.reason
