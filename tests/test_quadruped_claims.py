"""The quadruped's claims Q1–Q3 as written before its runs, on synthetic evaluations."""

import pytest
from conftest import analysis_script


@pytest.fixture(scope="module")
def q():
    return analysis_script("quadruped")


def ev(gaits, falls=0, vx=0.5, t_step=0.25, corr=None, n=50):
    return {"episodes": n, "falls": falls, "falls_ci": [0, 0.1], "gaits": gaits,
            "mean_vx": vx, "mean_t_step": t_step, "speed_period_correlation": corr}


def test_each_claim_at_its_edges(q):
    assert q.passes("Q1", ev({"trot": 25, "pace": 25}))  # 50 % trots is enough
    assert not q.passes("Q1", ev({"trot": 24, "pace": 26}))
    assert not q.passes("Q1", ev({"trot": 50}, vx=0.2))  # in place is not the claim
    assert q.passes("Q1", ev({"fall": 26, "trot": 24}, falls=26)) is None  # mostly falls
    fixed = ev({"trot": 50}, vx=0.5)
    assert q.passes("Q2", ev({"trot": 50}, vx=0.6, t_step=0.2), fixed)
    assert not q.passes("Q2", ev({"trot": 50}, vx=0.4, t_step=0.2), fixed)  # not faster
    assert q.passes("Q2", ev({"trot": 50}, vx=0.4, t_step=0.3, corr=-0.3), fixed)
    assert not q.passes("Q2", ev({"trot": 50}, vx=0.4, t_step=0.3, corr=-0.29), fixed)
    # Without its ferl_fixed seed a shorter period is not yet a pass nor a fail
    assert q.passes("Q2", ev({"trot": 50}, vx=0.6, t_step=0.2)) == q.WAITS
    assert q.passes("Q2", ev({"trot": 50}, vx=0.6, t_step=0.2, corr=-0.5)) is True
    assert q.passes("Q2", ev({"trot": 50}, vx=0.6, t_step=0.3)) is False
    assert q.passes("Q2", ev({"pace": 50}, vx=0.6, t_step=0.2)) is False
    assert q.passes("Q3", ev({"fall": 20, "bound": 16, "trot": 14}, falls=20))
    assert not q.passes("Q3", ev({"trot": 30, "bound": 20}))


def test_verdicts_need_three_seeds_and_two_passing(q):
    results = {f"quadruped_ferl_fixed_s{s}_8M": ev({"trot": 50}) for s in range(2)}
    assert q.verdicts(results)["Q1"][0] == "open"
    results["quadruped_ferl_fixed_s2_8M"] = ev({"pace": 50})
    assert q.verdicts(results)["Q1"] == ("holds", [True, True, False])
    results["quadruped_ferl_fixed_s1_8M"] = ev({"fall": 40, "trot": 10}, falls=40)
    assert q.verdicts(results)["Q1"] == ("fails", [True, None, False])
    assert "Q1: FERL fixed trots" in q.table(results)


def test_a_seed_waiting_for_its_ferl_fixed_seed_keeps_q2_open_only_where_it_decides(q):
    fixed = {f"quadruped_ferl_fixed_s{s}_8M": ev({"pace": 50}, vx=0.5) for s in range(2)}
    varied = {f"quadruped_ferl_varied_s{s}_8M": ev({"trot": 50}, vx=0.6, t_step=0.2)
              for s in range(3)}
    assert q.verdicts(fixed | varied)["Q2"] == ("holds", [True, True, q.WAITS])
    varied["quadruped_ferl_varied_s1_8M"] = ev({"pace": 50})
    assert q.verdicts(fixed | varied)["Q2"] == ("open", [True, False, q.WAITS])
    assert "waits for its ferl_fixed seed" in q.table(fixed | varied)
    varied["quadruped_ferl_varied_s0_8M"] = ev({"pace": 50})
    assert q.verdicts(fixed | varied)["Q2"] == ("fails", [False, False, q.WAITS])


def test_the_peer_policy_is_the_feedforward_alone(q):
    import numpy as np

    from ferl_drake.robot_env import RobotEnv

    pf = q.zero_policy()
    a, b = RobotEnv(policy=pf), RobotEnv(pf.robot_spec, "ferl_fixed")
    oa, _ = a.reset(seed=4)
    ob, _ = b.reset(seed=4)
    for _ in range(60):
        act = a.policy_action(oa)
        assert not act.any()
        oa, ra, *_ = a.step(act)
        ob, rb, *_ = b.step(np.zeros(12))
        assert np.array_equal(oa, ob) and ra == rb
