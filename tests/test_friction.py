"""analysis/friction.py: which cached evaluations stand for a friction, and what a policy
trained at."""

from conftest import analysis_script

from ferl_drake.evaluation.evaluate import EVAL_SEED


def _ev(mu, falls=5, episodes=50, seed=EVAL_SEED, domain=None, step=0.01, solver="lagged"):
    return {"episodes": episodes, "seed": seed, "fall_rate": falls / episodes,
            "steady_vx": 3.0, "gait_share": {"run": 0.9, "skip": 0.1},
            "plant": {"time_step": step, "discrete_contact_approximation": solver,
                      "effective_friction": mu},
            "variant": {"domain": domain} if domain else {}}


def test_a_cached_evaluation_stands_for_the_friction_its_plant_ran_at_on_the_protocols_seeds():
    m = analysis_script("friction")
    cache = {"p|nominal": _ev(None, falls=7), "p|friction ×0.6": _ev(0.6, falls=10),
             "p|friction ×1.5": _ev(1.5, falls=2), "p|sap": _ev(None, solver="sap"),
             "p|0.005 s plant step": _ev(None, step=0.005)}
    assert m.reused("p", 1.0, 50, cache)["falls"] == 7  # None is the model's own μ, 1.0
    assert m.reused("p", 0.6, 50, cache)["falls"] == 10
    assert m.reused("p", 1.5, 50, cache)["falls"] == 2
    assert m.reused("p", 0.5, 50, cache) is None  # not measured: run it
    assert m.reused("p", 0.6, 100, cache) is None  # other episodes
    assert m.reused("p", 1.0, 50, {"p|nominal": _ev(None, seed=7000)}) is None
    # a variant that changes more than the friction never stands for one
    assert m.reused("p", 1.0, 50, {"p|nominal": _ev(None, domain={"torso_mass_scale": 0.9})
                                   }) is None
    assert m.reused("p", 1.0, 50, {"p|sap": _ev(None, solver="sap")}) is None
    assert m.reused("p", 1.0, 50, {"p|0.005 s plant step": _ev(None, step=0.005)}) is None


def test_a_policy_trained_at_its_runs_frictions_and_the_table_says_so():
    m = analysis_script("friction")
    assert m.trained_frictions("ferl_varied_v2_ds0_s0_8M") == [1.0]
    k = m.trained_frictions("ferl_varied_v2_robust_frictions_s0_8M")
    assert min(k) == 0.5 and max(k) == 1.8 and 1.0 in k
    entry = {"episodes": 50, "seed": EVAL_SEED, "steady_vx": 3.0, "main_gait": "run",
             "main_share": 1.0, "sim_errors": 0}
    results = {"ferl_varied_v2_robust_frictions_s0_8M": {"trained_frictions": k,
                                                         "0.5": {**entry, "falls": 10}},
               "ferl_varied_v2_ds0_s0_8M": {"trained_frictions": [1.0],
                                            "0.5": {**entry, "falls": 4}}}
    text = m.table(results)
    assert "| ferl_varied_v2_robust_frictions_s0_8M (μ 0.5–1.8) | 20 % (" in text
    assert "| ferl_varied_v2_ds0_s0_8M (μ 1) | 8 % (" in text
    assert "ferl_varied_v2_robust_frictions_s*, pooled over its seeds: μ 0.5 20.0 % (" in text


def test_the_study_runs_k_and_its_combinations_each_in_its_own_case_once_shipped():
    m = analysis_script("friction")
    names = m.policies()
    assert "ferl_varied_v2_robust_frictions_s0_8M" in names  # K, both cases
    assert "ferl_fixed_v2_robust_fixed_frictions_s0_8M" in names
    assert "ferl_fixed_v2_robust_fixed_starts_frictions_s0_8M" in names  # C+K, ferl_fixed's
    assert not any("_robust_starts_frictions_" in n for n in names)  # not the runner's
    assert not any("_capped_" in n or "_ramp_" in n for n in names)  # no K in them
    assert names.index("ferl_varied_v2_ds0_s0_8M") < names.index("ferl_fixed_v2_s0_8M")
