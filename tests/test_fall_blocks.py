"""The fall-block study's statistics: χ² tail probabilities and the homogeneity test."""

import math

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def fb():
    return analysis_script("fall_blocks")


@pytest.mark.parametrize("x, df, p", [(3.841459, 1, 0.05), (5.991465, 2, 0.05),
                                      (7.814728, 3, 0.05), (11.0705, 5, 0.05),
                                      (6.634897, 1, 0.01), (0.4549364, 1, 0.5),
                                      (30.57791, 15, 0.01)])
def test_chi2_tail_matches_the_tables(fb, x, df, p):
    assert fb.chi2_sf(x, df) == pytest.approx(p, rel=1e-5)


def test_chi2_tail_of_two_degrees_is_the_exponential(fb):
    for x in (0.1, 1.0, 4.0, 12.0, 40.0):
        assert fb.chi2_sf(x, 2) == pytest.approx(math.exp(-x / 2), rel=1e-12)


def test_homogeneity_of_blocks(fb):
    chi2, df, p = fb.homogeneity([10, 10, 10], [100, 100, 100])
    assert (chi2, df, p) == (0.0, 2, 1.0)
    # the ferl_varied_v2_ds0_s2_8M blocks: 9/100 (10,000+), 22/100, 12/100
    chi2, df, p = fb.homogeneity([9, 22, 12], [100, 100, 100])
    expected = 300 * (9 ** 2 / (100 * 43) + 22 ** 2 / (100 * 43) + 12 ** 2 / (100 * 43)
                      + 91 ** 2 / (100 * 257) + 78 ** 2 / (100 * 257) + 88 ** 2 / (100 * 257)
                      - 1)
    assert chi2 == pytest.approx(expected) and df == 2 and p == pytest.approx(
        math.exp(-expected / 2))
    assert p < 0.05
    assert fb.homogeneity([0, 0, 0], [100, 100, 100])[2] == 1.0


def test_a_policy_meeting_the_pooled_goal_reports_its_long_episodes(fb):
    def r(falls, long=None):
        out = {"blocks": [{"seed": s, "episodes": 100, "falls": k}
                          for s, k in zip(fb.BLOCKS, falls)]}
        if long is not None:
            out["long"] = {"seed": 40_000, "episodes": 100, "seconds": 60.0, "falls": long,
                           "main_gait": "skip"}
        return out

    assert fb.meets_rate_goal(r([2, 1, 3]))  # 2.0 %, upper bound 4.3 %
    assert not fb.meets_rate_goal(r([3, 2, 3]))  # 2.7 %
    text = fb.table({"a_8M": r([0, 0, 0], long=4), "b_8M": r([10, 12, 9])})
    assert "The robust goal (≤ 2 %, upper bound ≤ 5 %, pooled): a_8M." in text
    assert "a_8M over 100 episodes of 60 s (seeds 40,000+): 96 without a fall" in text


def test_a_policy_is_named_or_given_by_its_path(fb, tmp_path):
    """A shipped name resolves through the manifest; a run not shipped yet by its file (a
    relative path is the checkout's); a missing file is not silently a name."""
    from ferl_drake.resources import shipped_policy

    assert fb.policy_file("ferl_varied_v2_ds0_s0_8M") == shipped_policy("ferl_varied_v2_ds0_s0_8M")
    path = tmp_path / "p.pt"
    path.write_bytes(b"x")
    assert fb.policy_file(str(path)) == path
    rel = shipped_policy("ferl_varied_v2_ds0_s0_8M").relative_to(fb.ROOT)
    assert fb.policy_file(str(rel)) == fb.ROOT / rel
    with pytest.raises(FileNotFoundError):
        fb.policy_file(str(tmp_path / "missing.pt"))


def test_robusts_blocks_of_the_same_policy_are_reused_only_when_they_are_these(fb):
    blocks = [{"seed": s, "episodes": fb.EPISODES, "falls": 1, "gaits": {"run": 1.0},
               "steady_vx": 4.0} for s in fb.BLOCKS]
    long = {"episodes": 100, "falls": 0}
    assert fb.reusable({"blocks": blocks, "long": long, "variants": {}}) == {
        "blocks": blocks, "long": long}
    assert fb.reusable(None) is None
    assert fb.reusable({"blocks": blocks[:2]}) is None  # not every block
    assert fb.reusable({"blocks": [b | {"seed": b["seed"] + 1} for b in blocks]}) is None
    assert fb.reusable({"blocks": [{k: v for k, v in b.items() if k != "gaits"}
                                   for b in blocks]}) is None  # an older format


def test_the_long_episodes_run_in_chunks_that_merge_into_the_one_run(fb, monkeypatch):
    """100 sixty-second episodes as 4 saved chunks of 25: falls, fall times and the main gait
    over all 100, and chunks already run are not run again."""
    import ferl_drake.evaluation.evaluate as ev

    monkeypatch.setattr(fb, "policy_file", lambda name: name)
    shares = {40_000: {"run": 0.2, "skip": 0.8}, 40_025: {"run": 0.6, "skip": 0.4},
              40_050: {"run": 1.0}, 40_075: {"run": 0.6, "skip": 0.4}}
    calls = []

    def evaluate(pf, episodes, seed, seconds=10.0, **kw):
        calls.append(seed)
        falls = seed % 1000 // 25  # 0, 1, 2, 3
        return type("E", (), {"episodes": episodes, "fall_rate": falls / episodes,
                              "gait_share": shares[seed],
                              "fall_times": [float(seed % 100)] * falls})()

    monkeypatch.setattr(ev, "evaluate", evaluate)
    saved = []
    out = fb.run_long("x", save=saved.append)
    assert calls == [40_000, 40_025, 40_050, 40_075] and len(saved) == 4
    assert out["episodes"] == 100 and out["falls"] == 6 and out["seconds"] == 60.0
    assert out["main_gait"] == "run"  # 60 of 100 episodes, though chunk 1 is mostly skip
    assert out["fall_times"] == [25.0, 50.0, 50.0, 75.0, 75.0, 75.0]
    calls.clear()
    assert fb.run_long("x", done=saved[1]) == out and calls == [40_050, 40_075]
