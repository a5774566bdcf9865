"""The claim criterion: a seed passes at ≥ 50 % of episodes; a case holds on 2 of 3 seeds."""

import pytest

from ferl_drake.evaluation.claims import CLAIMS, over_seeds, passes, verdict


def _ev(share, falls=0.1, vx=2.0, steady=2.2):
    return {"gait_share": share, "fall_rate": falls, "mean_vx": vx, "steady_vx": steady}


def test_the_six_claims_are_the_papers():
    assert set(CLAIMS) == {("rl", "3.6M"), ("rl", "8M"), ("ferl_fixed", "2.4M"),
                           ("ferl_fixed", "8M"), ("ferl_varied", "2.4M"), ("ferl_varied", "8M")}
    assert CLAIMS[("ferl_varied", "8M")].gait == "run" and CLAIMS["rl", "8M"].speed == 4.3
    assert CLAIMS[("ferl_fixed", "2.4M")].gait == "walk"


def test_a_seed_passes_at_half_its_episodes_and_not_below():
    run = CLAIMS[("ferl_varied", "8M")]
    assert passes(run, {"run": 0.5, "skip": 0.5})
    assert not passes(run, {"run": 0.48, "skip": 0.52})
    assert not passes(run, {"skip": 1.0})  # a class never seen counts as 0 %


@pytest.mark.parametrize("n_pass, n_seeds, expected", [
    (2, 2, "holds"), (2, 3, "holds"), (3, 3, "holds"),
    (0, 2, "fails"), (1, 3, "fails"), (0, 3, "fails"),
    (1, 2, "open"), (1, 1, "open"), (0, 1, "open"), (0, 0, "open"),
])
def test_the_case_verdict_is_decided_by_two_of_three(n_pass, n_seeds, expected):
    assert verdict(n_pass, n_seeds) == expected


@pytest.mark.parametrize("n_pass, n_seeds", [(3, 2), (-1, 2), (1, 4)])
def test_an_impossible_count_is_an_error(n_pass, n_seeds):
    with pytest.raises(ValueError, match="passes of"):
        verdict(n_pass, n_seeds)


def test_over_seeds_gives_mean_range_ratios_and_the_verdict():
    skip = CLAIMS[("ferl_fixed", "8M")]  # the paper's 3.0 m/s
    s = over_seeds(skip, [_ev({"skip": 1.0}, 0.2, 2.4, 2.7), _ev({"skip": 0.4, "walk": 0.6},
                                                                 0.3, 1.5, 1.8),
                          _ev({"skip": 0.9, "hop": 0.1}, 0.1, 2.1, 2.4)])
    assert (s["seeds"], s["passes"], s["verdict"]) == (3, 2, "holds")
    assert s["share"]["min"] == 0.4 and s["share"]["max"] == 1.0
    assert s["falls"]["mean"] == pytest.approx(0.2)
    assert s["speed"]["mean"] == pytest.approx(2.0)
    assert s["steady_ratio"]["max"] == pytest.approx(2.7 / 3.0)
    assert s["speed_ratio"]["min"] == pytest.approx(0.5)
    with pytest.raises(ValueError, match="no evaluations"):
        over_seeds(skip, [])
