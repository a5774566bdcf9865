"""analysis/seed_spread.py: the seed effect's estimate, the mixed binomial, the criteria's
edges as robust.py codes them, and predictions that stay as first made."""

import math

import numpy as np
import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def ss():
    return analysis_script("seed_spread")


def seed(falls, mended=True):
    return {"blocks": [{"episodes": 100, "falls": k} for k in falls], "gaits": {"run": 1.0},
            "steady_vx": 4.0, "trained_mended": mended}


def test_the_spread_recovers_a_known_seed_effect_and_none_where_seeds_agree(ss):
    rng = np.random.default_rng(0)
    n, sigma = 100_000, 1.0  # episodes enough that the binomial noise hardly counts
    groups = []
    for _ in range(300):
        mean = rng.uniform(-4.0, 0.0)
        rates = 1 / (1 + np.exp(-(mean + sigma * rng.standard_normal(3))))
        groups.append([(int(rng.binomial(n, p)), n) for p in rates])
    est = ss.spread(groups + [[(5, 300)]])  # a one-seed setting adds nothing
    assert abs(est["sigma"] - sigma) < 0.1 and est["low"] < sigma < est["high"]
    assert est["df"] == 600 and est["settings"] == 300 and est["seeds"] == 900
    same = ss.spread([[(30, 300), (30, 300)], [(90, 300), (90, 300), (90, 300)]])
    assert same["sigma"] == 0.0 and same["df"] == 3
    with pytest.raises(ValueError, match="two seeds"):
        ss.spread([[(5, 300)], [(9, 300)]])


def test_the_chi2_quantile_inverts_the_tail(ss):
    sf = analysis_script("fall_blocks").chi2_sf
    for df in (1, 3, 7, 30):
        for q in (0.025, 0.5, 0.975):
            assert 1 - sf(ss.chi2_ppf(q, df), df) == pytest.approx(q, abs=1e-9)
    assert ss.chi2_ppf(0.95, 1) == pytest.approx(1.96 ** 2, rel=1e-3)  # z² at two-sided 95 %


def test_the_mixed_binomial_is_the_binomial_without_spread_and_spreads_with_it(ss):
    n, p = 40, 0.1
    pmf = ss.seed_pmf(n, math.log(p / (1 - p)), 0.0)
    exact = [math.comb(n, k) * p ** k * (1 - p) ** (n - k) for k in range(n + 1)]
    assert np.allclose(pmf, exact, atol=1e-12) and pmf.sum() == pytest.approx(1.0)
    wide = ss.seed_pmf(n, math.log(p / (1 - p)), 1.5)
    assert wide.sum() == pytest.approx(1.0, abs=1e-9)
    rng = np.random.default_rng(1)  # its mean, against draws of the model itself
    z = rng.standard_normal(400_000)
    mean = n * np.mean(1 / (1 + np.exp(-(math.log(p / (1 - p)) + 1.5 * z))))
    assert (wide * np.arange(n + 1)).sum() == pytest.approx(mean, rel=0.01)
    # a spread seed is more often fall-free and more often falls a lot than a fixed one
    assert wide[0] > pmf[0] and wide[20:].sum() > pmf[20:].sum()
    assert ss.chance_at_most(-1, n, 0.0, 1.0) == 0.0
    assert ss.chance_at_most(n, n, 0.0, 1.0) == pytest.approx(1.0)


def test_the_thresholds_are_robusts_criteria_at_their_edges(ss):
    robust = analysis_script("robust")
    assert ss.goal_most(300) == 6  # 2.0 %, upper bound 4.3 %; 7 is above 2 %
    assert robust.meets_rate(seed([2, 2, 2])) and not robust.meets_rate(seed([3, 2, 2]))
    assert ss.goal_most(100) == 0  # 1 of 100: its upper bound is above 5 %
    peer = robust.pool([seed([5, 5, 5]), seed([10, 10, 10])])  # 45 of 600
    most = ss.pool_most(peer, 600)
    assert robust.falls_lower(ss._measured(most, 600), peer)
    assert not robust.falls_lower(ss._measured(most + 1, 600), peer)
    assert ss.pool_most(seed([0, 0, 0]), 600) == -1  # nothing falls less than nothing
    # without spread, two seeds pooled are one binomial of 600 episodes
    p = 0.03
    chance = ss.chance_kept(peer, math.log(p / (1 - p)), 0.0)
    exact = sum(math.comb(600, k) * p ** k * (1 - p) ** (600 - k) for k in range(most + 1))
    assert chance == pytest.approx(exact, rel=1e-9)


def _results(**extra):
    out = {f"ferl_varied_v2_ds0_s{s}_8M": seed(f) for s, f in enumerate(([1, 0, 1], [15, 14, 15],
                                                                          [30, 33, 35]))}
    out["ferl_varied_v2_robust_long_s0_8M"] = seed([7, 6, 7])
    out["ferl_varied_v2_robust_ramp_s0_8M"] = seed([4, 4, 5])
    out["ferl_varied_v2_robust_ramp_s1_8M"] = seed([1, 2, 2])
    return {**out, **extra}


def test_a_prediction_is_made_once_and_judged_when_its_seed_is(ss):
    results = _results()
    groups = ss.settings(results)
    labels = [label for _, label, _ in groups]
    assert labels == ["ds0", "B: long", "D: ramp"]
    sigma = ss.spread([[ss.falls(m) for m in s.values()] for _, _, s in groups])
    opened = ss.open_screenings(results)
    assert [o["policy"] for o in opened] == ["ferl_varied_v2_robust_long_s1_8M"]  # D: settled
    robust = analysis_script("robust")
    most, n = robust.falls_to_keep([results["ferl_varied_v2_robust_long_s0_8M"]],
                                   robust.pool([results["ferl_varied_v2_ds0_s0_8M"],
                                                results["ferl_varied_v2_ds0_s1_8M"]]))
    assert (opened[0]["most"], opened[0]["n"]) == (most, n)
    cache = ss.update_predictions({}, results, sigma, "2026-12-24")
    made = cache["predictions"]["ferl_varied_v2_robust_long_s1_8M"]
    assert 0.0 < made["chance_low"] <= made["chance"] <= made["chance_high"] < 1.0
    # a later, different spread changes nothing already predicted
    again = ss.update_predictions(cache, results, {**sigma, "sigma": 3.0, "low": 2.0,
                                                   "high": 4.0}, "2026-12-25")
    assert again == cache
    assert "| ferl_varied_v2_robust_long_s1_8M | " in ss.table(cache, results)
    assert "not yet |" in ss.table(cache, results)
    judged = _results(ferl_varied_v2_robust_long_s1_8M=seed([0, 1, 0]))
    assert f"| 1 of 300: {'within' if 1 <= most else 'above'} |" in ss.table(cache, judged)
    # a setting trained before the mend is no evidence for the spread of mended ones
    old = _results(ferl_varied_v2_ds0_s2_8M=seed([30, 33, 35], mended=False))
    assert [len(s) for _, _, s in ss.settings(old)] == [2, 1, 2]


def test_a_planned_screening_passes_as_often_as_draws_of_the_model_do(ss):
    """chance_kept_design against the model drawn: seeds' log-odds, their binomial falls, the
    falls test on the pooled counts (robust.falls_lower, through _most_against)."""
    rng = np.random.default_rng(2)
    mean, sd, seeds, n, draws = -2.5, 1.5, 2, 300, 40_000
    most = np.array(ss._most_against(seeds * n))
    for ratio in (1.0, 0.25):
        def pooled(centre):
            p = 1 / (1 + np.exp(-(centre + sd * rng.standard_normal((draws, seeds)))))
            return rng.binomial(n, p).sum(axis=1)

        peer, cand = pooled(mean), pooled(mean + math.log(ratio))
        drawn = np.mean((most[peer] >= 0) & (cand <= most[peer]))
        assert ss.chance_kept_design(mean, sd, ratio, seeds) == pytest.approx(drawn, abs=0.01)
    # without a seed spread, a candidate like its peers is almost never "lower"
    assert ss.chance_kept_design(mean, 0.0, 1.0, seeds) < 0.01


def test_the_seeds_a_seed_level_test_needs(ss):
    # 2 (z_.975 + z_.8)² σ² / ln(OR)² = 15.7 for σ 1 and ln OR −1
    assert ss.seeds_needed(math.exp(-1), 1.0, 0.0) == 16
    assert ss.seeds_needed(math.exp(-1), 1.0, 1.0) == 32  # sampling variance adds to σ²
    assert ss.seeds_needed(0.1, 1.0, 0.0) < ss.seeds_needed(0.5, 1.0, 0.0)


def test_the_incomplete_beta_and_the_variance_ratio_test(ss):
    for x in (0.1, 0.3, 0.8):
        assert ss.beta_inc(2, 2, x) == pytest.approx(3 * x ** 2 - 2 * x ** 3, abs=1e-12)
        assert ss.beta_inc(1, 3, x) == pytest.approx(1 - (1 - x) ** 3, abs=1e-12)
    assert ss.beta_inc(0.5, 0.5, 0.5) == pytest.approx(0.5, abs=1e-12)
    # F(4, 4)'s upper 2.5 % point is 9.6045: there the two-sided p is 5 %
    one = {"sigma": 1.0, "binomial": 0.0, "df": 4}
    ratio = {"sigma": math.sqrt(9.6045), "binomial": 0.0, "df": 4}
    f, p = ss.variance_ratio(ratio, one)
    assert f == pytest.approx(9.6045) and p == pytest.approx(0.05, abs=1e-4)
    assert ss.variance_ratio(one, one)[1] == pytest.approx(1.0)
    assert ss.variance_ratio(one, ratio)[1] == pytest.approx(0.05, abs=1e-4)  # either side


def test_training_lengths_read_the_runs_own_curves_and_skip_other_episodes_and_plants(ss):
    """The shipped runs' curves: a run with the paper's 10-s episodes in the 0.01-s plant is
    read (its last 1 M steps), long episodes (B) and finer plants (G) are not."""
    robust = analysis_script("robust")
    results = {n: seed([1, 1, 1]) for n in (
        "ferl_varied_v2_ds0_s0_8M", "ferl_varied_v2_ds0_s1_8M",
        "ferl_varied_v2_robust_long_s0_8M", "ferl_varied_v2_robust_step_s0_8M",
        "ferl_varied_v2_robust_ramp_s0_8M")}
    assert robust.SETTINGS["ferl_varied"][1].format(0) in results
    runs = {run for run, _, _ in ss.training_lengths(results)["ferl_varied"]}
    assert runs == {"ferl_varied_v2_ds0_s0", "ferl_varied_v2_ds0_s1",
                    "ferl_varied_v2_robust_ramp_s0"}
    for _, length, rate in ss.training_lengths(results)["ferl_varied"]:
        assert 100 < length <= 1000 and rate == pytest.approx(0.01)
