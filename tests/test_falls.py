"""Fall anatomy on synthetic episodes with known leans, onsets and directions."""

import math

import numpy as np
import pytest

from ferl_drake.gait.falls import COLUMNS, direction_name, fall_anatomy, lean, lift_lean

DT = 0.01


def quat_about(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    return (math.cos(angle / 2), *(math.sin(angle / 2) * axis))


def test_lean_is_pitch_and_minus_roll_and_has_no_gimbal_lock():
    fwd, left, tilt, az = lean(*quat_about([0, 1, 0], 0.3))  # +pitch: nose down, forward
    assert fwd == pytest.approx(0.3) and left == pytest.approx(0.0, abs=1e-12)
    assert tilt == pytest.approx(0.3) and direction_name(az) == "forward"
    fwd, left, tilt, az = lean(*quat_about([1, 0, 0], 0.4))  # +roll: up axis toward −y
    assert left == pytest.approx(-0.4) and direction_name(az) == "right"
    # tipped past horizontal, diagonally forward-left: the tilt keeps growing past 90°
    fwd, left, tilt, az = lean(*quat_about([-1, 1, 0], 2.0))
    assert tilt == pytest.approx(2.0) and direction_name(az) == "forward-left"
    assert direction_name(math.pi) == direction_name(-math.pi) == "backward"


def episode(n, fall_from=None, axis=(0, 1, 0), k_p=2, lifting_down=False):
    """Walking in place: height and leans wobble inside ±1 cm / ±0.05 rad; from `fall_from`
    the torso tips about `axis` at 2 rad/s and drops."""
    t = np.arange(n) * DT
    r = np.zeros((n, len(COLUMNS)))
    wobble = 0.05 * np.sin(2 * np.pi * 2 * t)
    q = [quat_about([0, 1, 0], w) for w in wobble]
    r[:, 0] = 0.01 * np.sin(2 * np.pi * 2 * t)
    if fall_from is not None:
        for i in range(fall_from, n):
            q[i] = quat_about(axis, 0.05 * math.sin(2 * math.pi * 2 * t[fall_from])
                              + 2.0 * (t[i] - t[fall_from]) + 1e-3)
            r[i, 0] = -0.4 * ((i - fall_from + 1) / (n - fall_from)) ** 2
    for i, qi in enumerate(q):
        fwd, left, tilt, az = lean(*qi)
        r[i, [1, 2, 7, 8]] = fwd, left, tilt, az
    r[:, 4] = k_p
    r[:, 5] = lifting_down
    return r


def test_falls_are_timed_directed_and_their_onset_found():
    steady = [(episode(500), False) for _ in range(3)]
    falls = [(episode(300, fall_from=250), True),
             (episode(200, fall_from=120, axis=(-1, 0, 0), k_p=0, lifting_down=True), True)]
    a = fall_anatomy(steady + falls, DT)
    assert a["episodes"] == 5 and len(a["falls"]) == 2 and len(a["traces"]) == 2
    first, second = a["falls"]
    assert first["episode"] == 3 and first["time"] == pytest.approx(3.0)
    assert first["direction"] == "forward" and second["direction"] == "left"
    # The onset: where the series leaves the steady band, within a few ticks of the start
    assert first["onset_before"] == pytest.approx(0.5, abs=0.04)
    assert second["onset_before"] == pytest.approx(0.8, abs=0.04)
    assert first["onset_state"] == "right lift" and first["lifting_foot_down"] is False
    assert second["onset_state"] == "left lift" and second["lifting_foot_down"] is True
    assert len(a["traces"][0]) == 150  # the last 1.5 s


def test_a_fall_without_tipping_sinks_and_all_falls_have_no_band():
    r = episode(200)
    r[100:, 0] = np.linspace(0, -0.45, 100)  # the torso drops upright
    a = fall_anatomy([(r, True)], DT)
    assert a["band"] is None and a["falls"][0]["direction"] == "sinks (upright torso)"
    assert a["falls"][0]["onset_before"] == pytest.approx(1.99)  # no band: the first tick
    with pytest.raises(ValueError, match="columns"):
        fall_anatomy([(np.zeros((10, 3)), True)], DT)
    with pytest.raises(ValueError, match="at least one"):
        fall_anatomy([], DT)


def rocking(ticks, lift, double, rock_deg, offset=0):
    """A gait's series (COLUMNS) whose feedforward cycles left lift, double stance, right
    lift, double stance (`lift` and `double` ticks) and whose lean forward grows by rock_deg
    over each right lift and falls back over each left lift."""
    r = np.zeros((ticks, len(COLUMNS)))
    cycle = [0] * lift + [1] * double + [2] * lift + [3] * double
    k = np.array([cycle[(t + offset) % len(cycle)] for t in range(ticks)])
    r[:, COLUMNS.index("k_p")] = k
    step = math.radians(rock_deg) / lift
    rate = np.where(k == 2, step, np.where(k == 0, -step, 0.0))
    r[:, COLUMNS.index("forward")] = 0.05 + np.cumsum(rate)
    return r


def test_lift_lean_reads_a_torso_rocking_once_per_stride():
    eps = [(rocking(1000, 40, 10, 6.0, offset=o), False) for o in (0, 7, 23)]
    out = lift_lean(eps, DT)
    assert out["left"][0] == pytest.approx(-6.0) and out["right"][0] == pytest.approx(6.0)
    assert out["left"][1] == pytest.approx(0.0, abs=1e-9)
    # The lifts after the 2.5 s start, whole ones only: 7.5 s of 1 s cycles, each episode's
    # series ending inside or after a lift.
    assert 7 * 3 <= out["left"][2] <= 8 * 3 and 7 * 3 <= out["right"][2] <= 8 * 3
    # A mirror-symmetric gait leans alike over both; a fall's last 1.5 s is left out.
    sym = rocking(1000, 40, 10, 0.0)
    sym[:, COLUMNS.index("forward")] = 0.05
    falling = rocking(600, 40, 10, 0.0)
    falling[:, COLUMNS.index("forward")] = 0.05
    falling[450:, COLUMNS.index("forward")] = np.linspace(0.05, 1.5, 150)  # the fall
    out = lift_lean([(sym, False), (falling, True)], DT)
    assert out["left"][0] == pytest.approx(0.0) and out["right"][0] == pytest.approx(0.0)
    assert lift_lean([(sym[:100], False)], DT)["left"][2] == 0  # all of it before 2.5 s


def test_the_falls_figure_draws_every_falling_policy_of_the_block(tmp_path):
    """docs/figures/falls.png is the block's: every cached policy that falls, whichever
    policies one call of analysis/falls.py measured (it once drew only those)."""
    from conftest import analysis_script

    falls = analysis_script("falls")
    trace = [[0.0, 0.0, 0.0]] * 20 + [[-0.4, 1.2, 0.1]]
    band = {"height": [-0.1, 0.05], "forward": [-0.2, 0.2], "left": [-0.1, 0.1]}
    results = {"a_v2_s0_8M": {"falls": [{"time": 6.0}], "episodes": 50, "band": band,
                              "traces": [trace]},
               "b_v2_s0_8M": {"falls": [], "episodes": 50, "band": band, "traces": []},
               "c_v2_s1_8M": {"falls": [{"time": 3.0}] * 2, "episodes": 50, "band": None,
                              "traces": [trace, trace]}}
    path = tmp_path / "falls.png"
    assert falls.figure(results, path) == ["a_v2_s0_8M", "c_v2_s1_8M"]
    assert path.read_bytes()[:4] == b"\x89PNG"


def test_rock_and_falls_ranks_the_rock_against_the_pooled_falls_per_case():
    """docs/falls.md's block rock-and-falls: the rock is half the difference of the leans over
    the two lifts; ρ per case over the policies with fall blocks, and for a case with a policy
    in another plant also over those in the paper's 0.01-s plant."""
    from conftest import analysis_script

    falls = analysis_script("falls")

    def res(left, right):
        return {"lifts": {"left": (left, 0.1, 10), "right": (right, 0.1, 10)}}

    def blocks(k):
        return {"blocks": [{"episodes": 100, "falls": k}] * 3}

    results = {f"ferl_varied_v2_ds0_s{i}_8M": res(-x, x) for i, x in enumerate((0.2, 1, 2, 3))}
    results["ferl_varied_v2_robust_step_s0_8M"] = res(3.4, -2.8)
    results["ferl_fixed_v2_s0_8M"] = res(-12, 13)  # no fall blocks: not in the block
    measured = {f"ferl_varied_v2_ds0_s{i}_8M": blocks(k) for i, k in enumerate((0, 2, 9, 30))}
    measured["ferl_varied_v2_robust_step_s0_8M"] = blocks(0)
    steps = {n: 0.01 for n in measured} | {"ferl_varied_v2_robust_step_s0_8M": 0.0025}
    assert falls.rock(results["ferl_varied_v2_robust_step_s0_8M"]) == pytest.approx(3.1)
    block = falls.rock_and_falls(results, measured, steps)
    assert "ferl_fixed_v2_s0_8M" not in block
    assert "| ferl_varied | ferl_varied_v2_robust_step_s0_8M | 3.1 | 0.0025 s | 0.0 %" in block
    # all five: the finer plant's policy rocks most and ties the fewest falls (rock ranks
    # 1..5 against fall ranks 1.5, 3, 4, 5, 1.5: ρ = 2 / √95)
    assert "ferl_varied, all: Spearman's ρ between the rock and the falls +0.21 over 5" in block
    # the four in the paper's plant rank alike: ρ = 1, p = 2/24
    assert ("ferl_varied, trained and judged in the 0.01-s plant: Spearman's ρ between the rock "
            "and the falls +1.00 over 4 policies (exact permutation p = 0.083") in block


def test_first_lift_tells_a_policys_rock_from_the_starts():
    """analysis/first_lift.py's block: a rock whose forward lift stays on one side under both
    starts is the policy's; one that changes side with the start is the start's."""
    from conftest import analysis_script

    first = analysis_script("first_lift")

    def r(left, right, falls):
        return {"episodes": 50, "falls": falls,
                "fall_times": [1.0] * (falls - 1) + [6.0] if falls else [],
                "lifts": {"left": [left, 0.1, 40], "right": [right, 0.1, 40]}}

    usual = {"a_v2_s0_8M": r(-2.5, 2.7, 8) | {"falls": [{}] * 8},
             "b_v2_s0_8M": r(-2.0, 2.0, 1) | {"falls": [{}]}}
    right_first = {"a_v2_s0_8M": r(-3.3, 3.6, 5), "b_v2_s0_8M": r(2.1, -1.9, 0),
                   "c_v2_s0_8M": r(0.0, 0.0, 0)}  # c: not in the falls block, no row
    block = first.table(right_first, usual)
    assert first.forward_lift(usual["a_v2_s0_8M"]["lifts"]) == "right"
    assert "| a_v2_s0_8M | 8 of 50, -2.5 ± 0.1 / +2.7 ± 0.1 | 5 of 50, -3.3 ± 0.1 / +3.6 ± 0.1 " \
           "| 4 of 5 | right either way: the policy's |" in block
    assert "| b_v2_s0_8M | 1 of 50" in block and "right, then left: the start's |" in block
    assert "c_v2_s0_8M" not in block
    none = [float("nan"), float("nan"), 0]  # every episode fell before a whole lift
    right_first["b_v2_s0_8M"] = {"episodes": 50, "falls": 50, "fall_times": [1.2] * 50,
                                 "lifts": {"left": none, "right": none}}
    block = first.table(right_first, usual)
    assert "| 50 of 50, no whole lifts to read | 50 of 50 | — (nothing to compare) |" in block


def test_the_sampled_permutation_p_agrees_with_the_exact_one():
    """Beyond spearman_exact's 8 pairs the rock-and-falls block samples orderings: on 7 pairs
    the sample's ρ is the exact one and its p within sampling error of the exact p."""
    from conftest import analysis_script

    gd = analysis_script("gait_dynamics")
    x, y = [0.2, 2.8, 4.4, 6.1, 1.6, 1.8, 3.1], [0.7, 14.7, 32.7, 54.3, 4.3, 1.7, 0.0]
    r, p = gd.spearman_exact(x, y)
    rs, ps = gd.spearman_sampled(x, y)
    assert rs == pytest.approx(r, abs=1e-12)
    assert ps == pytest.approx(p, abs=4 * np.sqrt(p * (1 - p) / gd.SAMPLED) + 1e-9)
    r9, p9 = gd.spearman_sampled(list(range(9)), list(range(9)))
    assert r9 == pytest.approx(1.0) and p9 < 1e-4  # 2 of 9! orderings are as extreme
    assert gd.spearman_test(x, y) == (r, p, "exact permutation p")
    assert gd.spearman_test(list(range(9)), list(range(9))) == \
        (r9, p9, f"permutation p over {gd.SAMPLED:,} seeded orderings")


def test_falls_over_a_minute_count_windows_exposures_and_the_rate_test():
    """analysis/falls.py's over-a-minute block: each 10-s window counts the falls of the
    episodes standing at its start; the rates divide falls by episode-seconds standing; the
    conditional test of equal rates is the binomial one, exactly."""
    from conftest import analysis_script

    falls = analysis_script("falls")
    # 4 episodes: falls at 3 s, 12 s and 12 s; one lasts the minute
    long = {"episodes": 4, "seconds": 60.0, "fall_times": [12.0, 3.0, 12.0]}
    h = falls.hazard(long)
    assert h["windows"] == [(1, 4), (2, 3), (0, 1), (0, 1), (0, 1), (0, 1)]
    # 2.5–10 s: the 3-s fall stood 0.5 s, the other three 7.5 s each; after 10 s: 2 + 2 + 50
    assert h["early"][2.5] == (1, 0.5 + 3 * 7.5) and h["early"][5.0] == (0, 3 * 5.0)
    assert h["later"] == (2, 2.0 + 2.0 + 50.0)
    # given the 3 falls, those before 10 s are binomial(3, e1 / (e1 + e2)); 1 is the most
    # likely count, so p = 1; with 0 before 10 s over 15 s against 54 s, p sums the counts
    # no likelier than 0
    assert h["p"][2.5] == pytest.approx(1.0)
    q = 15.0 / (15.0 + 54.0)
    probs = [math.comb(2, k) * q ** k * (1 - q) ** (2 - k) for k in range(3)]
    assert h["p"][5.0] == pytest.approx(sum(p for p in probs if p <= probs[0]))
    assert falls.rate_ratio_p(5, 10.0, 5, 10.0) == pytest.approx(1.0)
    assert falls.rate_ratio_p(10, 10.0, 0, 10.0) == pytest.approx(2 * 0.5 ** 10)
    block = falls.over_a_minute({"a_v2_s0_8M": {"long": long}, "b_v2_s0_8M": {"long": None},
                                 "c_v2_s0_8M": {"long": {"episodes": 10, "seconds": 60.0,
                                                         "falls": 0}}})
    assert "| a_v2_s0_8M | 1 of 4 | 1/4, 2/3, 0/1, 0/1, 0/1, 0/1 | 2.61 (1) | 0.00 (0) | " \
           "2.22 (2) | 0.9 (p " in block and "— (none before 10 s) |" in block
    assert "b_v2_s0_8M" not in block and "c_v2_s0_8M" not in block  # untimed: no row
