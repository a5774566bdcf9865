"""analysis/plant_step.py: which cached evaluations stand for a plant step, and the pooling."""

from conftest import analysis_script

from ferl_drake.evaluation.evaluate import EVAL_SEED


def _ev(step, falls=5, episodes=50, seed=EVAL_SEED, domain=None):
    return {"episodes": episodes, "seed": seed, "fall_rate": falls / episodes,
            "steady_vx": 3.0, "gait_share": {"run": 0.9, "skip": 0.1},
            "plant": {"time_step": step}, "variant": {"domain": domain} if domain else {}}


def test_a_cached_evaluation_stands_for_the_step_its_plant_ran_at_on_the_protocols_seeds():
    m = analysis_script("plant_step")
    cache = {"p|nominal": _ev(0.01, falls=7), "p|0.005 s plant step": _ev(0.005, falls=2),
             "g|nominal": _ev(0.0025, falls=1), "g|0.005 s plant step": _ev(0.005)}
    assert m.reused("p", 0.01, 50, cache)["falls"] == 7
    assert m.reused("p", 0.005, 50, cache)["falls"] == 2
    assert m.reused("p", 0.0025, 50, cache) is None  # not measured: run it
    assert m.reused("g", 0.0025, 50, cache)["falls"] == 1  # G's own plant is its nominal
    assert m.reused("g", 0.01, 50, cache) is None
    assert m.reused("p", 0.01, 100, cache) is None  # other episodes
    assert m.reused("p", 0.01, 50, {"p|nominal": _ev(0.01, seed=7000)}) is None
    assert m.reused("p", 0.01, 50, {"p|nominal": _ev(0.01, domain={"torso_mass_scale": 0.9})
                                    }) is None
    assert m.reused("p", 0.01, 50, cache)["main_gait"] == "run"


def test_the_block_pools_each_settings_seeds_per_step():
    m = analysis_script("plant_step")
    entry = {"episodes": 50, "seed": EVAL_SEED, "steady_vx": 3.0, "main_gait": "run",
             "main_share": 1.0, "sim_errors": 0}
    results = {f"ferl_varied_v2_ds0_s{s}_8M": {"trained_step": 0.01,
                                               "0.01": {**entry, "falls": 5 * s},
                                               "0.0025": {**entry, "falls": 0}}
               for s in range(3)}
    text = m.table(results)
    assert "ferl_varied_v2_ds0_s*, pooled over its seeds: 0.01 s 10.0 % (" in text
    assert "15 of 150); 0.0025 s 0.0 % (" in text
    assert text.count("| — |") == 3  # 0.005 s not measured
